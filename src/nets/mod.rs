//! Learned plug-ins: the SCALE decoder, which supplies *patches* (an oriented, colored point set of
//! the clothed body for a pose), and what it needs from the body (the UV positional map, the
//! per-pixel local frames, adaptive upsampling) and from the library (posed, dressed training data).
//!
//! The network is built on candle (CPU autograd, conv and transposed conv, batch norm, Adam,
//! safetensors); this whole module is the `nets` cargo feature (on by default).

pub(crate) mod adam;
mod clothed;
mod dataset;
pub mod dataset_file;
mod error;
mod frames;
mod patches;
mod posmap;
pub mod regress;
pub mod scale;
pub mod torch_file;
mod upsample;
mod uv_layout;
mod uv_locator;

pub use clothed::{is_covered, sample_clothed, sample_surface, CoverOptions, OrientedPoints};
pub use clothed::{GARMENT_COLOR, SKIN_COLOR};
pub use dataset::{block_split, build_dataset, fitted_garment, normalized_pose, root_bone};
pub use dataset::{DatasetOptions, ScaleDataset, Split, DATASET_UNITS, GARMENT_SEED};
pub use dataset::{BODY_PATH, LIBRARY_PATH, MOTION_PATH, RIG_PATH, TPOSE_PATH, WEIGHTS_PATH};
pub use dataset_file::DATASET_FORMAT;
pub use error::NetsError;
pub use frames::{face_frames, pixel_frames, FrameConvention};
pub use patches::{PatchSource, Patches, SampledScale};
pub use posmap::{PosMap, UvPixel, UvRaster, MAX_RESOLUTION, MIN_RESOLUTION};
pub use upsample::{
    adaptive_counts, patch_areas, patch_areas_within_labels, patch_samples, regular_grid,
};
pub use uv_layout::{UvLayout, POSITION_TOLERANCE};
pub use uv_locator::UvLocator;
