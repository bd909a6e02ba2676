//! What both plug-ins' data share: the train/test split of a dataset's frames or samples, its
//! units and the colors of skin and garment.

use serde::{Deserialize, Serialize};

/// The units of every position of a dataset.
pub const DATASET_UNITS: &str = "decimetres";
/// The color of skin samples (RGB in `[0, 1]`).
pub const SKIN_COLOR: [f32; 3] = [225.0 / 255.0, 222.0 / 255.0, 218.0 / 255.0];
/// The color of garment samples (RGB in `[0, 1]`).
pub const GARMENT_COLOR: [f32; 3] = [90.0 / 255.0, 140.0 / 255.0, 210.0 / 255.0];

/// Whether a frame (or a sample) is for training or for testing; serialized `"train"` / `"test"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// A training frame.
    Train,
    /// A test frame.
    Test,
}

/// The split of `n` frames in order: `blocks` contiguous blocks, block `b` (0-based) test when
/// `(b + 1) % test_every == 0` (see the module docs). `blocks` and `test_every` of 0 count as 1.
pub fn block_split(n: usize, blocks: usize, test_every: usize) -> Vec<Split> {
    let (blocks, every) = (blocks.max(1), test_every.max(1));
    (0..n)
        .map(|k| {
            let b = k * blocks / n.max(1);
            if (b + 1) % every == 0 {
                Split::Test
            } else {
                Split::Train
            }
        })
        .collect()
}

crate::names::named! {
    Split, "dataset split" {
        Train = "train": "the training split",
        Test = "test": "the held-out split",
    }
}
