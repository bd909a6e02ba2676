//! Errors of garment fitting.

/// Why a fit could not be set up or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// A target line names no feature line of the template.
    #[error("target line {name:?} is not a feature line of the {category} template (its lines: {known})")]
    UnknownLine {
        /// The target's name.
        name: String,
        /// The template's category.
        category: String,
        /// The template's line names, comma-separated.
        known: String,
    },
    /// Two target lines share a name.
    #[error("target line {0:?} is given twice")]
    DuplicateLine(String),
    /// No target line was given.
    #[error("no target lines: a fit needs at least one feature line to drive it")]
    NoTargets,
    /// A silhouette mask was given without its camera (or the reverse).
    #[error("a silhouette needs both a mask and a camera ({0})")]
    MaskWithoutCamera(&'static str),
    /// A weight or option is out of range.
    #[error("option {name} = {value} is invalid: {why}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        why: &'static str,
    },
    /// A target point far beyond the template's scale (a stray value, other units).
    #[error(
        "target line {line:?} point {point} at ({x:e}, {y:e}, {z:e}) is {distance:e} from the \
         template, beyond {limit} times its bounding-box diagonal ({diagonal:e}): an outlier, or \
         other units?"
    )]
    TargetOutlier {
        /// The line's name.
        line: String,
        /// The point's index on the line.
        point: usize,
        /// Its coordinates.
        x: f64,
        /// Its coordinates.
        y: f64,
        /// Its coordinates.
        z: f64,
        /// Its distance from the template's bounding box.
        distance: f64,
        /// The template's bounding-box diagonal.
        diagonal: f64,
        /// The limit, in diagonals.
        limit: f64,
    },
    /// [`super::FitInputs::initial`] does not hold one position per template vertex.
    #[error("the fit's initial positions number {got}, the template has {expected} vertices")]
    InitialLength {
        /// The template's vertex count.
        expected: usize,
        /// The count of initial positions.
        got: usize,
    },
    /// [`super::FitInputs::initial`] has a NaN or infinite coordinate.
    #[error("the fit's initial position of vertex {vertex} is not finite")]
    InitialNotFinite {
        /// The first such vertex.
        vertex: usize,
    },
    /// The caller's [`crate::interrupt::Interrupt`] asked to stop.
    #[error("the fit was interrupted")]
    Interrupted,
    /// An energy term became non-finite (a diverging solve).
    #[error("the fit diverged: {0}")]
    Diverged(String),
    /// A target line is malformed (too few points, non-finite, ...).
    #[error(transparent)]
    Lines(#[from] crate::lines::LinesError),
    /// The ARAP layer refused the problem.
    #[error(transparent)]
    Arap(#[from] crate::arap::ArapError),
    /// The prior could not be queried.
    #[error(transparent)]
    Query(#[from] crate::query::QueryError),
    /// A mesh made during the fit (e.g. a scan) failed to build.
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
    /// The camera or mask is invalid.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// The template is invalid.
    #[error(transparent)]
    Template(#[from] crate::template::TemplateError),
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}
