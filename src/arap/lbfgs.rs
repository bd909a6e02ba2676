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
//! The history and its two-loop recursion are [`crate::linalg::lbfgs`]'s; they work in units of
//! the scaled gradient `A x - b`, and slopes are multiplied by `2 kappa` where they are compared
//! with energies.

use std::time::{Duration, Instant};

use super::solver::Run;
use super::{Arap, ArapError, SolveReport};
use crate::linalg::lbfgs::{axpy, combine, History, Summation};
use crate::linalg::symmetric_lower_mul_points;
use crate::math::Vec3;

/// L-BFGS: Armijo's sufficient-decrease constant.
const LBFGS_ARMIJO: f64 = 1e-4;
/// L-BFGS: a clipped step whose decrease is at least this fraction of the linear prediction
/// doubles the trust radius (a quadratic model's exact minimiser gives 1/2).
const LBFGS_GROW: f64 = 0.35;
/// L-BFGS: bound on the initial inverse-Hessian scale `s^T A s / s^T y` (the energy is softer
/// than `A` along slow modes, never stiffer by much; larger bounds overshoot stiff directions).
const LBFGS_MAX_GAMMA: f64 = 4.0;
/// L-BFGS: energy changes below this times [`Arap`]'s `energy_scale` are taken as round-off.
const LBFGS_NOISE: f64 = 1e-13;
/// L-BFGS: iterations between exact products `A x` (in between, updated by linearity).
const LBFGS_EXACT_PRODUCT: usize = 10;

