//! SCALE's training data: the clothed body sampled to oriented, colored points, the dataset of
//! posed, dressed frames, and its file.

pub(crate) mod clothed;
pub(crate) mod dataset;
pub(crate) mod dataset_file;
