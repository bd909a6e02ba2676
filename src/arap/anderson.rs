//! Anderson acceleration of a fixed-point iteration `x <- G(x)` (type II, Walker & Ni 2011), as used
//! for local/global solvers by Peng et al. 2018. The caller keeps the energy safeguard.

use nalgebra::{DMatrix, DVector};

/// History of the last `m` differences of iterates and residuals, preallocated.
pub(crate) struct Anderson {
    m: usize,
    /// Columns: differences of G values and of residuals, in a ring of `m` slots.
    dg: Vec<Vec<f64>>,
    df: Vec<Vec<f64>>,
    prev_g: Vec<f64>,
    prev_f: Vec<f64>,
    f: Vec<f64>,
    stored: usize,
    next: usize,
    started: bool,
}

impl Anderson {
    pub fn new(m: usize, dim: usize) -> Self {
        Self {
            m,
            dg: vec![vec![0.0; dim]; m],
            df: vec![vec![0.0; dim]; m],
            prev_g: vec![0.0; dim],
            prev_f: vec![0.0; dim],
            f: vec![0.0; dim],
            stored: 0,
            next: 0,
            started: false,
        }
    }

    /// Given the current iterate `x` and `g = G(x)`, overwrites `x` with the accelerated next iterate
    /// `g - dG gamma`, `gamma = argmin |f - dF gamma|` with `f = g - x`.
    pub fn step(&mut self, x: &mut [f64], g: &[f64]) {
        for ((f, &gi), &xi) in self.f.iter_mut().zip(g).zip(x.iter()) {
            *f = gi - xi;
        }
        if self.started {
            let slot = self.next;
            for (d, (gi, pg)) in self.dg[slot].iter_mut().zip(g.iter().zip(&self.prev_g)) {
                *d = gi - pg;
            }
            for (d, (fi, pf)) in self.df[slot]
                .iter_mut()
                .zip(self.f.iter().zip(&self.prev_f))
            {
                *d = fi - pf;
            }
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
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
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
        for j in 0..k {
            let gj = gamma[j];
            for (xi, d) in x.iter_mut().zip(&self.dg[j]) {
                *xi -= gj * d;
            }
        }
    }
}
