//! L-BFGS on the ARAP energy with the prefactored global matrix as the initial inverse Hessian
//! (Liu, Bouaziz & Kavan 2017, "Quasi-Newton methods for real-time simulation of hyperelastic
//! materials").
//!
//! With the rotations fitted to `x`, the gradient of the ARAP energy over the free vertices is
//! `2 kappa (A x - b(R))` (envelope theorem), `A` the reduced global matrix and `b` the global
//! right-hand side. A plain local/global iteration is therefore the step `-A^{-1} (A x - b)`: a
//! gradient step preconditioned by `A^{-1}`. L-BFGS keeps that preconditioner as its initial
//! inverse Hessian and corrects it with the last `m` steps and gradient changes, which lets it move
//! along slow modes (a twist relaxing along a long shape) that plain iterations crawl through.
//!
//! Everything here is in units of the scaled gradient `A x - b`; the caller multiplies slopes by
//! `2 kappa` where it compares them with energies.

use rayon::prelude::*;

use crate::mesh::Vec3;

/// Vectors this long or longer are reduced and updated on the rayon pool.
const PARALLEL_LEN: usize = 1 << 14;

/// `sum_i a_i . b_i`, in a fixed order for a given length (chunked, so independent of the pool).
pub(crate) fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    if a.len() < PARALLEL_LEN {
        return a.iter().zip(b).map(|(x, y)| x.dot(y)).sum();
    }
    let chunk = PARALLEL_LEN / 4;
    let parts: Vec<f64> = a
        .par_chunks(chunk)
        .zip(b.par_chunks(chunk))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p.dot(q)).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// `y += alpha x`.
pub(crate) fn axpy(alpha: f64, x: &[Vec3], y: &mut [Vec3]) {
    if y.len() < PARALLEL_LEN {
        y.iter_mut().zip(x).for_each(|(yi, xi)| *yi += alpha * xi);
    } else {
        y.par_iter_mut()
            .zip(x.par_iter())
            .for_each(|(yi, xi)| *yi += alpha * xi);
    }
}

/// `out = a + alpha b`.
pub(crate) fn combine(a: &[Vec3], alpha: f64, b: &[Vec3], out: &mut [Vec3]) {
    out.par_iter_mut()
        .zip(a.par_iter().zip(b.par_iter()))
        .with_min_len(PARALLEL_LEN / 4)
        .for_each(|(o, (x, y))| *o = x + alpha * y);
}

/// The last `m` pairs `(s, y)` (step, gradient change), preallocated, in a ring.
pub(crate) struct Lbfgs {
    s: Vec<Vec<Vec3>>,
    y: Vec<Vec<Vec3>>,
    rho: Vec<f64>,
    alpha: Vec<f64>,
    /// Pairs stored (at most `m`) and the slot the next one goes to.
    stored: usize,
    next: usize,
}

impl Lbfgs {
    /// Room for `m >= 1` pairs of `dim`-point vectors: `2 m dim` points.
    pub fn new(m: usize, dim: usize) -> Self {
        Self {
            s: vec![vec![Vec3::zeros(); dim]; m],
            y: vec![vec![Vec3::zeros(); dim]; m],
            rho: vec![0.0; m],
            alpha: vec![0.0; m],
            stored: 0,
            next: 0,
        }
    }

    /// Forgets every pair (the next direction is the preconditioned gradient).
    pub fn clear(&mut self) {
        self.stored = 0;
        self.next = 0;
    }

