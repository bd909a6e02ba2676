//! The SCALE network as its supplementary S1.1 describes it and as the official code builds it:
//! a UNet that encodes the UV positional map into per-pixel features, and an 8-layer MLP that
//! moves the points of each patch (residuals), with normal and color heads.
//!
//! Tensor names follow the official code's `model_state` (`unet.conv2.conv.weight`,
//! `map2Dto3D.conv5.weight`, ...) so that its checkpoints load after the conditional batch norm is
//! folded ([`super::checkpoint`]); the up blocks' batch-norm affine is `unet.<block>.bn.gamma` /
//! `.beta` and the color head, which the official decoder lacks, is `map2Dto3D.conv6T..conv8T`.

use candle_core::{Tensor, D};

use crate::nets::shared::layers::{leaky, softplus, Down, Linear, Norm, Up};
use crate::nets::shared::Params;
use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// The sizes of a SCALE network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ScaleConfig {
    /// Filters of the UNet's first block (`nf`; the official default is 32).
    pub filters: usize,
    /// Channels of the per-pixel feature the UNet outputs (64).
    pub features: usize,
    /// Width of the MLP's hidden layers (256).
    pub hidden: usize,
    /// Whether the MLP has the color head (S1.1; the official decoder has none).
    pub color: bool,
}

impl Default for ScaleConfig {
    fn default() -> Self {
        Self {
            filters: 32,
            features: 64,
            hidden: 256,
            color: true,
        }
    }
}

impl ScaleConfig {
    /// The MLP's input width: the feature, the pixel's `(u, v)` and the point's `(p, q)`.
    pub fn mlp_input(&self) -> usize {
        self.features + 4
    }

    /// Checks that every size is usable.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] naming the size that is zero or too large.
    pub fn check(&self) -> Result<(), NetsError> {
        for (name, v) in [
            ("filters", self.filters),
            ("features", self.features),
            ("hidden", self.hidden),
        ] {
            if v == 0 || v > 4096 {
                return Err(NetsError::Invalid(format!(
                    "SCALE {name} = {v} is not in 1..=4096"
                )));
            }
        }
        Ok(())
    }
}

/// One up block: ReLU, transposed convolution, batch norm with affine (none on the last).
pub(crate) struct UpBlock {
    pub(crate) up: Up,
    pub(crate) norm: Option<Norm>,
}

impl UpBlock {
    fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        c_out: usize,
        last: bool,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let up = Up::new(p, &format!("{name}.up"), c_in, c_out, last, rng)?;
        let norm = if last {
            None
        } else {
            let (g, b) = (format!("{name}.bn.gamma"), format!("{name}.bn.beta"));
            Some(Norm::new(
                p,
                &format!("{name}.bn.bn"),
                Some((&g, &b)),
                c_out,
                rng,
            )?)
        };
        Ok(Self { up, norm })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        let y = self.up.forward(&x.relu()?)?;
        match &self.norm {
            Some(n) => n.forward(&y, train),
            None => Ok(y),
        }
    }
}

/// The UNet of S1.1 (official `UnetCond5DS`): five down blocks, five up blocks with skips.
pub struct Unet {
    pub(crate) down: [Down; 5],
    pub(crate) down_norm: [Norm; 3],
    pub(crate) up: [UpBlock; 5],
}

impl Unet {
    fn new(p: &mut Params, c: &ScaleConfig, rng: &mut SplitMix64) -> Result<Self, NetsError> {
        let f = c.filters;
        let down_sizes = [
            (3, f),
            (f, 2 * f),
            (2 * f, 4 * f),
            (4 * f, 8 * f),
            (8 * f, 8 * f),
        ];
        let mut down = Vec::with_capacity(5);
        for (k, (i, o)) in down_sizes.iter().enumerate() {
            down.push(Down::new(
                p,
                &format!("unet.conv{}.conv", k + 1),
                *i,
                *o,
                rng,
            )?);
        }
        let mut down_norm = Vec::with_capacity(3);
        for (k, (_, o)) in down_sizes.iter().enumerate().take(4).skip(1) {
            down_norm.push(Norm::new(
                p,
                &format!("unet.conv{}.bn", k + 1),
                None,
                *o,
                rng,
            )?);
        }
        let up_sizes = [
            ("upconv1", 8 * f, 8 * f),
            ("upconv2", 16 * f, 4 * f),
            ("upconv3", 8 * f, 2 * f),
            ("upconvC4", 4 * f, f),
            ("upconvC5", 2 * f, c.features),
        ];
        let mut up = Vec::with_capacity(5);
        for (k, (name, i, o)) in up_sizes.iter().enumerate() {
            up.push(UpBlock::new(
                p,
                &format!("unet.{name}"),
                *i,
                *o,
                k == 4,
                rng,
            )?);
        }
        let fail = || NetsError::Invalid("UNet block count".into());
        Ok(Self {
            down: down.try_into().map_err(|_| fail())?,
            down_norm: down_norm.try_into().map_err(|_| fail())?,
            up: up.try_into().map_err(|_| fail())?,
        })
    }