impl Arap {
    /// L-BFGS iterations (see the module documentation) keeping `memory` pairs, from positions whose
    /// rotations and energy (`report.energies[0]`) were just evaluated.
    ///
    /// Each iteration: the scaled gradient `g = A x - b(R(x))` (one right-hand side and one sparse
    /// product), the direction `p = H g` (two-loop recursion around one solve with `A`, the initial
    /// inverse Hessian `gamma A^{-1}` scaled by the last pair's curvature relative to `A`), the
    /// trial `x - alpha p` with `alpha = min(1, radius / |p|_A)`, accepted on Armijo's condition.
    /// A rejected trial shrinks the radius to a quarter of its step and is retried once; a second
    /// rejection takes the plain local/global step, which never raises the energy. The radius
    /// starts unbounded and doubles after a clipped step that decreased the energy well. Soft
    /// weights changed by the hook change `A`: the pairs are then dropped.
    pub(super) fn lbfgs(
        &mut self,
        memory: usize,
        run: &mut Run<'_, '_>,
        positions: &mut [Vec3],
        report: &mut SolveReport,
    ) -> Result<(), ArapError> {
        let nu = self.system.free.len();
        let two_kappa = 2.0 * self.cells.kappa();
        let mut qn = History::chunked(memory, nu);
        let zeros = || vec![Vec3::zeros(); nu];
        let (mut x, mut g, mut x_old, mut g_old) = (zeros(), zeros(), zeros(), zeros());
        let (mut p, mut ap) = (zeros(), zeros());
        let mut spill = Vec::new();
        self.gather_free(positions, &mut x);
        let mut radius = f64::INFINITY;
        // Initial inverse-Hessian scale, and s^T A s of the last step.
        let (mut gamma, mut s_a_s) = (1.0, 0.0);
        let mut generation = self.system.generation;
        // A x, kept up to date by linearity (A x_new = A x_old - alpha A p) and recomputed from
        // the matrix every LBFGS_EXACT_PRODUCT iterations and whenever the matrix changes.
        let mut ax = zeros();
        let mut exact_at = 0;
        while report.iterations < run.options.max_iterations {
            let energy = report.final_energy();
            let t = Instant::now();
            self.assemble_rhs();
            let changed = generation != self.system.generation;
            if changed || report.iterations >= exact_at {
                symmetric_lower_mul_points(&self.system.lower, &x, &mut ax, &mut spill);
                exact_at = report.iterations + LBFGS_EXACT_PRODUCT;
            }
            combine(&ax, -1.0, &self.b, &mut g);
            report.times.global += t.elapsed();
            let t = Instant::now();
            if changed {
                generation = self.system.generation;
                qn.clear();
                gamma = 1.0;
            } else if report.iterations > 0 {
                // A pair without positive curvature (possible on this non-convex energy) would make
                // the inverse-Hessian estimate indefinite: it is not kept.
                let c = qn.stage(&x, &x_old, &g, &g_old);
                if !(c.sy.is_nan() || c.sy <= 1e-12 * (c.ss * c.yy).sqrt()) {
                    qn.commit();
                    gamma = (s_a_s / c.sy).clamp(1.0, LBFGS_MAX_GAMMA);
                }
            }
            p.copy_from_slice(&g);
            let factor = &mut self.system.factor;
            let mut solve = Duration::ZERO;
            let g_h_g = qn.apply(&mut p, &g, gamma, |q| {
                let ts = Instant::now();
                factor.solve_points(q);
                solve = ts.elapsed();
            });
            let slope = -two_kappa * g_h_g;
            symmetric_lower_mul_points(&self.system.lower, &p, &mut ap, &mut spill);
            let p_norm = Summation::Chunked.dot(&p, &ap).max(0.0).sqrt();
            std::mem::swap(&mut x, &mut x_old);
            std::mem::swap(&mut g, &mut g_old);
            let elapsed = t.elapsed();
            report.times.solve += solve;
            report.times.global += solve;
            report.times.acceleration += elapsed - solve;
            let mut alpha = if p_norm > radius {
                radius / p_norm
            } else {
                1.0
            };
            let mut tries = 0;
            let e = loop {
                combine(&x_old, -alpha, &p, &mut x);
                self.scatter_free(&x, positions);
                let t = Instant::now();
                let e = self.evaluate(positions, run.handle_targets, run.hook.as_deref_mut())?;
                report.times.local += t.elapsed();
                // Below this, energy differences are round-off: a step that changes the energy by
                // less cannot be judged by it, and is kept unless it clearly raises the energy.
                let noise = LBFGS_NOISE * self.energy_scale;
                let at_noise_floor = -alpha * slope <= noise && e <= energy + noise;
                if slope < 0.0 && (e <= energy + LBFGS_ARMIJO * alpha * slope || at_noise_floor) {
                    if at_noise_floor {
                        // Converged as far as the energy can tell: the region has nothing left
                        // to guard, and a radius shrunk by round-off would stall the iterations.
                        radius = f64::INFINITY;
                    } else if alpha < 1.0 && e - energy <= LBFGS_GROW * alpha * slope {
                        radius *= 2.0;
                    }
                    s_a_s = alpha * alpha * p_norm * p_norm;
                    axpy(-alpha, &ap, &mut ax);
                    break e;
                }
                radius = 0.25 * alpha * p_norm;
                tries += 1;
                if tries < 2 && slope < 0.0 && p_norm > 0.0 {
                    alpha = radius / p_norm;
                    continue;
                }
                // The plain step from x_old: x_old - A^{-1} g_old.
                report.rejections += 1;
                let t = Instant::now();
                p.copy_from_slice(&g_old);
                self.system.factor.solve_points(&mut p);
                report.times.solve += t.elapsed();
                combine(&x_old, -1.0, &p, &mut x);
                s_a_s = Summation::Chunked.dot(&g_old, &p);
                // Never trust less than a plain step (nor nothing, after a zero step).
                radius = radius.max(s_a_s.max(0.0).sqrt());
                if radius.is_nan() || radius <= 0.0 {
                    radius = f64::INFINITY;
                }
                // x = A^{-1} b(R(x_old)), and `self.b` still holds that b.
                ax.copy_from_slice(&self.b);
                self.scatter_free(&x, positions);
                report.times.global += t.elapsed();
                let t = Instant::now();
                let e = self.evaluate(positions, run.handle_targets, run.hook.as_deref_mut())?;
                report.times.local += t.elapsed();
                break e;
            };
            if report.record(e, run.options.tolerance, run.stop.as_deref_mut()) {
                break;
            }
            self.check_interrupt(report.iterations)?;
        }
        Ok(())
    }
}
