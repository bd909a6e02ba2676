//! The feature-line regressor of the DARTs paper (sections 2-3.2): from one garment image and its
//! camera, the garment's category and its template's feature lines moved onto the image, the
//! handles `darts fit` deforms the template to. [`dataset`]: its synthetic training data.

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
mod training_set;
mod train;

pub use backbone::{Backbone, Conv, ConvNorm, ResBlock};
pub use bench::{reconstruct_benchmark, ReconstructRow};
pub use checkpoint::CONFIG_KEY;
pub use config::{BackboneConfig, BlockKind, RegressConfig};
pub use training_set::{
    category_index, category_of, dataset_origin, image_tensor, load_split, slot_of, template_slots,
    train_sample, RegressTemplates, LINE_SLOTS,
};
pub use error::RegressError;
pub use eval::{evaluate, CategoryAccuracy, RegressEval, SlotChamfer};
pub use gconv::{Crb, CrbOutput, GConv, GResBlock, VertexHead};
pub use graph::{LineSpan, TemplateLines};
pub use loss::{
    line_losses, regress_loss, LineLosses, LineTerm, LossTerms, LossWeights, WeightedTerm,
};
pub use model::{RegressNet, RegressOutput};
pub use picture::{lines_picture, LinesPanel};
pub use pool::{pool_features, sample_bilinear, CameraBatch, MIN_DEPTH};
pub use predict::{predict, read_image, LinePrediction};
pub use reconstruct::{
    camera_in_library_frame, lines_in_library_frame, reconstruct, reconstruct_options,
    stage_reconstruction, ReconstructInputs, Reconstruction, RECONSTRUCT_ITERATIONS,
};
pub use training_set::{TemplatesByCategory, TrainSample};
pub use stm::{GcnStm, ImageStm};
pub use train::{train, RegressTrainOptions, StepLoss, SEED_KEY, STEP_KEY};
