//! Anderson acceleration of a fixed-point iteration `x <- G(x)` (type II, Walker & Ni 2011), as used
//! for local/global solvers by Peng et al. 2018. The caller keeps the energy safeguard.

use nalgebra::{DMatrix, DVector};

use super::quasi_newton::{axpy, combine, dot};
use crate::mesh::Vec3;

/// History of the last `m` differences of iterates and residuals, preallocated.
pub(crate) struct Anderson {
    m: usize,
    /// Columns: differences of G values and of residuals, in a ring of `m` slots.
    dg: Vec<Vec<Vec3>>,
    df: Vec<Vec<Vec3>>,
    prev_g: Vec<Vec3>,
    prev_f: Vec<Vec3>,
    f: Vec<Vec3>,
    stored: usize,
    next: usize,
    started: bool,
}

impl Anderson {
    pub fn new(m: usize, dim: usize) -> Self {
        Self {
            m,
            dg: vec![vec![Vec3::zeros(); dim]; m],
            df: vec![vec![Vec3::zeros(); dim]; m],
            prev_g: vec![Vec3::zeros(); dim],
            prev_f: vec![Vec3::zeros(); dim],
            f: vec![Vec3::zeros(); dim],
            stored: 0,
            next: 0,
            started: false,
        }
    }

    /// Given the current iterate `x` and `g = G(x)`, overwrites `x` with the accelerated next iterate
    /// `g - dG gamma`, `gamma = argmin |f - dF gamma|` with `f = g - x`.
    pub fn step(&mut self, x: &mut [Vec3], g: &[Vec3]) {
        combine(g, -1.0, x, &mut self.f);
        if self.started {
            let slot = self.next;
            combine(g, -1.0, &self.prev_g, &mut self.dg[slot]);
            combine(&self.f, -1.0, &self.prev_f, &mut self.df[slot]);
            self.next = (self.next + 1) % self.m;
            self.stored = (self.stored + 1).min(self.m);
        }
        self.started = true;
        self.prev_g.copy_from_slice(g);
        self.prev_f.copy_from_slice(&self.f);
        x.copy_from_slice(g);
        let k = self.stored;
        if k == 0 {
            return;
        }
        // Normal equations (dF^T dF + lambda I) gamma = dF^T f, lambda tiny for conditioning.
        let mut a = DMatrix::<f64>::zeros(k, k);
        let mut r = DVector::<f64>::zeros(k);
        for i in 0..k {
            for j in 0..=i {
                let v = dot(&self.df[i], &self.df[j]);
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
            r[i] = dot(&self.df[i], &self.f);
        }
        let scale = (0..k).map(|i| a[(i, i)]).fold(0.0, f64::max);
        if scale.is_nan() || scale <= 0.0 {
            return;
        }
        for i in 0..k {
            a[(i, i)] += 1e-10 * scale;
        }
        let Some(gamma) = a.cholesky().map(|c| c.solve(&r)) else {
            return;
        };
        if gamma.iter().any(|v| !v.is_finite()) {
            return;
        }
        for (j, d) in self.dg[..k].iter().enumerate() {
            axpy(-gamma[j], d, x);
        }
    }
}
