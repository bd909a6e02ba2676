//! The CNN backbone: a ResNet in torchvision's layout and tensor names (`conv1`, `bn1`,
//! `layer{i}.{j}.conv{k}`, `.downsample.0/1`), returning every stage's output as one feature map.

use candle_core::{Tensor, Var};

use super::config::{BackboneConfig, BlockKind};
use crate::nets::shared::layers::{add_channel_bias, conv2d, optional_bias, patches, Norm};
use crate::nets::shared::{Init, Params, Role};
use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// A 2D convolution with a square kernel, stride and zero padding, with or without a bias.
pub struct Conv {
    /// `[out, in, k, k]`.
    pub weight: Var,
    /// `[out]`, when the layer has one.
    pub bias: Option<Var>,
    /// The stride.
    pub stride: usize,
    /// Zeros added on every side.
    pub padding: usize,
}

impl Conv {
    /// Registers `{name}.weight` (and `{name}.bias`), PyTorch's default initialization.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        [c_in, c_out]: [usize; 2],
        kernel: usize,
        stride: usize,
        padding: usize,
        bias: bool,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let bound = 1.0 / ((c_in * kernel * kernel) as f64).sqrt();
        let weight = p.add(
            &format!("{name}.weight"),
            &[c_out, c_in, kernel, kernel],
            Role::Param,
            Init::Uniform(bound),
            rng,
        )?;
        let bias = optional_bias(p, name, c_out, bound, bias, rng)?;
        Ok(Self {
            weight,
            bias,
            stride,
            padding,
        })
    }

    /// `x` `[B, in, H, W]` to `[B, out, OH, OW]`.
    ///
    /// # Errors
    /// [`NetsError::Shape`] when `x` has another channel count.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        add_channel_bias(
            conv2d(x, self.weight.as_tensor(), self.stride, self.padding)?,
            self.bias.as_ref(),
        )
    }
}

/// A convolution without bias followed by batch norm (with affine), torchvision's pairing.
pub struct ConvNorm {
    /// The convolution.
    pub conv: Conv,
    /// Its batch norm.
    pub norm: Norm,
}

impl ConvNorm {
    #[allow(clippy::too_many_arguments)]
    fn new(
        p: &mut Params,
        conv: &str,
        bn: &str,
        sizes: [usize; 2],
        kernel: usize,
        stride: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let conv = Conv::new(p, conv, sizes, kernel, stride, kernel / 2, false, rng)?;
        let (w, b) = (format!("{bn}.weight"), format!("{bn}.bias"));
        let norm = Norm::new(p, bn, Some((&w, &b)), sizes[1], rng)?;
        Ok(Self { conv, norm })
    }

    /// Convolution then batch norm (batch statistics when `train`).
    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        self.norm.forward(&self.conv.forward(x)?, train)
    }
}

/// One residual block: basic (two 3x3) or bottleneck (1x1, 3x3, 1x1), the stride on the 3x3, a
/// 1x1 projection of the input when the shape changes; ReLU after the sum.
pub struct ResBlock {
    /// The convolutions in order.
    pub convs: Vec<ConvNorm>,
    /// The projection of the input, when the block changes resolution or channels.
    pub downsample: Option<ConvNorm>,
}

impl ResBlock {
    fn new(
        p: &mut Params,
        name: &str,
        kind: BlockKind,
        [c_in, width]: [usize; 2],
        stride: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let c_out = width * kind.expansion();
        // (input, output, kernel, stride) per convolution.
        let layout: Vec<(usize, usize, usize, usize)> = match kind {
            BlockKind::Basic => vec![(c_in, width, 3, stride), (width, width, 3, 1)],
            BlockKind::Bottleneck => vec![
                (c_in, width, 1, 1),
                (width, width, 3, stride),
                (width, c_out, 1, 1),
            ],
        };
        let mut convs = Vec::with_capacity(layout.len());
        for (k, (i, o, kernel, s)) in layout.into_iter().enumerate() {
            convs.push(ConvNorm::new(
                p,
                &format!("{name}.conv{}", k + 1),
                &format!("{name}.bn{}", k + 1),
                [i, o],
                kernel,
                s,
                rng,
            )?);
        }
        let downsample = (stride != 1 || c_in != c_out)
            .then(|| {
                ConvNorm::new(
                    p,
                    &format!("{name}.downsample.0"),
                    &format!("{name}.downsample.1"),
                    [c_in, c_out],
                    1,
                    stride,
                    rng,
                )
            })
            .transpose()?;
        Ok(Self { convs, downsample })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        let mut y = x.clone();
        let last = self.convs.len() - 1;
        for (k, c) in self.convs.iter().enumerate() {
            y = c.forward(&y, train)?;
            if k < last {
                y = y.relu()?;
            }
        }
        let skip = match &self.downsample {
            Some(d) => d.forward(x, train)?,
            None => x.clone(),
        };
        Ok((y + skip)?.relu()?)
    }
}

/// A 3x3 stride-2 max pool with padding 1 of a non-negative map (after a ReLU, so zero padding
/// equals PyTorch's `-inf` padding).
pub fn max_pool3x3_stride2(x: &Tensor) -> Result<Tensor, NetsError> {
    Ok(patches(x, [3, 3], 2, 1)?.max(2)?)
}

/// The ResNet backbone.
pub struct Backbone {
    /// The stem's convolution and batch norm.
    pub stem: ConvNorm,
    /// Whether a max pool follows the stem.
    pub pool: bool,
    /// The stages, each a list of residual blocks.
    pub stages: Vec<Vec<ResBlock>>,
}

impl Backbone {
    /// Registers the backbone's tensors under `{prefix}.`.
    pub(crate) fn new(
        p: &mut Params,
        prefix: &str,
        c: &BackboneConfig,
        channels: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let stem = ConvNorm::new(
            p,
            &format!("{prefix}.conv1"),
            &format!("{prefix}.bn1"),
            [channels, c.stem],
            c.stem_kernel,
            2,
            rng,
        )?;
        let mut c_in = c.stem;
        let mut stages = Vec::with_capacity(c.widths.len());
        for (i, (&width, &depth)) in c.widths.iter().zip(&c.depths).enumerate() {
            let mut blocks = Vec::with_capacity(depth);
            for j in 0..depth {
                let stride = if i > 0 && j == 0 { 2 } else { 1 };
                blocks.push(ResBlock::new(
                    p,
                    &format!("{prefix}.layer{}.{j}", i + 1),
                    c.block,
                    [c_in, width],
                    stride,
                    rng,
                )?);
                c_in = width * c.block.expansion();
            }
            stages.push(blocks);
        }
        Ok(Self {
            stem,
            pool: c.stem_pool,
            stages,
        })
    }

    /// `x` `[B, C, H, W]` to every stage's output, finest first.
    ///
    /// # Errors
    /// [`NetsError`] when `x` has another channel count or a tensor operation fails.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Vec<Tensor>, NetsError> {
        let mut y = self.stem.forward(x, train)?.relu()?;
        if self.pool {
            y = max_pool3x3_stride2(&y)?;
        }
        let mut maps = Vec::with_capacity(self.stages.len());
        for stage in &self.stages {
            for block in stage {
                y = block.forward(&y, train)?;
            }
            maps.push(y.clone());
        }
        Ok(maps)
    }
}
