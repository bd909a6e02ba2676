//! Anderson acceleration of the local/global fixed-point iteration `x <- G(x)` (Walker & Ni 2011;
//! Peng et al. 2018 for local/global solvers), in the global matrix's inner product and made safe
//! for a non-convex energy.
//!
//! With the rotations fitted to `x`, the residual `f(x) = G(x) - x = -A^{-1} grad E(x) / (2 kappa)`
//! is the gradient preconditioned by the global matrix `A`, so its Jacobian `J` is self-adjoint in
//! the inner product `<u, v>_A = u^T A v`. The last `m` iterate and residual differences
//! `dX = [x_i - x_{i-1}]`, `dF = [f_i - f_{i-1}]` satisfy the secant relation `J dX ~ dF`.
//!
//! One step:
//!
//! 1. Rayleigh-Ritz in `span(dX)`: the symmetric pencil `(dX^T A dF, dX^T A dX)` gives Ritz pairs
//!    `(mu_i, y_i = dX v_i)` with `J y_i ~ mu_i y_i`, `v` orthonormal in `dX^T A dX`.
//! 2. The residual's components on them, `a = v^T dX^T A f`, and the multisecant Newton step on
//!    each, `c_i = a_i / |mu_i|`. A mode with `mu_i < 0` is a contracting direction of `G` and this is
//!    the usual Anderson extrapolation (type II, Galerkin in the `A` norm). A mode with `mu_i > 0` is
//!    a direction of negative curvature of the energy (`G` moves away from a saddle along it);
//!    Newton's step would lead back to the saddle, and the absolute value turns it round, as in
//!    saddle-free Newton (Dauphin et al. 2014). Without this, Anderson keeps proposing the saddle,
//!    the energy safeguard keeps rejecting it, and the iteration crawls at the plain rate.
//! 3. A trust region: the step's `A` norm `|dX c|_A = |c|` is kept within a radius by
//!    Levenberg-Marquardt damping, `c_i = a_i / (|mu_i| + lambda)`. The caller reports whether the
//!    extrapolated iterate lowered the energy ([`Anderson::outcome`]): a rejected step shrinks the
//!    radius to a quarter of its length, an accepted clipped one doubles it. The radius starts
//!    unbounded.
//! 4. The next iterate is `G(x) + (dX + dF) c`, with the residual's part outside `span(dX)` taken
//!    by the plain step.
//!
//! When the global matrix changes (a soft weight grew), [`Anderson::rebase`] keeps the differences,
//! recomputes `A dX` and the Gram entries in the new inner product and resets the trust radius.
//!
//! Cost per step: one product with `A` (for `A dX` of the newest difference), one fused pass over
//! the history for the new Gram entries, and `O(m^3)` for the Ritz problem; the Gram matrices of
//! older differences are kept. Memory: `3 m + 2` point vectors.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::math::Vec3;

/// Points per parallel task of the fused Gram pass (sums are added in chunk order: reproducible).
const CHUNK: usize = 4096;
/// Tikhonov term of the `dX^T A dX` Gram matrix, relative to its largest diagonal entry.
const REGULARIZATION: f64 = 1e-10;
/// Ritz values below this magnitude are taken as this (a flat mode: the trust region bounds it).
const MIN_RITZ: f64 = 1e-6;
/// A rejected step shrinks the radius to this fraction of its length.
const SHRINK: f64 = 0.25;
/// An accepted step that the radius clipped grows it by this factor.
const GROW: f64 = 2.0;

/// History of the last `m` differences, their Gram matrices and the trust radius, preallocated.
pub(crate) struct Anderson {
    m: usize,
    /// Ring of `m` slots: `x_i - x_{i-1}`, `f_i - f_{i-1}` and `A (x_i - x_{i-1})`.
    dx: Vec<Vec<Vec3>>,
    df: Vec<Vec<Vec3>>,
    adx: Vec<Vec<Vec3>>,
    /// `xx[(i, j)] = dx_i^T A dx_j`, `xf[(i, j)] = dx_i^T A df_j`, `r[i] = dx_i^T A f` (slots).
    xx: DMatrix<f64>,
    xf: DMatrix<f64>,
    r: Vec<f64>,
    /// The last iterate and its residual.
    prev_x: Vec<Vec3>,
    prev_f: Vec<Vec3>,
    stored: usize,
    next: usize,
    started: bool,
    radius: f64,
    /// `A` norm of the last extrapolation, whether the radius clipped it, and whether there was
    /// one (`false`: the last step returned the plain iterate).
    last_norm: f64,
    clipped: bool,
    extrapolated: bool,
}

