//! SCALE (Ma et al. 2021): a UNet on the UV positional map of the posed body and an MLP that
//! deforms a small grid of points per patch in the frame of the body triangle under it.

mod checkpoint;
mod eval;
mod fast_decoder;
mod fast_softplus;
mod fast_unet;
pub mod infer;
pub(crate) mod layers;
mod metrics;
mod model;
pub mod packed_gemm;
pub(crate) mod params;
pub mod picture;
mod predictor;
mod train;

pub use checkpoint::CONFIG_KEY;
pub use eval::{evaluate, EvalTable};
pub use fast_decoder::{DecodedPoints, FastDecoder, BLOCK_ROWS};
pub use fast_softplus::{softplus_f32, softplus_in_place};
pub use layers::{BN_EPS, BN_MOMENTUM};
pub use metrics::{cloud_metrics, CloudMetrics};
pub use model::{Decoder, ScaleConfig, ScaleNet, ScaleOutput, Unet};
pub use params::{
    load_safetensors, safetensors_bytes, save_safetensors, NamedTensors, Params, Role,
};
pub use predictor::{
    convention_name, Basis, ModelInputs, PhaseTimes, Prediction, Sampling, ScaleModel,
};
pub use predictor::{BASIS_KEY, CONVENTION_KEY, RESOLUTION_KEY, UNITS_KEY};
pub use train::{train, untrained_model, StepLoss, TrainOptions, RNG_KEY, STEP_KEY};
