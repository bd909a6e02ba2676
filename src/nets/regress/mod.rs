//! The feature-line regressor of the DARTs paper (sections 2-3.2): from one garment image and its
//! camera, the garment's category and its template's feature lines moved onto the image, the
//! handles `darts fit` deforms the template to. [`dataset`]: its synthetic training data.

pub mod backbone;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod gconv;
pub mod graph;
pub mod loss;
pub mod model;
pub mod picture;
pub mod pool;
pub mod predict;
pub mod reconstruct;
pub mod sample;
pub mod stm;
pub mod train;

pub use backbone::{Backbone, Conv, ConvNorm, ResBlock};
pub use bench::{reconstruct_benchmark, ReconstructRow};
pub use checkpoint::CONFIG_KEY;
pub use config::{BackboneConfig, BlockKind, RegressConfig};
pub use data::{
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
pub use sample::{TemplatesByCategory, TrainSample};
pub use stm::{GcnStm, ImageStm};
pub use train::{train, RegressTrainOptions, StepLoss, SEED_KEY, STEP_KEY};