impl Anderson {
    /// Room for a window of `m >= 1` differences of `dim`-point vectors.
    pub fn new(m: usize, dim: usize) -> Self {
        let zeros = || vec![Vec3::zeros(); dim];
        Self {
            m,
            dx: vec![zeros(); m],
            df: vec![zeros(); m],
            adx: vec![zeros(); m],
            xx: DMatrix::zeros(m, m),
            xf: DMatrix::zeros(m, m),
            r: vec![0.0; m],
            prev_x: zeros(),
            prev_f: zeros(),
            stored: 0,
            next: 0,
            started: false,
            radius: f64::INFINITY,
            last_norm: 0.0,
            clipped: false,
            extrapolated: false,
        }
    }

    /// Keeps the history across a change of the global matrix (to `A'`, applied by `a_mul`):
    /// `A' dX` and the Gram entries are recomputed in the new inner product; the differences
    /// themselves, secants of the old map, stay as approximations of the new one (the energy
    /// safeguard rejects what they mislead). O(m) products with `A'` and one pass over the
    /// history, against the `m` plain iterations that forgetting the history would cost.
    pub fn rebase(&mut self, mut a_mul: impl FnMut(&[Vec3], &mut [Vec3])) {
        let k = self.stored;
        self.radius = f64::INFINITY;
        for j in 0..k {
            a_mul(&self.dx[j], &mut self.adx[j]);
        }
        let dot = |a: &[Vec3], b: &[Vec3]| -> f64 { a.iter().zip(b).map(|(u, v)| u.dot(v)).sum() };
        for i in 0..k {
            for j in 0..k {
                self.xf[(i, j)] = dot(&self.adx[i], &self.df[j]);
            }
            // `dX^T A' dX` is symmetric: each pair once, mirrored (as `update_grams` keeps it).
            for j in 0..=i {
                let v = dot(&self.adx[i], &self.dx[j]);
                self.xx[(i, j)] = v;
                self.xx[(j, i)] = v;
            }
            self.r[i] = dot(&self.adx[i], &self.prev_f);
        }
    }

    /// Given the current iterate `x` and `g = G(x)`, overwrites `x` with the next iterate: the
    /// extrapolation described in the module documentation, or `g` itself while the history is
    /// empty or degenerate. `a_mul(v, out)` must set `out = A v`.
    pub fn step(&mut self, x: &mut [Vec3], g: &[Vec3], a_mul: impl FnOnce(&[Vec3], &mut [Vec3])) {
        self.extrapolated = false;
        self.record(x, g);
        if self.started {
            let s = self.next;
            a_mul(&self.dx[s], &mut self.adx[s]);
            self.next = (s + 1) % self.m;
            self.stored = (self.stored + 1).min(self.m);
            self.update_grams(s);
        }
        self.started = true;
        self.extrapolate(x, g);
    }

    /// Writes `g + (dX + dF) c` into `x` with the coefficients for the current radius, or `g`
    /// when there are none.
    fn extrapolate(&mut self, x: &mut [Vec3], g: &[Vec3]) {
        let c = self.coefficients();
        let (k, dx, df) = (self.stored, &self.dx, &self.df);
        x.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .enumerate()
            .for_each(|(chunk, (xc, gc))| {
                xc.copy_from_slice(gc);
                let Some(c) = &c else { return };
                let o = chunk * CHUNK;
                for (t, xi) in xc.iter_mut().enumerate() {
                    for j in 0..k {
                        *xi += c[j] * (dx[j][o + t] + df[j][o + t]);
                    }
                }
            });
        self.extrapolated = c.is_some();
    }

    /// Writes `f = g - x` into `prev_f`, the differences `x - prev_x` and `f - prev_f` (old values)
    /// into slot `next`, and `x` into `prev_x`, in one parallel pass. Before the first difference
    /// the slot receives meaningless values, which the next call overwrites.
    fn record(&mut self, x: &[Vec3], g: &[Vec3]) {
        let s = self.next;
        let (px, pf) = (&mut self.prev_x, &mut self.prev_f);
        let (dxs, dfs) = (&mut self.dx[s], &mut self.df[s]);
        px.par_chunks_mut(CHUNK)
            .zip(pf.par_chunks_mut(CHUNK))
            .zip(dxs.par_chunks_mut(CHUNK).zip(dfs.par_chunks_mut(CHUNK)))
            .zip(x.par_chunks(CHUNK).zip(g.par_chunks(CHUNK)))
            .for_each(|(((pxc, pfc), (dxc, dfc)), (xc, gc))| {
                for t in 0..xc.len() {
                    let f = gc[t] - xc[t];
                    dxc[t] = xc[t] - pxc[t];
                    dfc[t] = f - pfc[t];
                    pxc[t] = xc[t];
                    pfc[t] = f;
                }
            });
    }

