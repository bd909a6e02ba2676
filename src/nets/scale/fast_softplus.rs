//! Softplus for inference: `softplus(x + b)` fused with the bias add, in one pass over the
//! layer's output, with an `exp` and a `log1p` that the compiler vectorizes (polynomials, no
//! library calls), split over threads. Its relative error against the exact value is below
//! `4e-7` (tested over the whole `f32` range that matters).

use candle_core::{CpuStorage, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::nets::NetsError;

/// `exp(-a)` for `a >= 0` (0 beyond `a = 87`, where `f32` underflows).
#[inline(always)]
fn exp_neg(a: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let a = a.min(87.0);
    // a = k ln 2 + r, |r| <= ln 2 / 2; exp(-a) = 2^-k exp(-r).
    // Round to nearest by the 1.5 * 2^23 trick (SSE2 has no vector floor; `floor` would be a
    // library call per element).
    const ROUND: f32 = 12_582_912.0;
    let shifted = a * LOG2E + ROUND;
    let k = shifted - ROUND;
    // The integer k sits in the low mantissa bits of `shifted` (0 <= k < 2^22).
    let k_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let r = (a - k * LN2_HI) - k * LN2_LO;
    let x = -r;
    // exp(x) on |x| <= 0.347 by its Taylor polynomial of degree 7 (error < 3e-9 relative).
    let p = 1.0
        + x * (1.0
            + x * (0.5
                + x * (1.0 / 6.0
                    + x * (1.0 / 24.0
                        + x * (1.0 / 120.0 + x * (1.0 / 720.0 + x * (1.0 / 5040.0)))))));
    // 2^-k by its exponent bits (k <= 126 after the clamp, so the exponent stays positive).
    let scale = f32::from_bits((127u32.wrapping_sub(k_bits)) << 23);
    p * scale
}

/// `log(1 + t)` for `t` in `[0, 1]`: `2 atanh(s)` with `s = t / (2 + t)` in `[0, 1/3]`, by the
/// odd series to `s^13` (no cancellation for small `t`).
#[inline(always)]
fn log1p_unit(t: f32) -> f32 {
    let s = t / (2.0 + t);
    let s2 = s * s;
    let series = 1.0
        + s2 * (1.0 / 3.0
            + s2 * (1.0 / 5.0
                + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0 + s2 * (1.0 / 13.0))))));
    2.0 * s * series
}

/// `softplus(x) = max(x, 0) + log(1 + exp(-|x|))`.
#[inline(always)]
pub fn softplus_f32(x: f32) -> f32 {
    x.max(0.0) + log1p_unit(exp_neg(x.abs()))
}

/// `out = softplus(x + b)` row by row (`b` one row long), with AVX2 and FMA when the CPU has them.
pub fn bias_softplus_rows(out: &mut [f32], x: &[f32], b: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for (checked above).
        unsafe { rows_avx2(out, x, b) };
        return;
    }
    rows_portable(out, x, b);
}

#[inline(always)]
fn rows_portable(out: &mut [f32], x: &[f32], b: &[f32]) {
    let c = b.len();
    for (orow, xrow) in out.chunks_exact_mut(c).zip(x.chunks_exact(c)) {
        let (orow, xrow) = (&mut orow[..c], &xrow[..c]);
        for i in 0..c {
            orow[i] = softplus_f32(xrow[i] + b[i]);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rows_avx2(out: &mut [f32], x: &[f32], b: &[f32]) {
    rows_portable(out, x, b);
}

/// The fused `softplus(x + bias)` over rows of `x` `[N, C]` with `bias` `[C]`.
struct BiasSoftplus;

impl CustomOp2 for BiasSoftplus {
    fn name(&self) -> &'static str {
        "darts-bias-softplus"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (CpuStorage::F32(x), CpuStorage::F32(b)) = (s1, s2) else {
            candle_core::bail!("bias-softplus takes f32 tensors");
        };
        let (Some((x0, x1)), Some((b0, b1))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            candle_core::bail!("bias-softplus takes contiguous tensors");
        };
        let (x, b) = (&x[x0..x1], &b[b0..b1]);
        let c = b.len();
        if c == 0 || x.len() % c != 0 || l1.dims().last() != Some(&c) {
            candle_core::bail!("bias-softplus: {:?} does not end in {c}", l1.dims());
        }
        let mut out = vec![0f32; x.len()];
        const ROWS: usize = 256;
        out.par_chunks_mut(ROWS * c)
            .zip(x.par_chunks(ROWS * c))
            .for_each(|(o, xs)| bias_softplus_rows(o, xs, b));
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// `softplus(x + bias)` for `x` `[N, C]` and `bias` `[C]`, without autograd (inference only).
///
/// # Errors
/// [`NetsError::Tensor`] when the tensors are not `f32` or the shapes do not match.
pub fn bias_softplus(x: &Tensor, bias: &Tensor) -> Result<Tensor, NetsError> {
    Ok(x.contiguous()?
        .apply_op2_no_bwd(&bias.contiguous()?, &BiasSoftplus)?)
}

#[cfg(test)]
mod tests {
    use super::softplus_f32;

    #[test]
    fn fast_softplus_is_within_4e7_relative_of_the_exact_value() {
        let mut worst = 0f64;
        let mut x = -90.0f64;
        while x < 90.0 {
            let exact = x.max(0.0) + (-x.abs()).exp().ln_1p();
            let got = f64::from(softplus_f32(x as f32));
            // Compare at the f32 input actually used.
            let xf = f64::from(x as f32);
            let exact_f = xf.max(0.0) + (-xf.abs()).exp().ln_1p();
            assert!(exact.is_finite() && got.is_finite());
            if exact_f < 1e-30 {
                // Below f32's normal range (x < -69): only the absolute error is meaningful.
                assert!(
                    (got - exact_f).abs() < 1e-30,
                    "softplus({xf}) = {got:e}, exact {exact_f:e}"
                );
            } else {
                worst = worst.max((got - exact_f).abs() / exact_f);
            }
            x += 0.000_37;
        }
        assert!(worst < 4e-7, "worst relative error {worst:e}");
    }
}
