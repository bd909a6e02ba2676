//! The train/test split of a dataset's frames or samples, shared by both plug-ins' data.

use serde::{Deserialize, Serialize};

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