    /// Reports whether the iterate of the last [`Anderson::step`] kept the energy from rising
    /// (and was kept); adapts the trust radius.
    pub fn outcome(&mut self, accepted: bool) {
        if !self.extrapolated {
            return;
        }
        if !accepted {
            self.radius = SHRINK * self.last_norm;
            if self.radius.is_nan() || self.radius <= 0.0 {
                // A step of zero length was rejected (round-off): a zero radius would switch the
                // extrapolation off for good.
                self.radius = f64::INFINITY;
            }
        } else if self.clipped {
            self.radius *= GROW;
        }
    }

    /// Gram entries of the new slot `s` in one pass over the history; the other slots' `r` follow
    /// by linearity (`f` moved by `df_s`).
    fn update_grams(&mut self, s: usize) {
        let k = self.stored;
        // Layout of the sums: [xx(s, j); xf(s, j); xf(j, s); r_s] for j < k.
        let len = 3 * k + 1;
        let (dx, df, adx, f) = (&self.dx[..k], &self.df[..k], &self.adx[..k], &self.prev_f);
        let n = f.len();
        let parts: Vec<Vec<f64>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let range = c * CHUNK..((c + 1) * CHUNK).min(n);
                let mut acc = vec![0.0; len];
                let (a_s, df_s) = (&adx[s][range.clone()], &df[s][range.clone()]);
                for j in 0..k {
                    let (dxj, dfj, adxj) = (
                        &dx[j][range.clone()],
                        &df[j][range.clone()],
                        &adx[j][range.clone()],
                    );
                    let mut sums = [0.0; 3];
                    for i in 0..a_s.len() {
                        sums[0] += a_s[i].dot(&dxj[i]);
                        sums[1] += a_s[i].dot(&dfj[i]);
                        sums[2] += adxj[i].dot(&df_s[i]);
                    }
                    acc[j] = sums[0];
                    acc[k + j] = sums[1];
                    acc[2 * k + j] = sums[2];
                }
                acc[3 * k] = a_s.iter().zip(&f[range]).map(|(a, b)| a.dot(b)).sum();
                acc
            })
            .collect();
        let mut sums = vec![0.0; len];
        for p in &parts {
            sums.iter_mut().zip(p).for_each(|(t, v)| *t += v);
        }
        for j in 0..k {
            self.xx[(s, j)] = sums[j];
            self.xx[(j, s)] = sums[j];
            self.xf[(s, j)] = sums[k + j];
            self.xf[(j, s)] = sums[2 * k + j];
            if j != s {
                // r_j = dx_j^T A f_new = dx_j^T A (f_old + df_s).
                self.r[j] += sums[2 * k + j];
            }
        }
        self.r[s] = sums[3 * k];
    }

    /// The step coefficients `c` on the stored differences (module documentation, steps 1-3), or
    /// `None` when the history is empty or degenerate.
    fn coefficients(&mut self) -> Option<DVector<f64>> {
        let k = self.stored;
        if k == 0 {
            return None;
        }
        let xx = self.xx.view((0, 0), (k, k));
        let xf = self.xf.view((0, 0), (k, k));
        let scale = (0..k).map(|i| xx[(i, i)]).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        let mut gram = xx.into_owned();
        for i in 0..k {
            gram[(i, i)] += REGULARIZATION * scale;
        }
        // gram = L L^T; the pencil becomes the symmetric L^{-1} sym(xf) L^{-T}.
        let l = gram.cholesky()?.unpack();
        let sym = (xf + xf.transpose()) * 0.5;
        let half = l.solve_lower_triangular(&sym)?;
        let reduced = l.solve_lower_triangular(&half.transpose())?;
        let eig = ((&reduced + reduced.transpose()) * 0.5).symmetric_eigen();
        // v = L^{-T} W: Ritz coordinates orthonormal in dX^T A dX.
        let v = l.transpose().solve_upper_triangular(&eig.eigenvectors)?;
        let a = v.transpose() * DVector::from_column_slice(&self.r[..k]);
        let mu: Vec<f64> = eig
            .eigenvalues
            .iter()
            .map(|m| m.abs().max(MIN_RITZ))
            .collect();
        let norm = |lambda: f64| {
            a.iter()
                .zip(&mu)
                .map(|(ai, mi)| (ai / (mi + lambda)).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let mut lambda = 0.0;
        self.clipped = norm(0.0) > self.radius;
        if self.clipped {
            // norm(lambda) decreases in lambda: bracket the radius, then bisect.
            let mut hi = mu.iter().fold(0.0, |m: f64, &v| m.max(v));
            while norm(hi) > self.radius {
                hi *= 4.0;
            }
            let mut lo = 0.0;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if norm(mid) > self.radius {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lambda = hi;
        }
        self.last_norm = norm(lambda);
        let damped =
            DVector::from_iterator(k, a.iter().zip(&mu).map(|(ai, mi)| ai / (mi + lambda)));
        let c = v * damped;
        c.iter().all(|t| t.is_finite()).then_some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-point map of a gradient step on `E(x) = 1/2 sum_k h_k x_k^2` (`A = I`).
    fn gradient_step(h: &Vec3, x: &[Vec3]) -> Vec<Vec3> {
        x.iter().map(|p| p - h.component_mul(p)).collect()
    }

    fn identity(v: &[Vec3], out: &mut [Vec3]) {
        out.copy_from_slice(v);
    }

    /// A history rebased into a new matrix's inner product holds what a history built with that
    /// matrix from the start holds: `A dX`, `dX^T A dX`, `dX^T A dF` and `dX^T A f`.
    #[test]
    fn a_rebased_history_equals_one_built_in_the_new_inner_product() {
        let dim = 7;
        let diag: Vec<f64> = (0..dim).map(|i| 1.0 + 0.5 * i as f64).collect();
        let scaled = |v: &[Vec3], out: &mut [Vec3]| {
            for ((o, p), d) in out.iter_mut().zip(v).zip(&diag) {
                *o = p * *d;
            }
        };
        let point = |k: usize, i: usize| {
            let t = (k * dim + i) as f64;
            Vec3::new((0.7 * t).sin(), (1.3 * t).cos(), (0.1 * t * t).sin())
        };
        let (mut old, mut new) = (Anderson::new(4, dim), Anderson::new(4, dim));
        for k in 0..6 {
            let x: Vec<Vec3> = (0..dim).map(|i| point(k, i)).collect();
            let g: Vec<Vec3> = (0..dim).map(|i| point(k + 50, i) * 0.3).collect();
            old.step(&mut x.clone(), &g, identity);
            new.step(&mut x.clone(), &g, scaled);
        }
        old.rebase(scaled);
        assert_eq!(old.stored, 4);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
        for i in 0..old.stored {
            for (a, b) in old.adx[i].iter().zip(&new.adx[i]) {
                assert!((a - b).norm() <= 1e-15, "A dx of slot {i}");
            }
            for j in 0..old.stored {
                assert!(close(old.xx[(i, j)], new.xx[(i, j)]), "xx({i}, {j})");
                assert!(close(old.xf[(i, j)], new.xf[(i, j)]), "xf({i}, {j})");
            }
            assert!(close(old.r[i], new.r[i]), "r({i})");
        }
    }

    /// On a saddle (one negative curvature) the contracting coordinates converge as with Newton's
    /// method once the history spans them, and the one along negative curvature moves away from
    /// the saddle faster than plain steps would move it (Newton would move it back to zero).
    #[test]
    fn steps_leave_a_saddle_and_converge_elsewhere() {
        let h = Vec3::new(1.5, 0.4, -0.1);
        let mut aa = Anderson::new(5, 1);
        let mut x = vec![Vec3::new(1.0, 1.0, 0.01)];
        let mut plain = x.clone();
        for _ in 0..6 {
            let g = gradient_step(&h, &x);
            let before = x[0].z.abs();
            aa.step(&mut x, &g, identity);
            assert!(
                x[0].z.abs() > before,
                "moved towards the saddle: {:?}",
                x[0]
            );
            plain = gradient_step(&h, &plain);
        }
        assert!(x[0].x.abs() < 1e-9 && x[0].y.abs() < 1e-9, "{:?}", x[0]);
        assert!(
            x[0].z.abs() > 5.0 * plain[0].z.abs(),
            "{:?} vs {:?}",
            x[0],
            plain[0]
        );
    }

    /// A rejected step shrinks the trust radius to a quarter of its `A` norm: the retry from the
    /// same history is that much shorter; an accepted clipped step doubles the radius.
    #[test]
    fn a_rejection_shrinks_the_step() {
        let h = Vec3::new(1.5, 0.02, 0.01);
        let mut aa = Anderson::new(3, 1);
        let mut x = vec![Vec3::new(1.0, 1.0, 1.0)];
        for _ in 0..3 {
            let g = gradient_step(&h, &x);
            aa.step(&mut x, &g, identity);
        }
        let g = gradient_step(&h, &x);
        aa.step(&mut x, &g, identity);
        let long = (x[0] - g[0]).norm();
        let norm = aa.last_norm;
        assert!(aa.extrapolated && long > 0.0 && norm > 0.0);
        aa.outcome(false);
        assert_eq!(aa.radius, 0.25 * norm);
        aa.extrapolate(&mut x, &g);
        assert!(aa.extrapolated && aa.clipped);
        assert!((aa.last_norm - 0.25 * norm).abs() <= 1e-9 * norm);
        let short = (x[0] - g[0]).norm();
        assert!(short < 0.5 * long, "{short} vs {long}");
        let radius = aa.radius;
        aa.outcome(true);
        assert_eq!(aa.radius, 2.0 * radius);
    }
}