    /// Records the step `x_new - x_old` and gradient change `g_new - g_old`. A pair without
    /// positive curvature (`s . y <= 0`, possible on this non-convex energy) would make the
    /// inverse-Hessian estimate indefinite; it is not stored. Returns whether it was.
    pub fn push(
        &mut self,
        x_new: &[Vec3],
        x_old: &[Vec3],
        g_new: &[Vec3],
        g_old: &[Vec3],
    ) -> Option<f64> {
        let slot = self.next;
        // One pass: s, y and the sums s.y, s.s, y.y (in a fixed order).
        let chunk = PARALLEL_LEN / 4;
        let parts: Vec<[f64; 3]> = self.s[slot]
            .par_chunks_mut(chunk)
            .zip(self.y[slot].par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, (sc, yc))| {
                let r = k * chunk..k * chunk + sc.len();
                let (xn, xo, gn, go) = (
                    &x_new[r.clone()],
                    &x_old[r.clone()],
                    &g_new[r.clone()],
                    &g_old[r],
                );
                let mut acc = [0.0; 3];
                for i in 0..sc.len() {
                    let (si, yi) = (xn[i] - xo[i], gn[i] - go[i]);
                    acc[0] += si.dot(&yi);
                    acc[1] += si.norm_squared();
                    acc[2] += yi.norm_squared();
                    sc[i] = si;
                    yc[i] = yi;
                }
                acc
            })
            .collect();
        let [sy, ss, yy] = parts
            .iter()
            .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
        if sy.is_nan() || sy <= 1e-12 * (ss * yy).sqrt() {
            return None;
        }
        self.rho[slot] = 1.0 / sy;
        self.next = (slot + 1) % self.s.len();
        self.stored = (self.stored + 1).min(self.s.len());
        Some(sy)
    }

    /// Overwrites `q` (in: the gradient `g`) with `H g`, `H` the L-BFGS inverse-Hessian estimate
    /// whose initial matrix is `gamma H0`, `H0` applied in place by `apply_h0` (the two-loop
    /// recursion, Nocedal & Wright Alg. 7.4), and returns `g . H g`. O(m dim) plus one
    /// `apply_h0`: each update of `q` is fused with the next inner product, so `2 m + 1` passes
    /// over memory.
    pub fn apply(
        &mut self,
        q: &mut [Vec3],
        g: &[Vec3],
        gamma: f64,
        apply_h0: impl FnOnce(&mut [Vec3]),
    ) -> f64 {
        let m = self.s.len();
        let slot = |age: usize| (self.next + m - 1 - age) % m;
        let n = self.stored;
        // First loop, newest to oldest: alpha_k = rho_k s_k . q, q -= alpha_k y_k.
        let mut next_dot = if n > 0 { dot(&self.s[slot(0)], q) } else { 0.0 };
        for age in 0..n {
            let k = slot(age);
            let a = self.rho[k] * next_dot;
            self.alpha[k] = a;
            let following = (age + 1 < n).then(|| self.s[slot(age + 1)].as_slice());
            next_dot = axpy_dot(-a, &self.y[k], q, following);
        }
        apply_h0(q);
        // Second loop, oldest to newest: beta = rho_k y_k . q, q += (alpha_k - beta) s_k; the last
        // update also gives g . q.
        let mut next_dot = if n > 0 {
            scale_dot(gamma, q, &self.y[slot(n - 1)])
        } else {
            return scale_dot(gamma, q, g);
        };
        for age in (0..n).rev() {
            let k = slot(age);
            let beta = self.rho[k] * next_dot;
            let following = if age > 0 {
                self.y[slot(age - 1)].as_slice()
            } else {
                g
            };
            next_dot = axpy_dot(self.alpha[k] - beta, &self.s[k], q, Some(following));
        }
        next_dot
    }
}

/// `y += alpha x`, then `z . y` (0 without `z`), in one pass; the sum in a fixed order.
fn axpy_dot(alpha: f64, x: &[Vec3], y: &mut [Vec3], z: Option<&[Vec3]>) -> f64 {
    let chunk = PARALLEL_LEN / 4;
    let part = |(k, (yc, xc)): (usize, (&mut [Vec3], &[Vec3]))| {
        let zc = z.map(|z| &z[k * chunk..(k * chunk + yc.len())]);
        let mut acc = 0.0;
        for (i, (yi, xi)) in yc.iter_mut().zip(xc).enumerate() {
            *yi += alpha * xi;
            if let Some(zc) = zc {
                acc += zc[i].dot(yi);
            }
        }
        acc
    };
    let parts: Vec<f64> = if y.len() < PARALLEL_LEN {
        y.chunks_mut(chunk)
            .zip(x.chunks(chunk))
            .enumerate()
            .map(part)
            .collect()
    } else {
        y.par_chunks_mut(chunk)
            .zip(x.par_chunks(chunk))
            .enumerate()
            .map(part)
            .collect()
    };
    parts.iter().sum()
}

/// `q *= alpha`, then `z . q`, in one pass; the sum in a fixed order.
fn scale_dot(alpha: f64, q: &mut [Vec3], z: &[Vec3]) -> f64 {
    let chunk = PARALLEL_LEN / 4;
    let part = |(qc, zc): (&mut [Vec3], &[Vec3])| {
        let mut acc = 0.0;
        for (qi, zi) in qc.iter_mut().zip(zc) {
            *qi *= alpha;
            acc += zi.dot(qi);
        }
        acc
    };
    let parts: Vec<f64> = if q.len() < PARALLEL_LEN {
        q.chunks_mut(chunk).zip(z.chunks(chunk)).map(part).collect()
    } else {
        q.par_chunks_mut(chunk)
            .zip(z.par_chunks(chunk))
            .map(part)
            .collect()
    };
    parts.iter().sum()
}
