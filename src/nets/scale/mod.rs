//! SCALE (Ma et al. 2021): a UNet on the UV positional map of the posed body and an MLP that
//! deforms a small grid of points per patch in the frame of the body triangle under it.
//!
//! The inference door is [`ScaleModel`]: [`ScaleModel::load`] a trained model, then
//! [`ScaleModel::predict`] the patches of a posed body ([`infer`] is the same from files, for the
//! command line). Training: [`build_dataset`], then [`train`] with [`TrainOptions`] (whose default
//! is the recipe of the shipped models); evaluation: [`evaluate`].

mod checkpoint;
mod data;
mod eval;
mod fast;
pub mod infer;
mod metrics;
mod model;
mod patches;
mod picture;
mod predictor;
mod train;
mod uv;

pub use checkpoint::CONFIG_KEY;
pub use data::clothed::{is_covered, sample_clothed, sample_surface, CoverOptions, OrientedPoints};
pub use data::clothed::{GARMENT_COLOR, SKIN_COLOR};
pub use data::dataset::{build_dataset, fitted_garment, DatasetOptions, ScaleDataset};
pub use data::dataset::{DATASET_UNITS, GARMENT_SEED, SKIRT_HEM_WIDENING};
pub use data::dataset_file::DATASET_FORMAT;
pub use eval::{evaluate, EvalTable};
pub use fast::decoder::{DecodedPoints, FastDecoder};
pub use metrics::{cloud_metrics, CloudMetrics};
pub use model::{Decoder, ScaleConfig, ScaleNet, ScaleOutput, Unet};
pub use patches::{PatchSource, Patches, SampledScale};
pub use picture::points_picture;
pub use predictor::{convention_name, Basis, ModelInputs, PhaseTimes, Prediction, Sampling};
pub use predictor::{ScaleModel, BASIS_KEY, CONVENTION_KEY, RESOLUTION_KEY, UNITS_KEY};
pub use train::{train, untrained_model, StepLoss, TrainOptions, RNG_KEY, STEP_KEY};
pub use uv::frames::{face_frames, pixel_frames, FrameConvention};
pub use uv::layout::{UvLayout, POSITION_TOLERANCE};
pub use uv::locator::UvLocator;
pub use uv::posmap::{PosMap, UvPixel, UvRaster, MAX_RESOLUTION, MIN_RESOLUTION};
pub use uv::upsample::{adaptive_counts, patch_areas, patch_areas_within_labels, patch_samples};
pub use uv::upsample::regular_grid;
