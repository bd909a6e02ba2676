//! The error of the learned plug-ins.

/// Why a plug-in could not be built, loaded, trained or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NetsError {
    /// An input does not have the shape the network expects.
    #[error(
        "{}: expected shape {expected:?}, got {got:?}",
        crate::names::shortened(what)
    )]
    Shape {
        /// Which input.
        what: String,
        /// The shape the network expects.
        expected: Vec<usize>,
        /// The shape it got.
        got: Vec<usize>,
    },
    /// An option or input value is out of its range (names it and says why).
    #[error("{}", crate::names::shortened_in(.0))]
    Invalid(String),
    /// A tensor operation failed (candle's message).
    #[error("tensor operation: {0}")]
    Tensor(String),
    /// A checkpoint lacks a tensor the network needs.
    #[error("{path}: checkpoint has no tensor `{}`", crate::names::shortened(key))]
    MissingKey {
        /// The checkpoint.
        path: std::path::PathBuf,
        /// The missing tensor's name.
        key: String,
    },
    /// A checkpoint tensor has another shape than the network's.
    #[error(
        "{path}: tensor `{}` has shape {got:?}, the network expects {expected:?}",
        crate::names::shortened(key)
    )]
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
    #[error("{path}: {}", crate::names::shortened_in(message))]
    BadFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    // -- the body's UV layout, positional map, local frames and upsampling --
    /// A file could not be read or parsed (names the file and line).
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A UV layout does not fit its body: vertex count or positions differ, a face has no or a
    /// non-finite texture coordinate, or a triangle is missing, foreign or repeated.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    UvLayout {
        /// The layout's file (empty when the layout was given in memory).
        path: std::path::PathBuf,
        /// The 1-based line of the offending vertex or face, when one is named.
        line: Option<usize>,
        /// What does not fit, naming the element.
        message: String,
    },
    /// A positional-map resolution the UNet cannot take (a power of two in 32..=512 is needed).
    #[error("UV map resolution {0} is not a power of two in 32..=512")]
    Resolution(usize),
    /// Body positions of another vertex count than the layout's body.
    #[error("expected {expected} body vertex positions, got {got}")]
    VertexCount {
        /// The layout's body vertex count.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A body position with a NaN or infinite coordinate (the first one).
    #[error("body vertex {vertex} has a non-finite coordinate on axis {axis}")]
    NonFinitePosition {
        /// The vertex.
        vertex: crate::mesh::VertexId,
        /// Its first non-finite axis (0 = x, 1 = y, 2 = z).
        axis: usize,
    },
    /// A body face with a zero-length edge or a zero normal, on which no local frame exists.
    #[error("face {face} is degenerate at this pose: no local frame")]
    DegenerateFace {
        /// The face.
        face: crate::mesh::FaceId,
    },
    /// A patch area that is NaN, infinite or negative (the first one).
    #[error("patch {index} has area {area}, not a finite non-negative number")]
    PatchArea {
        /// The patch.
        index: usize,
        /// Its area.
        area: f64,
    },
    /// A surface could not be queried or sampled (see [`crate::query::QueryError`]).
    #[error(transparent)]
    Query(#[from] crate::query::QueryError),
    /// A dataset file is not a valid dataset: names the file, the tensor or metadata entry, and
    /// why.
    #[error("{}: {}: {}", path.display(), crate::names::shortened(item), crate::names::shortened_in(why))]
    DatasetFile {
        /// The file.
        path: std::path::PathBuf,
        /// The tensor or metadata entry (or `header` for the safetensors header).
        item: String,
        /// What is wrong with it.
        why: String,
    },
}

/// [`NetsError::BadFile`] naming the model file `weights` when `values` (a model's output) holds
/// a value that is not finite (finite but huge weights overflow to infinities and NaNs): nothing
/// is written then. `what` names the output.
///
/// # Errors
/// [`NetsError::BadFile`] as above.
pub fn check_finite_output(
    weights: &std::path::Path,
    what: &str,
    values: impl IntoIterator<Item = f64>,
) -> Result<(), NetsError> {
    match values.into_iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(NetsError::BadFile {
            path: weights.to_path_buf(),
            message: format!(
                "the model's {what} are not finite (value {k} is not): its weights are unusable"
            ),
        }),
    }
}

impl From<candle_core::Error> for NetsError {
    fn from(e: candle_core::Error) -> Self {
        Self::Tensor(e.to_string())
    }
}
