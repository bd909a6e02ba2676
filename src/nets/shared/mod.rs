//! What both plug-ins share: named parameters and their safetensors files, the layers both build
//! from, Adam, the train/test split, units and colors of their data, the training checkpoint (resumed exactly), and
//! the reader of PyTorch checkpoints.

pub(crate) mod adam;
pub(crate) mod checkpoint;
mod data;
pub(crate) mod layers;
mod params;
mod torch_file;

pub use data::{block_split, Split, DATASET_UNITS, GARMENT_COLOR, SKIN_COLOR};
pub use params::{
    load_safetensors, safetensors_bytes, save_safetensors, NamedTensors, Params, Role,
};
pub(crate) use params::{tensor_of_shape, Init};
pub use torch_file::read_state_dict;
