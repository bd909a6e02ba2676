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
    /// A tensor operation failed (candle's message).
    #[error("tensor operation: {0}")]
    Tensor(String),
    /// A checkpoint lacks a tensor the network needs.
    #[error("{path}: checkpoint has no tensor `{key}`")]
    MissingKey {
        /// The checkpoint.
        path: std::path::PathBuf,
        /// The missing tensor's name.
        key: String,
    },
    /// A checkpoint tensor has another shape than the network's.
    #[error("{path}: tensor `{key}` has shape {got:?}, the network expects {expected:?}")]
    KeyShape {
        /// The checkpoint.
        path: std::path::PathBuf,
        /// The tensor's name.
        key: String,
        /// The network's shape.
        expected: Vec<usize>,
        /// The checkpoint's shape.
        got: Vec<usize>,
    },
    /// A checkpoint or data file could not be read or parsed.
    #[error("{path}: {message}")]
    BadFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}

impl From<candle_core::Error> for NetsError {
    fn from(e: candle_core::Error) -> Self {
        Self::Tensor(e.to_string())
    }
}
