//! Learned plug-ins: the SCALE decoder, which supplies *patches* (an oriented, colored point set of
//! the clothed body for a pose), and what it needs from the body (the UV positional map, the
//! per-pixel local frames, adaptive upsampling) and from the library (posed, dressed training data).
//!
//! The network is built on candle (CPU autograd, conv and transposed conv, batch norm, Adam,
//! safetensors); this whole module is the `nets` cargo feature (on by default).

mod error;
mod frames;
mod posmap;
pub mod scale;
mod upsample;
mod uv_layout;

pub use error::NetsError;
pub use frames::{pixel_frames, FrameConvention};
pub use posmap::{PosMap, UvPixel, UvRaster, MAX_RESOLUTION, MIN_RESOLUTION};
pub use upsample::{adaptive_counts, patch_areas, patch_samples, regular_grid};
pub use uv_layout::{UvLayout, POSITION_TOLERANCE};
