//! The layers of SCALE, each holding its named tensors: 4x4 stride-2 convolutions and transposed
//! convolutions, batch norm (with or without a per-channel affine), linears stored as PyTorch's
//! kernel-1 `Conv1d` (`[out, in, 1]`, so checkpoints load unchanged), and Softplus(beta = 1).

use candle_core::{Tensor, Var, D};

use super::params::{Init, Params, Role};
use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// PyTorch's batch-norm epsilon.
pub const BN_EPS: f64 = 1e-5;
/// PyTorch's batch-norm momentum (weight of the new batch in the running statistics).
pub const BN_MOMENTUM: f64 = 0.1;

// The two convolutions are composed of matrix products and index operations (pad, narrow,
// reshape, stack), whose gradients candle computes exactly: candle 0.9.1's own `conv2d` gives
// wrong values on non-contiguous operands, which its backward pass of `conv2d` and
// `conv_transpose2d` passes it, and 0.9.2's tiled `conv2d` is wrong on some contiguous shapes.

/// Every `step`-th entry of axis `dim` from `start`, `count` of them (`start + step * count`
/// must not exceed the axis).
fn strided(
    x: &Tensor,
    dim: usize,
    start: usize,
    count: usize,
    step: usize,
) -> Result<Tensor, NetsError> {
    let y = x.narrow(dim, start, step * count)?;
    if step == 1 {
        return Ok(y);
    }
    let mut shape = x.dims().to_vec();
    shape[dim] = count;
    shape.insert(dim + 1, step);
    Ok(y.reshape(shape.as_slice())?
        .narrow(dim + 1, 0, 1)?
        .squeeze(dim + 1)?)
}

/// The `kh x kw` patches of `x` `[B, C, H, W]` at stride `stride` with `padding` zeros on every
/// side, as `[B, C, kh * kw, OH, OW]` (taps row major), `OH = (H + 2 padding - kh) / stride + 1`
/// (the same for `OW`). Zero padding: a max pool over it equals PyTorch's (`-inf` padding) only on
/// non-negative inputs.
pub fn patches(
    x: &Tensor,
    [kh, kw]: [usize; 2],
    stride: usize,
    padding: usize,
) -> Result<Tensor, NetsError> {
    let (_, _, h, w) = x.dims4()?;
    if stride == 0 || kh == 0 || kw == 0 || h + 2 * padding < kh || w + 2 * padding < kw {
        return Err(NetsError::Invalid(format!(
            "a {kh}x{kw} window at stride {stride} with padding {padding} does not fit a {h}x{w} map"
        )));
    }
    let (oh, ow) = (
        (h + 2 * padding - kh) / stride + 1,
        (w + 2 * padding - kw) / stride + 1,
    );
    // Extra zeros at the end so that every tap can take `stride * count` entries.
    let extra = |n: usize, k: usize, o: usize| (k - 1 + stride * o).saturating_sub(n + 2 * padding);
    let xp = x
        .pad_with_zeros(2, padding, padding + extra(h, kh, oh))?
        .pad_with_zeros(3, padding, padding + extra(w, kw, ow))?;
    let mut taps = Vec::with_capacity(kh * kw);
    for ky in 0..kh {
        let rows = strided(&xp, 2, ky, oh, stride)?;
        for kx in 0..kw {
            taps.push(strided(&rows, 3, kx, ow, stride)?);
        }
    }
    Ok(Tensor::stack(&taps, 2)?)
}

/// `conv2d(x, w, stride, padding)` (no bias) for a kernel `w` `[out, in, kh, kw]`, by im2col.
///
/// # Errors
/// [`NetsError::Shape`] when `w`'s input channels differ from `x`'s, [`NetsError::Invalid`]
/// when the window does not fit the map.
pub fn conv2d(x: &Tensor, w: &Tensor, stride: usize, padding: usize) -> Result<Tensor, NetsError> {
    let (b, c, _, _) = x.dims4()?;
    let (o, ci, kh, kw) = w.dims4()?;
    if ci != c {
        return Err(NetsError::Shape {
            what: "convolution weight".into(),
            expected: vec![o, c, kh, kw],
            got: w.dims().to_vec(),
        });
    }
    let cols = patches(x, [kh, kw], stride, padding)?;
    let (oh, ow) = (cols.dim(3)?, cols.dim(4)?);
    // [B, C, K, OH, OW] -> [B, C * K, OH * OW], C major as the weight's [in, kh, kw].
    let cols = cols.reshape((b, c * kh * kw, oh * ow))?;
    let wm = w.reshape((o, c * kh * kw))?;
    Ok(wm.broadcast_matmul(&cols)?.reshape((b, o, oh, ow))?)
}