    /// `x` `[B, 3, R, R]` to features `[B, features, R, R]`.
    ///
    /// The official blocks apply their LeakyReLU in place, so the skips concatenated on the way
    /// up are the *activated* outputs of the down blocks; this does the same.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when `x` is not `[B, 3, R, R]` with `R` the network's input size or
    /// a tensor operation fails.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        let d1 = self.down[0].forward(x)?;
        let a1 = leaky(&d1)?;
        let d2 = self.down_norm[0].forward(&self.down[1].forward(&a1)?, train)?;
        let a2 = leaky(&d2)?;
        let d3 = self.down_norm[1].forward(&self.down[2].forward(&a2)?, train)?;
        let a3 = leaky(&d3)?;
        let d4 = self.down_norm[2].forward(&self.down[3].forward(&a3)?, train)?;
        let a4 = leaky(&d4)?;
        let d5 = self.down[4].forward(&a4)?;
        let u1 = Tensor::cat(&[&self.up[0].forward(&d5, train)?, &a4], 1)?;
        let u2 = Tensor::cat(&[&self.up[1].forward(&u1, train)?, &a3], 1)?;
        let u3 = Tensor::cat(&[&self.up[2].forward(&u2, train)?, &a2], 1)?;
        let u4 = Tensor::cat(&[&self.up[3].forward(&u3, train)?, &a1], 1)?;
        self.up[4].forward(&u4, train)
    }
}

/// A hidden layer of the MLP: linear, batch norm, Softplus.
pub struct Hidden {
    /// The linear.
    pub linear: Linear,
    /// Its batch norm (with affine).
    pub norm: Norm,
}

impl Hidden {
    fn new(
        p: &mut Params,
        conv: &str,
        bn: &str,
        c_in: usize,
        c_out: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let linear = Linear::new(p, &format!("map2Dto3D.{conv}"), c_in, c_out, rng)?;
        let (w, b) = (
            format!("map2Dto3D.{bn}.weight"),
            format!("map2Dto3D.{bn}.bias"),
        );
        let norm = Norm::new(p, &format!("map2Dto3D.{bn}"), Some((&w, &b)), c_out, rng)?;
        Ok(Self { linear, norm })
    }

    fn activate(&self, pre: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        softplus(&self.norm.forward(pre, train)?)
    }
}

/// One output head: two hidden layers and a linear to 3 values.
pub struct Head {
    /// Layers 6 and 7.
    pub hidden: [Hidden; 2],
    /// Layer 8.
    pub out: Linear,
}

impl Head {
    fn new(
        p: &mut Params,
        suffix: &str,
        h: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let h6 = Hidden::new(
            p,
            &format!("conv6{suffix}"),
            &format!("bn6{suffix}"),
            h,
            h,
            rng,
        )?;
        let h7 = Hidden::new(
            p,
            &format!("conv7{suffix}"),
            &format!("bn7{suffix}"),
            h,
            h,
            rng,
        )?;
        let out = Linear::new(p, &format!("map2Dto3D.conv8{suffix}"), h, 3, rng)?;
        Ok(Self {
            hidden: [h6, h7],
            out,
        })
    }

    fn forward(&self, x5: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        let x6 = self.hidden[0].activate(&self.hidden[0].linear.forward(x5)?, train)?;
        let x7 = self.hidden[1].activate(&self.hidden[1].linear.forward(&x6)?, train)?;
        self.out.forward(&x7)
    }
}

/// The MLP of S1.1 (official `ShapeDecoder`): layers 1-5 shared, the input skipped into layer 5,
/// three heads from layer 5's output.
pub struct Decoder {
    /// Layers 1-5.
    pub trunk: [Hidden; 5],
    /// Residuals (local frame).
    pub residual: Head,
    /// Normals (local frame, not normalized).
    pub normal: Head,
    /// Colors (before the sigmoid), when the network has them.
    pub color: Option<Head>,
}

