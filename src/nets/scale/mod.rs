//! SCALE (Ma et al. 2021): a UNet on the UV positional map of the posed body and an MLP that
//! deforms a small grid of points per patch in the frame of the body triangle under it.
//!
//! The inference door is [`ScaleModel`]: [`ScaleModel::load`] a trained model, then
//! [`ScaleModel::predict`] the patches of a posed body ([`infer`] is the same from files, for the
//! command line). Training: [`build_dataset`], then [`train`] with [`TrainOptions`] (whose default
//! is the recipe of the shipped models); evaluation: [`evaluate`].
//!
//! ```
//! # fn main() -> darts::Result<()> {
//! use darts::nets::scale::infer::{BodyFiles, ScaleBody};
//! use darts::nets::scale::{Sampling, ScaleModel};
//! use std::path::Path;
//!
//! // The bundled body with its rig, skin weights and UV layout, and the shipped skirt model.
//! let body = ScaleBody::load(&BodyFiles::bundled(Path::new(".")))?;
//! let model = ScaleModel::load(Path::new("data/scale/skirt.safetensors"), &body.layout)?;
//! // The clothed body in the rest pose (positions with the root joint at the origin).
//! let rest: Vec<_> = body.body.positions.iter().map(|(_, p)| p - body.origin).collect();
//! let prediction = model.predict(&rest, Sampling::Grid(4))?;
//! assert_eq!(prediction.points.len(), 16 * model.raster.n_patches());
//! # Ok(()) }
//! ```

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
pub use data::dataset::{
    build_dataset, fitted_garment, simulation_stride, DatasetOptions, ScaleDataset, Truth,
};
pub use data::dataset::{GARMENT_SEED, SKIRT_HEM_WIDENING};
pub use data::dataset_file::DATASET_FORMAT;
pub use eval::{evaluate, EvalTable};
pub use fast::decoder::{DecodedPoints, FastDecoder};
pub use metrics::{cloud_metrics, CloudMetrics};
pub use model::{Decoder, ScaleConfig, ScaleNet, ScaleOutput, Unet};
pub use patches::{PatchSource, Patches, SampledScale};
pub use picture::points_picture;
pub use predictor::{convention_name, Basis, ModelInputs, PhaseTimes, Prediction, Sampling};
pub use predictor::{ScaleModel, BASIS_KEY, CONVENTION_KEY, RESOLUTION_KEY, UNITS_KEY};
pub use predictor::{OFFICIAL_METERS_PER_UNIT, OFFICIAL_RESOLUTION};
pub use train::{losses_csv, train, untrained_model, StepLoss, TrainOptions, RNG_KEY, STEP_KEY};
pub use train::{SHIPPED_BASIS, SHIPPED_INIT_SEED, SHIPPED_RESOLUTION};
pub use uv::frames::{face_frames, pixel_frames, FrameConvention};
pub use uv::layout::{UvLayout, POSITION_TOLERANCE};
pub use uv::locator::UvLocator;
pub use uv::posmap::{PosMap, UvPixel, UvRaster, MAX_RESOLUTION, MIN_RESOLUTION};
pub use uv::upsample::regular_grid;
pub use uv::upsample::{adaptive_counts, patch_areas, patch_areas_within_labels, patch_samples};
