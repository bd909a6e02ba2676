//! Learned plug-ins: the SCALE decoder, which supplies *patches* (an oriented, colored point set of
//! the clothed body for a pose), and what it needs from the body (the UV positional map, the
//! per-pixel local frames, adaptive upsampling) and from the library (posed, dressed training data).
//!
//! The network is built on candle (CPU autograd, conv and transposed conv, batch norm, Adam,
//! safetensors); this whole module is the `nets` cargo feature (on by default).

mod error;
pub mod scale;

pub use error::NetsError;
