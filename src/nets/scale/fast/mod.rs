//! SCALE's fast inference twin: the trained UNet and decoder repacked for a cache-blocked `f32`
//! GEMM with fused softplus, rebuilt from the candle network by `ScaleModel::refresh`.

pub(crate) mod decoder;
pub(crate) mod packed_gemm;
pub(crate) mod softplus;
pub(crate) mod unet;

#[cfg(test)]
mod tests;
