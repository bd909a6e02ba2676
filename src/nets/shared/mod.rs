//! What both plug-ins share: named parameters and their safetensors files, the layers both build
//! from, Adam, the train/test split of their data, the training checkpoint (resumed exactly), and
//! the reader of PyTorch checkpoints.

pub(crate) mod adam;
pub(crate) mod checkpoint;
pub(crate) mod layers;
mod params;
mod split;
mod torch_file;

pub(crate) use params::{tensor_of_shape, Init};
pub use params::{load_safetensors, safetensors_bytes, save_safetensors, NamedTensors, Params, Role};
pub use split::{block_split, Split};
pub use torch_file::read_state_dict;
