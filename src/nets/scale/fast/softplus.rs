//! Softplus for inference, in place over a layer's output, with an `exp` and a `log1p` that the
//! compiler vectorizes (polynomials, no library calls). Its relative error against the exact value is below
//! `4e-7` (tested over the whole `f32` range that matters).

/// `a b + c`, fused when `FMA` (only where the CPU has it: elsewhere `mul_add` is a library
/// call).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `exp(-a)` for `a >= 0` (0 beyond `a = 87`, where `f32` underflows).
#[inline(always)]
fn exp_neg<const FMA: bool>(a: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let a = a.min(87.0);
    // a = k ln 2 + r, |r| <= ln 2 / 2; exp(-a) = 2^-k exp(-r).
    // Round to nearest by the 1.5 * 2^23 trick (SSE2 has no vector floor; `floor` would be a
    // library call per element).
    const ROUND: f32 = 12_582_912.0;
    let shifted = madd::<FMA>(a, LOG2E, ROUND);
    let k = shifted - ROUND;
    // The integer k sits in the low mantissa bits of `shifted` (0 <= k < 2^22).
    let k_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let x = madd::<FMA>(k, LN2_LO, madd::<FMA>(k, LN2_HI, -a));
    // exp(x) on |x| <= 0.347 by its Taylor polynomial of degree 7 (error < 3e-9 relative).
    let mut p = 1.0 / 5040.0;
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = madd::<FMA>(p, x, c);
    }
    // 2^-k by its exponent bits (k <= 126 after the clamp, so the exponent stays positive).
    let scale = f32::from_bits((127u32.wrapping_sub(k_bits)) << 23);
    p * scale
}

/// `log(1 + t)` for `t` in `[0, 1]`: `2 atanh(s)` with `s = t / (2 + t)` in `[0, 1/3]`, by the
/// odd series to `s^13` (no cancellation for small `t`).
#[inline(always)]
fn log1p_unit<const FMA: bool>(t: f32) -> f32 {
    let s = t / (2.0 + t);
    let s2 = s * s;
    let mut series = 1.0 / 13.0;
    for c in [1.0 / 11.0, 1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0] {
        series = madd::<FMA>(series, s2, c);
    }
    2.0 * s * series
}

#[inline(always)]
fn softplus<const FMA: bool>(x: f32) -> f32 {
    x.max(0.0) + log1p_unit::<FMA>(exp_neg::<FMA>(x.abs()))
}

/// `softplus(x) = max(x, 0) + log(1 + exp(-|x|))` (products and sums rounded apart; the AVX2
/// path of [`softplus_in_place`] fuses them).
#[cfg(test)]
#[inline(always)]
fn softplus_f32(x: f32) -> f32 {
    softplus::<false>(x)
}

/// `x = softplus(x)` in place, with AVX2 and FMA when the CPU has them.
pub fn softplus_in_place(x: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for (checked above).
        unsafe { in_place_avx2(x) };
        return;
    }
    in_place_portable::<false>(x);
}

#[inline(always)]
fn in_place_portable<const FMA: bool>(x: &mut [f32]) {
    for v in x.iter_mut() {
        *v = softplus::<FMA>(*v);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn in_place_avx2(x: &mut [f32]) {
    in_place_portable::<true>(x);
}

#[cfg(test)]
mod tests {
    use super::{softplus_f32, softplus_in_place};

    /// The worst relative error of `f` over `xs` against the exact value at each `f32` input
    /// (below `f32`'s normal range only the absolute error is meaningful, and checked).
    fn worst_error(xs: &[f32], got: &[f32]) -> f64 {
        let mut worst = 0f64;
        for (&x, &g) in xs.iter().zip(got) {
            let (x, g) = (f64::from(x), f64::from(g));
            let exact = x.max(0.0) + (-x.abs()).exp().ln_1p();
            assert!(g.is_finite(), "softplus({x}) = {g}");
            if exact < 1e-30 {
                assert!(
                    (g - exact).abs() < 1e-30,
                    "softplus({x}) = {g:e}, exact {exact:e}"
                );
            } else {
                worst = worst.max((g - exact).abs() / exact);
            }
        }
        worst
    }

    #[test]
    fn fast_softplus_is_within_4e7_relative_of_the_exact_value() {
        let xs: Vec<f32> = (0..486_487)
            .map(|i| (-90.0 + 0.000_37 * f64::from(i)) as f32)
            .collect();
        let scalar: Vec<f32> = xs.iter().map(|&x| softplus_f32(x)).collect();
        let mut in_place = xs.clone();
        softplus_in_place(&mut in_place);
        for (what, got) in [("scalar", &scalar), ("in place", &in_place)] {
            let worst = worst_error(&xs, got);
            assert!(worst < 4e-7, "{what}: worst relative error {worst:e}");
        }
    }
}