impl Decoder {
    /// The width of a patch row of [`Decoder::forward`]: the patch's feature and its `(u, v)`.
    pub fn patch_width(&self) -> usize {
        self.trunk[0].linear.weight.dims()[1] - 2
    }

    fn new(p: &mut Params, c: &ScaleConfig, rng: &mut SplitMix64) -> Result<Self, NetsError> {
        let (i, h) = (c.mlp_input(), c.hidden);
        let sizes = [(i, h), (h, h), (h, h), (h, h), (i + h, h)];
        let mut trunk = Vec::with_capacity(5);
        for (k, (a, b)) in sizes.iter().enumerate() {
            trunk.push(Hidden::new(
                p,
                &format!("conv{}", k + 1),
                &format!("bn{}", k + 1),
                *a,
                *b,
                rng,
            )?);
        }
        let residual = Head::new(p, "", h, rng)?;
        let normal = Head::new(p, "N", h, rng)?;
        let color = c.color.then(|| Head::new(p, "T", h, rng)).transpose()?;
        Ok(Self {
            trunk: trunk
                .try_into()
                .map_err(|_| NetsError::Invalid("MLP layer count".into()))?,
            residual,
            normal,
            color,
        })
    }

    /// Runs the MLP on every point of every patch. `patch` `[P, features + 2]` holds each patch's
    /// feature and `(u, v)`; `pq` `[M, 2]` the points' patch coordinates, the same for every
    /// patch. Returns residuals, raw normals and colors (after the sigmoid), each `[P, M, 3]`.
    ///
    /// The input layers are linear in the concatenated input, so their patch part is computed
    /// once per patch and their point part once per `(p, q)`, then broadcast: the same values as
    /// running the layer on every `(patch, point)` row.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when `patch` or `pq` is not two-dimensional or does not match the
    /// layers' widths, or another tensor operation fails.
    pub fn forward(
        &self,
        patch: &Tensor,
        pq: &Tensor,
        train: bool,
    ) -> Result<(Tensor, Tensor, Option<Tensor>), NetsError> {
        let (n_patch, width) = patch.dims2()?;
        let m = pq.dims2()?.0;
        let split = |layer: &Linear| -> Result<Tensor, NetsError> {
            let per_patch = patch.matmul(&layer.columns(0, width)?.t()?)?;
            let per_point = pq.matmul(&layer.columns(width, 2)?.t()?)?;
            let h = per_patch.dim(1)?;
            Ok(per_patch
                .unsqueeze(1)?
                .broadcast_add(&per_point.unsqueeze(0)?)?
                .reshape((n_patch * m, h))?)
        };
        let l1 = &self.trunk[0];
        let pre1 = split(&l1.linear)?.broadcast_add(l1.linear.bias.as_tensor())?;
        let mut x = l1.activate(&pre1, train)?;
        for layer in &self.trunk[1..4] {
            x = layer.activate(&layer.linear.forward(&x)?, train)?;
        }
        let l5 = &self.trunk[4];
        let skip = l5.linear.columns(width + 2, x.dim(1)?)?;
        let pre5 = (split(&l5.linear)? + x.matmul(&skip.t()?)?)?
            .broadcast_add(l5.linear.bias.as_tensor())?;
        let x5 = l5.activate(&pre5, train)?;
        let shape = (n_patch, m, 3);
        let residuals = self.residual.forward(&x5, train)?.reshape(shape)?;
        let normals = self.normal.forward(&x5, train)?.reshape(shape)?;
        let colors = match &self.color {
            Some(head) => {
                Some(candle_nn::ops::sigmoid(&head.forward(&x5, train)?)?.reshape(shape)?)
            }
            None => None,
        };
        Ok((residuals, normals, colors))
    }
}

/// What the network predicts for a batch, in the local frames of the patches.
pub struct ScaleOutput {
    /// UNet features `[B, features, R, R]`.
    pub features: Tensor,
    /// Residuals `[B, K, M, 3]` (local frame).
    pub residuals: Tensor,
    /// Raw normals `[B, K, M, 3]` (local frame, not normalized).
    pub normals: Tensor,
    /// Colors in `[0, 1]`, `[B, K, M, 3]`, when the network has the color head.
    pub colors: Option<Tensor>,
}

