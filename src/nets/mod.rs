//! Learned plug-ins, one module each, on what both share:
//! - [`scale`]: the SCALE decoder, which supplies *patches* (an oriented, colored point set of the
//!   clothed body for a pose), with what it needs from the body (the UV positional map, per-pixel
//!   local frames, adaptive upsampling) and its posed, dressed training data;
//! - [`regress`]: the DARTs feature-line regressor, which supplies *handles* (a garment image's
//!   category and feature lines) for the fit;
//! - [`shared`]: parameters and their safetensors files, layers, Adam, the train/test split, the
//!   PyTorch checkpoint reader.
//!
//! The networks are built on candle (CPU autograd, conv and transposed conv, batch norm,
//! safetensors); this whole module is the `nets` cargo feature (on by default).

mod error;
pub mod regress;
pub mod scale;
pub mod shared;

pub use error::{check_finite_output, NetsError};
