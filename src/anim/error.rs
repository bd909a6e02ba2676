//! Errors of rigs, skin weights, poses, BVH motion, retargeting, weight transfer and glTF export.

use std::path::PathBuf;

/// What is wrong with a BVH file (see [`BvhError`] for the file and line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BvhErrorKind {
    /// A `ROOT` or `JOINT` block has no `CHANNELS` line before its first child or closing brace.
    #[error("joint {} has no CHANNELS line", crate::names::shortened(joint))]
    MissingChannels {
        /// The joint.
        joint: String,
    },
    /// A channel name other than `Xposition`, `Yposition`, `Zposition`, `Xrotation`, `Yrotation`,
    /// `Zrotation`.
    #[error("unknown channel {:?}", crate::names::shortened(name))]
    UnknownChannel {
        /// The name found.
        name: String,
    },
    /// A motion line (or a `CHANNELS` line) with a number of values other than the channel count.
    #[error("expected {expected} values, found {found}")]
    WrongValueCount {
        /// Values expected.
        expected: usize,
        /// Values found.
        found: usize,
    },
    /// The number of motion lines differs from `Frames:`.
    #[error("Frames: says {declared}, but the file has {found} frame lines")]
    WrongFrameCount {
        /// The count declared by `Frames:`.
        declared: usize,
        /// The lines found.
        found: usize,
    },
    /// A `}` without an open block, or the hierarchy ends with blocks still open.
    #[error("unbalanced braces")]
    UnbalancedBraces,
    /// A number that is NaN or infinite (or overflows to infinity).
    #[error("non-finite number {:?}", crate::names::shortened(text))]
    NonFinite {
        /// The text of the number.
        text: String,
    },
    /// Any other departure from the format (missing keyword, bad number, ...).
    #[error("{}", crate::names::shortened_in(.0))]
    Syntax(String),
}

/// A BVH file that does not follow the format, with its 1-based line (0 when the file ended early).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}:{line}: {kind}")]
pub struct BvhError {
    /// The file (or `<memory>` for parsed text).
    pub path: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub kind: BvhErrorKind,
}

/// Any error of the `anim` module. The docs of each variant say when it occurs.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AnimError {
    /// A rig, weights or pose JSON file could not be read or parsed.
    #[error("{path}: {}", crate::names::shortened_in(message))]
    Json {
        /// The file.
        path: PathBuf,
        /// What went wrong (the serde_json message includes line and column).
        message: String,
    },
    /// A rig whose bones do not form a forest: a parent that is not a bone, a cycle, or no root.
    #[error("rig: {}", crate::names::shortened_in(.0))]
    BadRig(String),
    /// A joint placement strategy other than `VERTEX`, `MEAN` and `CUBE`.
    #[error(
        "bone {}: unknown joint placement strategy {:?}",
        crate::names::shortened(bone),
        crate::names::shortened(strategy)
    )]
    UnknownStrategy {
        /// The bone.
        bone: String,
        /// The strategy found.
        strategy: String,
    },
    /// A bone whose head and tail coincide (its rest frame is undefined).
    #[error("bone {} has zero length", crate::names::shortened(bone))]
    ZeroLengthBone {
        /// The bone.
        bone: String,
    },
    /// A bone name (in weights, a pose or a mapping) that the rig does not have.
    #[error("{context}: unknown bone {:?}", crate::names::shortened(bone))]
    UnknownBone {
        /// Where the name came from.
        context: String,
        /// The name.
        bone: String,
    },
    /// A skin weight or pose value that is negative (weights), NaN or infinite.
    #[error("{context}: invalid value {value}")]
    BadValue {
        /// Where the value came from.
        context: String,
        /// The value.
        value: f64,
    },
    /// A vertex whose weights sum to zero: skinning cannot place it.
    #[error("vertex {vertex} has no skin weight ({count} such vertices)")]
    UnweightedVertex {
        /// The first such vertex.
        vertex: usize,
        /// How many vertices have no weight.
        count: usize,
    },
    /// Two lists that must have the same length do not.
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// Which list.
        what: &'static str,
        /// Entries expected.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A vertex or face index out of range.
    #[error("{what} {index} is out of range (there are {count})")]
    IndexOutOfRange {
        /// What the index refers to.
        what: &'static str,
        /// The index.
        index: usize,
        /// The number of elements.
        count: usize,
    },
    /// The BVH file is malformed.
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// A BVH joint that maps to no bone of the rig.
    #[error(
        "BVH joint {} (line {line}) maps to no bone of the rig",
        crate::names::shortened(joint)
    )]
    UnmappedJoint {
        /// The joint.
        joint: String,
        /// The 1-based line of its `ROOT`/`JOINT` keyword.
        line: usize,
    },
    /// An option out of its range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The caller's interrupt stopped an animation ([`crate::anim::animate_frames`]).
    #[error("interrupted after {frames} frames")]
    Interrupted {
        /// Frames done before the stop.
        frames: usize,
    },
    /// A computation produced a NaN or infinite value (degenerate input).
    #[error("non-finite result: {0}")]
    NonFinite(String),
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}
