//! The UNet for inference: the network's weights copied once into `f32` matrices laid out for the
//! packed products of [`super::packed_gemm`], batch norms folded into a per-channel affine, maps
//! kept pixel-major (`[H * W, C]`, one row per pixel) so a convolution is one product of gathered
//! rows and a skip is a column offset. The same arithmetic as [`Unet::forward`] in evaluation
//! mode (a test holds the two within `1e-5` relative) without a tensor library's per-operation
//! overhead: on darts' 32 x 32 map about 5 ms, where the tensor operations took about 17.

use candle_core::{Device, Tensor};

use super::packed_gemm::{matmul, PackedWeights, Start};
use crate::nets::scale::model::Unet;
use crate::nets::NetsError;

/// A 4x4 convolution, stride 2, padding 1 (no bias): `w` packed as `[(ky, kx, c), o]`.
struct DownConv {
    w: PackedWeights,
    c_in: usize,
    c_out: usize,
}

/// A 4x4 transposed convolution, stride 2, padding 1: `w` packed as `[c, (ky, kx, o)]`, with its
/// bias on the last block.
struct UpConv {
    w: PackedWeights,
    c_out: usize,
    bias: Option<Vec<f32>>,
}

/// `y = scale * x + shift` per channel.
type Affine = (Vec<f32>, Vec<f32>);

/// The UNet in evaluation mode, ready for [`FastUnet::forward`].
pub struct FastUnet {
    down: Vec<DownConv>,
    /// Folded batch norms of down blocks 2-4.
    down_norm: Vec<Affine>,
    up: Vec<UpConv>,
    /// Folded batch norms of up blocks 1-4 (none on the last).
    up_norm: Vec<Option<Affine>>,
}

/// The values of a 4-dimensional kernel tensor and its shape.
fn kernel_values(t: &Tensor) -> Result<(Vec<f32>, [usize; 4]), NetsError> {
    let (a, b, c, d) = t.dims4()?;
    let v = t
        .flatten_all()?
        .to_dtype(candle_core::DType::F32)?
        .to_vec1::<f32>()?;
    Ok((v, [a, b, c, d]))
}

impl FastUnet {
    /// Copies `unet`'s weights and folds its batch norms (their running statistics and affine).
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be read, [`NetsError::Invalid`] for a kernel
    /// that is not 4 x 4.
    pub fn new(unet: &Unet) -> Result<Self, NetsError> {
        let mut down = Vec::with_capacity(5);
        for d in &unet.down {
            let (v, [o, c, kh, kw]) = kernel_values(d.weight.as_tensor())?;
            if (kh, kw) != (4, 4) {
                return Err(NetsError::Invalid(format!("a {kh} x {kw} down kernel")));
            }
            // [o, c, ky, kx] -> [(ky, kx, c), o]
            let mut m = vec![0f32; 16 * c * o];
            for oo in 0..o {
                for cc in 0..c {
                    for t in 0..16 {
                        m[(t * c + cc) * o + oo] = v[(oo * c + cc) * 16 + t];
                    }
                }
            }
            down.push(DownConv {
                w: PackedWeights::new(&m, 16 * c, o),
                c_in: c,
                c_out: o,
            });
        }
        let mut up = Vec::with_capacity(5);
        let mut up_norm = Vec::with_capacity(5);
        for block in &unet.up {
            let (v, [c, o, kh, kw]) = kernel_values(block.up.weight.as_tensor())?;
            if (kh, kw) != (4, 4) {
                return Err(NetsError::Invalid(format!("a {kh} x {kw} up kernel")));
            }
            // [c, o, ky, kx] -> [c, (ky, kx, o)]
            let mut m = vec![0f32; c * 16 * o];
            for cc in 0..c {
                for oo in 0..o {
                    for t in 0..16 {
                        m[cc * 16 * o + t * o + oo] = v[(cc * o + oo) * 16 + t];
                    }
                }
            }
            let bias = match &block.up.bias {
                Some(b) => Some(
                    b.as_tensor()
                        .to_dtype(candle_core::DType::F32)?
                        .to_vec1::<f32>()?,
                ),
                None => None,
            };
            up.push(UpConv {
                w: PackedWeights::new(&m, c, 16 * o),
                c_out: o,
                bias,
            });
            up_norm.push(block.norm.as_ref().map(|n| n.eval_affine()).transpose()?);
        }
        let down_norm = unet
            .down_norm
            .iter()
            .map(|n| n.eval_affine())
            .collect::<Result<_, _>>()?;
        Ok(Self {
            down,
            down_norm,
            up,
            up_norm,
        })
    }