/// `conv2d(x, w, stride 2, padding 1)` for a 4x4 kernel `w` `[out, in, 4, 4]`, by im2col.
pub fn conv4x4_stride2(x: &Tensor, w: &Tensor) -> Result<Tensor, NetsError> {
    let (_, c, h, wd) = x.dims4()?;
    let (o, ci, kh, kw) = w.dims4()?;
    if ci != c || kh != 4 || kw != 4 || h % 2 != 0 || wd % 2 != 0 {
        return Err(NetsError::Shape {
            what: "4x4 stride-2 convolution".into(),
            expected: vec![o, c, 4, 4],
            got: w.dims().to_vec(),
        });
    }
    conv2d(x, w, 2, 1)
}

/// Shifts axis `dim` by `by` in `{-1, 0, 1}` (`y[i] = x[i - by]`), zero filled.
fn shift(x: &Tensor, dim: usize, by: isize) -> Result<Tensor, NetsError> {
    let n = x.dim(dim)?;
    Ok(match by {
        0 => x.clone(),
        1 => x.pad_with_zeros(dim, 1, 0)?.narrow(dim, 0, n)?,
        _ => x.pad_with_zeros(dim, 0, 1)?.narrow(dim, 1, n)?,
    })
}

/// `conv_transpose2d(x, w, stride 2, padding 1)` for a 4x4 kernel `w` `[in, out, 4, 4]`.
///
/// Output row `2m + p` (parity `p`) gathers kernel rows `ky` with `ky = 2 (m - i) + p + 1`:
/// `p = 0` takes `ky = 1` from input row `m` and `ky = 3` from row `m - 1`; `p = 1` takes
/// `ky = 2` from row `m` and `ky = 0` from row `m + 1` (the same for columns). Each tap is one
/// matrix product of the input; the four parity planes are then interleaved.
pub fn conv_transpose4x4_stride2(x: &Tensor, w: &Tensor) -> Result<Tensor, NetsError> {
    let (b, c, h, wd) = x.dims4()?;
    let (ci, o, kh, kw) = w.dims4()?;
    if ci != c || kh != 4 || kw != 4 {
        return Err(NetsError::Shape {
            what: "4x4 stride-2 transposed convolution".into(),
            expected: vec![c, o, 4, 4],
            got: w.dims().to_vec(),
        });
    }
    // z[b, (o, ky, kx), i, j] = sum_c w[c, o, ky, kx] x[b, c, i, j].
    let wm = w.reshape((c, o * 16))?.t()?;
    let z = wm
        .broadcast_matmul(&x.reshape((b, c, h * wd))?)?
        .reshape((b, o, 4, 4, h, wd))?;
    // (kernel index, shift of the input index) per output parity.
    let taps = |p: usize| {
        if p == 0 {
            [(1usize, 0isize), (3, 1)]
        } else {
            [(2, 0), (0, -1)]
        }
    };
    let mut planes = Vec::with_capacity(4);
    for py in 0..2 {
        let mut row = Vec::with_capacity(2);
        for px in 0..2 {
            let mut acc: Option<Tensor> = None;
            for (ky, sy) in taps(py) {
                for (kx, sx) in taps(px) {
                    let t = z
                        .narrow(2, ky, 1)?
                        .narrow(3, kx, 1)?
                        .reshape((b, o, h, wd))?;
                    let t = shift(&shift(&t, 2, sy)?, 3, sx)?;
                    acc = Some(match acc {
                        Some(a) => (a + t)?,
                        None => t,
                    });
                }
            }
            row.push(acc.ok_or_else(|| NetsError::Invalid("no taps".into()))?);
        }
        // [B, O, H, W, 2 (px)]
        planes.push(Tensor::stack(&row, 4)?);
    }
    // [B, O, H, 2 (py), W, 2 (px)] -> [B, O, 2H, 2W]
    Ok(Tensor::stack(&planes, 3)?.reshape((b, o, 2 * h, 2 * wd))?)
}

/// Registers the 4x4 kernel `{name}.weight` of shape `[a, b, 4, 4]`, PyTorch's default
/// initialization for `fan_in` input channels.
fn kernel(
    p: &mut Params,
    name: &str,
    [a, b]: [usize; 2],
    fan_in: usize,
    rng: &mut SplitMix64,
) -> Result<Var, NetsError> {
    let bound = 1.0 / ((fan_in * 16) as f64).sqrt();
    p.add(
        &format!("{name}.weight"),
        &[a, b, 4, 4],
        Role::Param,
        Init::Uniform(bound),
        rng,
    )
}

