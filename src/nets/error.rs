//! The error of the learned plug-ins.

/// Why a plug-in could not be built, loaded, trained or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NetsError {
    /// An input does not have the shape the network expects.
    #[error("{what}: expected shape {expected:?}, got {got:?}")]
    Shape {
        /// Which input.
        what: String,
        /// The shape the network expects.
        expected: Vec<usize>,
        /// The shape it got.
        got: Vec<usize>,
    },
    /// An option or input value is out of its range (names it and says why).
    #[error("{0}")]
    Invalid(String),
    /// A surface could not be queried or sampled (see [`crate::query::QueryError`]).
    #[error(transparent)]
    Query(#[from] crate::query::QueryError),
    /// A dataset file is not a valid dataset: names the file, the tensor or metadata entry, and
    /// why.
    #[error("{}: {item}: {why}", path.display())]
    DatasetFile {
        /// The file.
        path: std::path::PathBuf,
        /// The tensor or metadata entry (or `header` for the safetensors header).
        item: String,
        /// What is wrong with it.
        why: String,
    },
}
