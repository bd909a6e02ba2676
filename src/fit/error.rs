//! Errors of garment fitting.

/// Why a fit could not be set up or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// A target line names no feature line of the template.
    #[error(
        "target line {:?} is not a feature line of the {category} template (its lines: {known})",
        crate::names::shortened(name)
    )]
    UnknownLine {
        /// The target's name.
        name: String,
        /// The template's category.
        category: String,
        /// The template's line names, comma-separated.
        known: String,
    },
    /// Two target lines share a name.
    #[error("target line {:?} is given twice", crate::names::shortened(.0))]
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
        "target line {:?} point {point} at ({x:e}, {y:e}, {z:e}) is {distance:e} from the \
         template, beyond {limit} times its bounding-box diagonal ({diagonal:e}): an outlier, or \
         other units?",
        crate::names::shortened(line)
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
    /// The target lines' size differs from the template lines' by more than
    /// [`super::files::MAX_TARGET_SCALE`]: targets in other units.
    #[error(
        "the target lines are {ratio:.3} times the size of the template's lines (beyond a factor \
         {limit}): {units} {bounds}"
    )]
    TargetUnits {
        /// The target lines' bounding-box diagonal over the template lines'.
        ratio: f64,
        /// The factor allowed either way.
        limit: f64,
        /// The likely units of the targets (e.g. `"millimetres (the template is in decimetres)?"`).
        units: &'static str,
        /// Both bounding boxes.
        bounds: Box<TargetBounds>,
    },
    /// The target lines' centre lies more than [`super::files::MAX_TARGET_OFFSET`] template
    /// diagonals from the template lines': targets in another frame.
    #[error(
        "the target lines' centre is {offset:.4} from the template lines', {diagonals:.2} template \
         diagonals (beyond {limit}): another origin or up axis? {bounds}"
    )]
    TargetFrame {
        /// The distance between the centres of the two bounding boxes.
        offset: f64,
        /// It in template bounding-box diagonals.
        diagonals: f64,
        /// The limit, in diagonals.
        limit: f64,
        /// Both bounding boxes.
        bounds: Box<TargetBounds>,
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
    /// What is wrong with the content of a file (a target line of a target-line file), the file
    /// named ([`FitError::in_file`]).
    #[error("{}: {source}", path.display())]
    InFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with its content.
        source: Box<FitError>,
    },
}

impl FitError {
    /// `self` naming the target-line file `path` when it is about the target lines' content (an
    /// unknown or repeated line name, no line, a malformed line, an outlier, other units or
    /// another frame); any other error as it is.
    pub fn in_file(self, path: &std::path::Path) -> Self {
        match self {
            e @ (Self::UnknownLine { .. }
            | Self::DuplicateLine(_)
            | Self::NoTargets
            | Self::Lines(_)
            | Self::TargetOutlier { .. }
            | Self::TargetUnits { .. }
            | Self::TargetFrame { .. }) => Self::InFile {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
            e => e,
        }
    }
}

/// The bounding boxes of [`FitError::TargetUnits`] and [`FitError::TargetFrame`], in the
/// template's units (decimetres for the bundled templates).
#[derive(Clone, Debug, PartialEq)]
pub struct TargetBounds {
    /// The target lines' bounding box.
    pub target_min: [f64; 3],
    /// The target lines' bounding box.
    pub target_max: [f64; 3],
    /// The bounding box of the template's lines of the same names.
    pub template_min: [f64; 3],
    /// The bounding box of the template's lines of the same names.
    pub template_max: [f64; 3],
}

impl std::fmt::Display for TargetBounds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "The target lines' bounding box is {:.4?}..{:.4?}, the template lines' {:.4?}..{:.4?} \
             (template units, dm).",
            self.target_min, self.target_max, self.template_min, self.template_max
        )
    }
}
