//! The feature-line regressor of the DARTs paper (sections 2-3.2): from one garment image and its
//! camera, the garment's category and its template's feature lines moved onto the image, the
//! handles `darts fit` deforms the template to. [`dataset`]: its synthetic training data.
//!
//! The inference door is [`predict`] (its inputs read by [`PredictInputs::load`]);
//! [`reconstruct`] goes on to fit the template to the predicted lines. Training: [`train`] with
//! [`RegressTrainOptions::shipped`] (the shipped weights' recipe).
//!
//! ```
//! # fn main() -> darts::Result<()> {
//! use darts::nets::regress::{image_tensor, predict, PredictInputs};
//! use std::path::Path;
//!
//! // The shipped weights, the bundled sample image and its camera, the bundled templates.
//! let inputs = PredictInputs::load(
//!     Path::new("data/regress/weights.safetensors"),
//!     Path::new("data/regress/image.png"),
//!     Path::new("data/regress/camera.json"),
//!     None,
//!     Path::new("."),
//! )?;
//! let p = predict(
//!     &inputs.net,
//!     &image_tensor(&inputs.image)?,
//!     &inputs.camera,
//!     &inputs.templates,
//!     inputs.category,
//! )?;
//! // The classified category's template lines, moved onto the image.
//! assert_eq!(p.category, p.classified);
//! assert!(!p.lines.is_empty());
//! # Ok(()) }
//! ```

mod backbone;
mod bench;
mod checkpoint;
mod config;
pub mod dataset;
mod error;
mod eval;
mod gconv;
mod graph;
mod loss;
mod model;
mod picture;
mod pool;
mod predict;
mod reconstruct;
mod stm;
mod train;
mod training_set;

pub use backbone::{Backbone, Conv, ConvNorm, ResBlock};
pub use bench::{reconstruct_benchmark, ReconstructRow};
pub use checkpoint::CONFIG_KEY;
pub use config::{BackboneConfig, BlockKind, ConfigOverrides, RegressConfig};
pub use error::RegressError;
pub use eval::{evaluate, CategoryAccuracy, RegressEval, SlotChamfer};
pub use gconv::{Crb, CrbOutput, GConv, GResBlock, VertexHead};
pub use graph::{LineSpan, TemplateLines};
pub use loss::{
    line_losses, regress_loss, LineLosses, LineTerm, LossTerms, LossWeights, WeightedTerm,
};
pub use model::{RegressNet, RegressOutput, MAX_PARAMETERS};
pub use picture::{lines_picture, LinesPanel};
pub use pool::{pool_features, sample_bilinear, CameraBatch, MIN_DEPTH};
pub use predict::{predict, read_image, LinePrediction, PredictInputs};
pub use reconstruct::{
    camera_in_library_frame, check_finite_lines, lines_in_library_frame, reconstruct,
    reconstruct_options, stage_reconstruction, ReconstructInputs, Reconstruction,
    RECONSTRUCT_ITERATIONS, RECONSTRUCT_OUTPUTS,
};
pub use stm::{GcnStm, ImageStm};
pub use train::{train, RegressTrainOptions, StepLoss, SEED_KEY, STEP_KEY};
pub use training_set::{
    category_index, category_of, dataset_origin, image_tensor, load_split, slot_of, template_slots,
    train_sample, RegressTemplates, LINE_SLOTS,
};
pub use training_set::{TemplatesByCategory, TrainSample};