/// Registers `{name}.bias` `[c]`, uniform in `[-bound, bound]`, when `present`.
pub(crate) fn optional_bias(
    p: &mut Params,
    name: &str,
    c: usize,
    bound: f64,
    present: bool,
    rng: &mut SplitMix64,
) -> Result<Option<Var>, NetsError> {
    present
        .then(|| {
            p.add(
                &format!("{name}.bias"),
                &[c],
                Role::Param,
                Init::Uniform(bound),
                rng,
            )
        })
        .transpose()
}

/// `y` `[B, C, H, W]` plus the per-channel `bias` `[C]`, when there is one.
pub(crate) fn add_channel_bias(y: Tensor, bias: Option<&Var>) -> Result<Tensor, NetsError> {
    Ok(match bias {
        Some(b) => y.broadcast_add(&b.as_tensor().reshape((1, (), 1, 1))?)?,
        None => y,
    })
}

/// A 4x4 convolution, stride 2, padding 1, no bias: halves the resolution.
pub struct Down {
    /// `[out, in, 4, 4]`.
    pub weight: Var,
}

impl Down {
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        c_out: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let weight = kernel(p, name, [c_out, c_in], c_in, rng)?;
        Ok(Self { weight })
    }

    /// `x` `[B, in, H, W]` to `[B, out, H/2, W/2]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        conv4x4_stride2(x, self.weight.as_tensor())
    }
}

/// A 4x4 transposed convolution, stride 2, padding 1: doubles the resolution.
pub struct Up {
    /// `[in, out, 4, 4]` (PyTorch's layout for transposed convolutions).
    pub weight: Var,
    /// `[out]`, on the last block only.
    pub bias: Option<Var>,
}

impl Up {
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        c_out: usize,
        bias: bool,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        // PyTorch computes a transposed convolution's fan-in from the weight's second dimension.
        let bound = 1.0 / ((c_out * 16) as f64).sqrt();
        let weight = kernel(p, name, [c_in, c_out], c_out, rng)?;
        let bias = optional_bias(p, name, c_out, bound, bias, rng)?;
        Ok(Self { weight, bias })
    }

    /// `x` `[B, in, H, W]` to `[B, out, 2H, 2W]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        add_channel_bias(
            conv_transpose4x4_stride2(x, self.weight.as_tensor())?,
            self.bias.as_ref(),
        )
    }
}

/// Batch norm over the channel axis 1 of `[N, C]` or `[B, C, H, W]`: batch statistics in
/// training (biased variance to normalize, unbiased into the running variance, as PyTorch), the
/// running statistics in evaluation; then, when it has one, a per-channel affine.
pub struct Norm {
    /// Running mean `[C]`.
    pub mean: Var,
    /// Running variance `[C]`.
    pub var: Var,
    /// Per-channel scale and shift `[C]`, when the layer has them.
    pub affine: Option<(Var, Var)>,
}

impl Norm {
    /// Registers `{stats}.running_mean`, `{stats}.running_var` and, when `affine` names them,
    /// the scale and shift.
    pub(crate) fn new(
        p: &mut Params,
        stats: &str,
        affine: Option<(&str, &str)>,
        c: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let mean = p.add(
            &format!("{stats}.running_mean"),
            &[c],
            Role::Buffer,
            Init::Constant(0.0),
            rng,
        )?;
        let var = p.add(
            &format!("{stats}.running_var"),
            &[c],
            Role::Buffer,
            Init::Constant(1.0),
            rng,
        )?;
        let affine = match affine {
            Some((g, b)) => Some((
                p.add(g, &[c], Role::Param, Init::Constant(1.0), rng)?,
                p.add(b, &[c], Role::Param, Init::Constant(0.0), rng)?,
            )),
            None => None,
        };
        Ok(Self { mean, var, affine })
    }

    /// The per-channel `(scale, shift)` that evaluation mode applies: `y = scale * x + shift`.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be read.
    pub fn eval_affine(&self) -> Result<(Vec<f32>, Vec<f32>), NetsError> {
        let mean = self.mean.as_tensor().to_vec1::<f32>()?;
        let var = self.var.as_tensor().to_vec1::<f32>()?;
        let (g, b) = match &self.affine {
            Some((g, b)) => (
                g.as_tensor().to_vec1::<f32>()?,
                b.as_tensor().to_vec1::<f32>()?,
            ),
            None => (vec![1.0; mean.len()], vec![0.0; mean.len()]),
        };
        let scale: Vec<f32> = var
            .iter()
            .zip(&g)
            .map(|(v, g)| (f64::from(*g) / (f64::from(*v) + BN_EPS).sqrt()) as f32)
            .collect();
        let shift = mean
            .iter()
            .zip(&scale)
            .zip(&b)
            .map(|((m, s), b)| b - m * s)
            .collect();
        Ok((scale, shift))
    }

