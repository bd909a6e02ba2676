//! SCALE's UV side of the body: the UV layout, its locator, the positional map, the per-pixel
//! local frames, and the patch samples (regular grid or adaptive upsampling).

pub(crate) mod frames;
pub(crate) mod layout;
pub(crate) mod locator;
pub(crate) mod posmap;
pub(crate) mod upsample;
