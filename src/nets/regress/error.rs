//! The error of the feature-line regressor.

use std::path::PathBuf;

use crate::nets::NetsError;

/// Why the regressor could not be built, loaded or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RegressError {
    /// The images are not `[B, channels, height, width]` as the configuration expects.
    #[error("images: expected [B, {channels}, {height}, {width}], got {got:?}")]
    Image {
        /// Channels the network takes.
        channels: usize,
        /// Image height it takes, pixels.
        height: usize,
        /// Image width it takes, pixels.
        width: usize,
        /// The shape given.
        got: Vec<usize>,
    },
    /// Not one camera per image.
    #[error("expected one camera per image ({images}), got {cameras}")]
    CameraCount {
        /// Images in the batch.
        images: usize,
        /// Cameras given.
        cameras: usize,
    },
    /// A camera that does not fit its image (its size differs from the image's).
    #[error("camera {index}: {}", crate::names::shortened_in(why))]
    Camera {
        /// The camera's position in the batch.
        index: usize,
        /// What is wrong with it.
        why: String,
    },
    /// A camera that could not be read or is invalid (see [`crate::camera::CameraError`]).
    #[error(transparent)]
    CameraFile(#[from] crate::camera::CameraError),
    /// The template lines are unusable: no line, a line slot out of range or repeated, too few
    /// points, a non-finite coordinate.
    #[error("template lines: {}", crate::names::shortened_in(.0))]
    Lines(String),
    /// A weights file for another configuration than the one asked for.
    #[error(
        "{}: the weights are for another configuration ({}), expected {}",
        path.display(), found, expected
    )]
    ConfigMismatch {
        /// The weights file.
        path: PathBuf,
        /// The configuration asked for (JSON).
        expected: String,
        /// The configuration the file holds (JSON).
        found: String,
    },
    /// A weights file that is not a regressor's (no configuration in its header), or whose
    /// configuration cannot be read.
    #[error("{}: not feature-line regressor weights: {}", path.display(), crate::names::shortened_in(why))]
    NotRegressWeights {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// A configuration value out of its range (names it).
    #[error("configuration: {}", crate::names::shortened_in(.0))]
    Config(String),
    /// A training or evaluation loss that cannot be computed (a line loss rejecting its line,
    /// targets that do not fit the batch); names the term.
    #[error("loss: {0}")]
    Loss(String),
    /// No sample to train or evaluate on.
    #[error("no sample given")]
    NoSamples,
    /// A sample whose category has no template lines (or is outside the classifier's range).
    #[error("sample {sample}: category {category} has no template lines")]
    NoTemplate {
        /// The sample's position.
        sample: usize,
        /// Its category.
        category: usize,
    },
    /// A sample that cannot be used: an image of another shape or with a non-finite or
    /// out-of-range value, ground-truth lines that do not match its template's.
    #[error("sample {sample}: {}", crate::names::shortened_in(why))]
    Sample {
        /// The sample's position.
        sample: usize,
        /// What is wrong with it.
        why: String,
    },
    /// A training option out of its range (names it), or a checkpoint of another run.
    #[error("training: {0}")]
    Train(String),
    /// A tensor, shape or checkpoint error of the shared network framework.
    #[error(transparent)]
    Nets(#[from] NetsError),
}

impl From<candle_core::Error> for RegressError {
    fn from(e: candle_core::Error) -> Self {
        Self::Nets(NetsError::from(e))
    }
}