    /// Normalizes `x` (`[N, C]` or `[B, C, H, W]`); in training also updates the running
    /// statistics.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor, NetsError> {
        let c = self.mean.dims()[0];
        let bshape: Vec<usize> = (0..x.rank()).map(|d| if d == 1 { c } else { 1 }).collect();
        let y = if train {
            let reduce: Vec<usize> = (0..x.rank()).filter(|&d| d != 1).collect();
            let n = x.elem_count() / c;
            if n < 2 {
                return Err(NetsError::Invalid(format!(
                    "batch norm in training needs at least 2 values per channel, got {n}"
                )));
            }
            let mean = x.mean_keepdim(reduce.as_slice())?;
            let centred = x.broadcast_sub(&mean)?;
            let var = centred.sqr()?.mean_keepdim(reduce.as_slice())?;
            let m = BN_MOMENTUM;
            let new_mean =
                ((self.mean.as_tensor() * (1.0 - m))? + (mean.detach().flatten_all()? * m)?)?;
            let unbiased = n as f64 / (n as f64 - 1.0);
            let new_var = ((self.var.as_tensor() * (1.0 - m))?
                + (var.detach().flatten_all()? * (m * unbiased))?)?;
            self.mean.set(&new_mean)?;
            self.var.set(&new_var)?;
            centred.broadcast_div(&(var + BN_EPS)?.sqrt()?)?
        } else {
            let mean = self.mean.as_tensor().reshape(bshape.as_slice())?;
            let std = (self.var.as_tensor() + BN_EPS)?
                .sqrt()?
                .reshape(bshape.as_slice())?;
            x.broadcast_sub(&mean)?.broadcast_div(&std)?
        };
        Ok(match &self.affine {
            Some((g, b)) => y
                .broadcast_mul(&g.as_tensor().reshape(bshape.as_slice())?)?
                .broadcast_add(&b.as_tensor().reshape(bshape.as_slice())?)?,
            None => y,
        })
    }
}

/// A linear layer stored as a kernel-1 `Conv1d`: weight `[out, in, 1]`, bias `[out]`.
pub struct Linear {
    /// `[out, in, 1]`.
    pub weight: Var,
    /// `[out]`.
    pub bias: Var,
}

impl Linear {
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        c_out: usize,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let bound = 1.0 / (c_in as f64).sqrt();
        let weight = p.add(
            &format!("{name}.weight"),
            &[c_out, c_in, 1],
            Role::Param,
            Init::Uniform(bound),
            rng,
        )?;
        let bias = p.add(
            &format!("{name}.bias"),
            &[c_out],
            Role::Param,
            Init::Uniform(bound),
            rng,
        )?;
        Ok(Self { weight, bias })
    }

    /// The weight as `[out, in]`.
    pub fn matrix(&self) -> Result<Tensor, NetsError> {
        Ok(self.weight.as_tensor().squeeze(2)?)
    }

    /// Columns `start..start + len` of the weight, as `[out, len]`.
    pub fn columns(&self, start: usize, len: usize) -> Result<Tensor, NetsError> {
        Ok(self.matrix()?.narrow(1, start, len)?)
    }

    /// `x` `[N, in]` to `[N, out]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        Ok(x.matmul(&self.matrix()?.t()?)?
            .broadcast_add(self.bias.as_tensor())?)
    }
}

/// Softplus with beta 1, `log(1 + exp(x))`, in the overflow-free form `max(x, 0) + log(1 + exp(-|x|))`.
pub fn softplus(x: &Tensor) -> Result<Tensor, NetsError> {
    let tail = ((x.abs()?.neg()?.exp()? + 1.0)?).log()?;
    Ok((x.relu()? + tail)?)
}

/// LeakyReLU with slope 0.2.
pub fn leaky(x: &Tensor) -> Result<Tensor, NetsError> {
    Ok(candle_nn::ops::leaky_relu(x, 0.2)?)
}

/// Normalizes the last axis to unit length (zero vectors stay zero).
pub fn normalize_last(x: &Tensor) -> Result<Tensor, NetsError> {
    let n = (x.sqr()?.sum_keepdim(D::Minus1)?.sqrt()? + 1e-12)?;
    Ok(x.broadcast_div(&n)?)
}