/// The SCALE network: UNet, MLP and their named tensors.
pub struct ScaleNet {
    /// The sizes.
    pub config: ScaleConfig,
    /// Every named tensor.
    pub params: Params,
    /// The encoder.
    pub unet: Unet,
    /// The decoder.
    pub decoder: Decoder,
}

impl ScaleNet {
    /// Makes the untrained network predict the body itself: the residual head's last linear
    /// (`map2Dto3D.conv8`) set to zero, so no point moves off its basis, and the normal head's
    /// (`map2Dto3D.conv8_n`) to the constant local `(0, 0, 1)`, the frame's third axis, the
    /// body triangle's normal. With [`Basis::Surface`](super::Basis::Surface) training then
    /// starts from the undressed body instead of from residuals of tens of centimetres and random
    /// normals. The other layers keep their initialization; the two set layers get their
    /// gradients from the first step and the layers before them from the second.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be set.
    pub fn start_at_body(&self) -> Result<(), NetsError> {
        let (res, nrm) = (&self.decoder.residual.out, &self.decoder.normal.out);
        for v in [&res.weight, &res.bias, &nrm.weight] {
            v.set(&v.as_tensor().zeros_like()?)?;
        }
        let up = Tensor::new(&[0f32, 0.0, 1.0], nrm.bias.device())?;
        nrm.bias.set(&up.to_dtype(nrm.bias.dtype())?)?;
        Ok(())
    }

    /// A network with PyTorch's default initialization drawn from `seed` (uniform in
    /// `±1/sqrt(fan_in)`; batch norm at identity).
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when the config is unusable.
    pub fn new(config: ScaleConfig, seed: u64) -> Result<Self, NetsError> {
        config.check()?;
        let mut rng = SplitMix64::new(seed);
        let mut params = Params::default();
        let unet = Unet::new(&mut params, &config, &mut rng)?;
        let decoder = Decoder::new(&mut params, &config, &mut rng)?;
        Ok(Self {
            config,
            params,
            unet,
            decoder,
        })
    }

    /// Runs the network on the positional maps `posmap` `[B, 3, R, R]` at the valid pixels
    /// `pixels` (`u32` flat indices `row * R + col`, `[K]`) with their `(u, v)` `[K, 2]`, for the
    /// patch points `pq` `[M, 2]`. `train` selects batch statistics (and updates the running ones).
    ///
    /// # Errors
    /// [`NetsError::Shape`] when an input has the wrong shape, [`NetsError::Tensor`] when a tensor
    /// operation fails.
    pub fn forward(
        &self,
        posmap: &Tensor,
        pixels: &Tensor,
        uv: &Tensor,
        pq: &Tensor,
        train: bool,
    ) -> Result<ScaleOutput, NetsError> {
        let (b, c, h, w) = posmap.dims4()?;
        if c != 3 || h != w || h < 32 || !h.is_power_of_two() {
            return Err(NetsError::Shape {
                what: "positional map (a power of two, at least 32)".into(),
                expected: vec![
                    b,
                    3,
                    h.max(32).next_power_of_two(),
                    h.max(32).next_power_of_two(),
                ],
                got: posmap.dims().to_vec(),
            });
        }
        let k = pixels.dims1()?;
        if uv.dims() != [k, 2] || pq.rank() != 2 || pq.dim(1)? != 2 {
            return Err(NetsError::Shape {
                what: "uv [K, 2] and pq [M, 2]".into(),
                expected: vec![k, 2],
                got: uv.dims().to_vec(),
            });
        }
        let features = self.unet.forward(posmap, train)?;
        let f = features.dim(1)?;
        let per_pixel = features
            .reshape((b, f, h * w))?
            .index_select(pixels, 2)?
            .transpose(1, 2)?
            .reshape((b * k, f))?;
        let uv = uv
            .unsqueeze(0)?
            .broadcast_as((b, k, 2))?
            .reshape((b * k, 2))?;
        let patch = Tensor::cat(&[&per_pixel, &uv], D::Minus1)?;
        let (r, n, col) = self.decoder.forward(&patch, pq, train)?;
        let m = pq.dim(0)?;
        let shape = (b, k, m, 3);
        Ok(ScaleOutput {
            features,
            residuals: r.reshape(shape)?,
            normals: n.reshape(shape)?,
            colors: col.map(|t| t.reshape(shape)).transpose()?,
        })
    }
}
