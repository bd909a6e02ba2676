//! The spatial transformer modules of the seed (Fig. 5), translation only, their last layer
//! zero-initialized so that they start as the identity: the image-guided STM (two 3x3 stride-2
//! convolutions of the deepest feature map, flatten, two linears to one translation per line,
//! Eq. 1) and the GCN-guided STM (the same with linears in place of the convolutions, one
//! translation per vertex).

use candle_core::Tensor;

use super::backbone::Conv;
use crate::nets::shared::layers::Linear;
use crate::nets::shared::Params;
use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// A linear layer whose weight and bias start at zero.
fn zero_linear(
    p: &mut Params,
    name: &str,
    c_in: usize,
    c_out: usize,
    rng: &mut SplitMix64,
) -> Result<Linear, NetsError> {
    let l = Linear::new(p, name, c_in, c_out, rng)?;
    l.weight.set(&l.weight.as_tensor().zeros_like()?)?;
    l.bias.set(&l.bias.as_tensor().zeros_like()?)?;
    Ok(l)
}

/// The image-guided STM of one line slot: `t = fc2(ReLU(fc1(flatten(ReLU(conv2(ReLU(conv1 X)))))))`.
pub struct ImageStm {
    /// 3x3 stride-2 convolution of the deepest feature map.
    pub conv1: Conv,
    /// 3x3 stride-2 convolution.
    pub conv2: Conv,
    /// Flattened features to the hidden width.
    pub fc1: Linear,
    /// Hidden width to the translation (zero at initialization).
    pub fc2: Linear,
}

impl ImageStm {
    /// Registers STM `{name}` for a deepest map of `c_in` channels and `map` `(height, width)`.
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        map: (usize, usize),
        [channels, hidden]: [usize; 2],
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let conv1 = Conv::new(
            p,
            &format!("{name}.conv1"),
            [c_in, channels],
            3,
            2,
            1,
            true,
            rng,
        )?;
        let conv2 = Conv::new(
            p,
            &format!("{name}.conv2"),
            [channels, channels],
            3,
            2,
            1,
            true,
            rng,
        )?;
        let side = |n: usize| n.div_ceil(2).div_ceil(2);
        let flat = channels * side(map.0) * side(map.1);
        let fc1 = Linear::new(p, &format!("{name}.fc1"), flat, hidden, rng)?;
        let fc2 = zero_linear(p, &format!("{name}.fc2"), hidden, 3, rng)?;
        Ok(Self {
            conv1,
            conv2,
            fc1,
            fc2,
        })
    }

    /// The deepest feature map `x` `[B, C, h, w]` to one translation per image `[B, 3]`.
    ///
    /// # Errors
    /// [`NetsError`] when `x` does not have the map's shape.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        let y = self.conv1.forward(x)?.relu()?;
        let y = self.conv2.forward(&y)?.relu()?;
        let y = y.flatten_from(1)?;
        self.fc2.forward(&self.fc1.forward(&y)?.relu()?)
    }
}

/// The GCN-guided STM of one line slot: `t_i = fc3(ReLU(fc2(ReLU(fc1 z_i))))` per vertex.
pub struct GcnStm {
    /// Hidden features to the STM width.
    pub fc1: Linear,
    /// STM width to STM width.
    pub fc2: Linear,
    /// STM width to the translation (zero at initialization).
    pub fc3: Linear,
}

impl GcnStm {
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        hidden: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        Ok(Self {
            fc1: Linear::new(p, &format!("{name}.fc1"), c_in, hidden, rng)?,
            fc2: Linear::new(p, &format!("{name}.fc2"), hidden, hidden, rng)?,
            fc3: zero_linear(p, &format!("{name}.fc3"), hidden, 3, rng)?,
        })
    }

    /// Vertex features `z` `[B, n, C]` to translations `[B, n, 3]`.
    ///
    /// # Errors
    /// [`NetsError`] when `z` has another width.
    pub fn forward(&self, z: &Tensor) -> Result<Tensor, NetsError> {
        let (b, n, c) = z.dims3()?;
        let y = z.reshape((b * n, c))?;
        let y = self.fc1.forward(&y)?.relu()?;
        let y = self.fc2.forward(&y)?.relu()?;
        Ok(self.fc3.forward(&y)?.reshape((b, n, 3))?)
    }
}