    /// The features `[1, F, R, R]` of one positional map `[1, 3, R, R]` (R a multiple of 32).
    ///
    /// # Errors
    /// [`NetsError::Shape`] for another input shape; [`NetsError::Tensor`] when it cannot be read.
    pub fn forward(&self, posmap: &Tensor) -> Result<Tensor, NetsError> {
        let (b, c, h, w) = posmap.dims4()?;
        if b != 1 || c != 3 || h != w || h % 32 != 0 || h == 0 {
            return Err(NetsError::Shape {
                what: "positional map for the inference UNet".into(),
                expected: vec![1, 3, 32, 32],
                got: posmap.dims().to_vec(),
            });
        }
        let chw = posmap
            .flatten_all()?
            .to_dtype(candle_core::DType::F32)?
            .to_vec1::<f32>()?;
        let mut x = vec![0f32; h * w * 3];
        for ch in 0..3 {
            for p in 0..h * w {
                x[p * 3 + ch] = chw[ch * h * w + p];
            }
        }
        let leaky = |v: &mut [f32]| {
            v.iter_mut()
                .for_each(|x| *x = if *x < 0.0 { 0.2 * *x } else { *x })
        };
        let affine = |v: &mut [f32], (scale, shift): &Affine| {
            let c = scale.len();
            for row in v.chunks_exact_mut(c) {
                for ((x, s), t) in row.iter_mut().zip(scale).zip(shift) {
                    *x = *x * s + t;
                }
            }
        };
        // Down: a1 = leaky(d1), a2..a4 = leaky(bn(d_k)), d5 (not activated).
        let mut size = h;
        // Each activated down output is the next block's input and, later, a skip.
        let mut skips: Vec<(Vec<f32>, usize)> = Vec::with_capacity(4);
        for (k, conv) in self.down[..4].iter().enumerate() {
            let mut y = conv.forward(skips.last().map_or(&x, |(a, _)| a), size);
            size /= 2;
            if k >= 1 {
                affine(&mut y, &self.down_norm[k - 1]);
            }
            leaky(&mut y);
            skips.push((y, conv.c_out));
        }
        let mut input = self.down[4].forward(skips.last().map_or(&x, |(a, _)| a), size);
        size /= 2;
        // Up: u_k = cat(bn(up_k(relu(u_{k-1}))), a_{5-k}); the last without norm or skip.
        let mut channels = self.down[4].c_out;
        for (k, conv) in self.up.iter().enumerate() {
            input.iter_mut().for_each(|x| *x = x.max(0.0));
            let mut y = conv.forward(&input, channels, size);
            size *= 2;
            if let Some(a) = &self.up_norm[k] {
                affine(&mut y, a);
            }
            channels = conv.c_out;
            input = match skips.pop() {
                Some((skip, sc)) if k < 4 => {
                    let total = channels + sc;
                    let mut cat = vec![0f32; size * size * total];
                    for ((row, a), s) in cat
                        .chunks_exact_mut(total)
                        .zip(y.chunks_exact(channels))
                        .zip(skip.chunks_exact(sc))
                    {
                        row[..channels].copy_from_slice(a);
                        row[channels..].copy_from_slice(s);
                    }
                    channels = total;
                    cat
                }
                _ => y,
            };
        }
        let f = channels;
        let mut out = vec![0f32; f * size * size];
        for p in 0..size * size {
            for ch in 0..f {
                out[ch * size * size + p] = input[p * f + ch];
            }
        }
        Ok(Tensor::from_vec(out, (1, f, size, size), &Device::Cpu)?)
    }
}

/// The taps `t = 4 ky + kx` of a 4x4 kernel at stride 2 and padding 1 at pixel `(i, j)`, each with
/// the pixel `(2 i - 1 + ky, 2 j - 1 + kx)` it reaches on a `side x side` map (row-major index),
/// when that is inside the map: the input pixels of a convolution's output pixel, or the output
/// pixels a transposed convolution's input pixel adds to.
fn stride2_taps(i: usize, j: usize, side: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..16).filter_map(move |t| {
        let y = (2 * i + t / 4).checked_sub(1)?;
        let x = (2 * j + t % 4).checked_sub(1)?;
        (y < side && x < side).then_some((t, y * side + x))
    })
}

impl DownConv {
    /// `x` `[size * size, c_in]` to `[(size / 2)^2, c_out]`.
    fn forward(&self, x: &[f32], size: usize) -> Vec<f32> {
        let (c, o, half) = (self.c_in, self.c_out, size / 2);
        let k = 16 * c;
        // im2col: one row per output pixel, its 16 taps' input rows side by side (zero outside).
        let mut cols = vec![0f32; half * half * k];
        for oy in 0..half {
            for ox in 0..half {
                let row = &mut cols[(oy * half + ox) * k..][..k];
                for (t, p) in stride2_taps(oy, ox, size) {
                    row[t * c..(t + 1) * c].copy_from_slice(&x[p * c..][..c]);
                }
            }
        }
        let mut y = vec![0f32; half * half * o];
        matmul(&cols, k, half * half, &self.w, &mut y, o, Start::Accumulate);
        y
    }
}

impl UpConv {
    /// `x` `[size * size, c_in]` to `[(2 size)^2, c_out]`: every input pixel's product with the
    /// kernel, `z[i, (ky, kx, o)]`, added into output pixel `(2 iy - 1 + ky, 2 ix - 1 + kx)`.
    fn forward(&self, x: &[f32], c_in: usize, size: usize) -> Vec<f32> {
        let o = self.c_out;
        let mut z = vec![0f32; size * size * 16 * o];
        matmul(
            x,
            c_in,
            size * size,
            &self.w,
            &mut z,
            16 * o,
            Start::Accumulate,
        );
        let big = 2 * size;
        let mut y = vec![0f32; big * big * o];
        if let Some(b) = &self.bias {
            for row in y.chunks_exact_mut(o) {
                row.copy_from_slice(b);
            }
        }
        for iy in 0..size {
            for ix in 0..size {
                let zi = &z[(iy * size + ix) * 16 * o..][..16 * o];
                for (t, p) in stride2_taps(iy, ix, big) {
                    let dst = &mut y[p * o..][..o];
                    for (d, s) in dst.iter_mut().zip(&zi[t * o..(t + 1) * o]) {
                        *d += s;
                    }
                }
            }
        }
        y
    }
}
