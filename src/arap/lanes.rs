//! Four-lane `f64` arithmetic for kernels that run the same steps on four cells at once.
//!
//! Plain element-wise code on `[f64; 4]`: the compiler turns each operation into one vector
//! instruction (two on SSE2, one with AVX2). No fused multiply-add is formed, so every lane rounds
//! exactly as the scalar code would.

use std::ops::{Add, Div, Mul, Sub};

/// Lanes per vector.
pub const LANES: usize = 4;

/// Four `f64` lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct F4(pub [f64; LANES]);

/// One flag per lane.
pub(crate) type Mask = [bool; LANES];

impl F4 {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Self([x; LANES])
    }

    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (o, b) in out.iter_mut().zip(other.0) {
            *o = f(*o, b);
        }
        Self(out)
    }

    /// `self > 0` per lane (false for NaN).
    #[inline(always)]
    pub fn positive(self) -> Mask {
        self.0.map(|x| x > 0.0)
    }

    /// `self <= bound` per lane (false for NaN).
    #[inline(always)]
    pub fn at_most(self, bound: f64) -> Mask {
        self.0.map(|x| x <= bound)
    }

    /// `on` where `mask` is set, `off` elsewhere.
    #[inline(always)]
    pub fn select(mask: Mask, on: Self, off: Self) -> Self {
        let mut out = off.0;
        for ((o, m), x) in out.iter_mut().zip(mask).zip(on.0) {
            if m {
                *o = x;
            }
        }
        Self(out)
    }
}

impl Add for F4 {
    type Output = Self;
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self.zip(other, |a, b| a + b)
    }
}

impl Sub for F4 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        self.zip(other, |a, b| a - b)
    }
}

impl Mul for F4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, other: Self) -> Self {
        self.zip(other, |a, b| a * b)
    }
}

impl Div for F4 {
    type Output = Self;
    #[inline(always)]
    fn div(self, other: Self) -> Self {
        self.zip(other, |a, b| a / b)
    }
}

impl Mul<f64> for F4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, k: f64) -> Self {
        Self(self.0.map(|a| a * k))
    }
}

/// Lane-wise `a & b`.
#[inline(always)]
pub(crate) fn and(a: Mask, b: Mask) -> Mask {
    let mut out = a;
    for (o, b) in out.iter_mut().zip(b) {
        *o &= b;
    }
    out
}

/// Four 3x3 matrices, row-major: entry `(i, j)` at `3 i + j`.
pub(crate) type M4 = [F4; 9];

/// `a b` per lane.
#[inline(always)]
pub(crate) fn matmul(a: &M4, b: &M4) -> M4 {
    let mut c = [F4::splat(0.0); 9];
    for i in 0..3 {
        for j in 0..3 {
            c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        }
    }
    c
}

/// `a^T` per lane.
#[inline(always)]
pub(crate) fn transpose(a: &M4) -> M4 {
    [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]
}

/// `on` where `mask` is set, `off` elsewhere, entry by entry.
#[inline(always)]
pub(crate) fn select(mask: Mask, on: &M4, off: &M4) -> M4 {
    let mut out = *off;
    for (o, &x) in out.iter_mut().zip(on) {
        *o = F4::select(mask, x, *o);
    }
    out
}
