//! The adjoint of an ARAP solve: the gradient of a loss on the solution with respect to what the
//! solve was given (handle targets, soft targets, soft weights), by implicit differentiation of the
//! local/global fixed point.
//!
//! At a solution `x*` the free rows of the energy's half gradient vanish,
//! `F(x) = kappa ((-L) x - b(R(x))) + W (x - t) = 0`, with `R_i(x)` the fitted rotations (so
//! `E(x) = min_R E(x, R)` and `F = grad E / 2`). Differentiating, `H dx_f = -dF/dθ dθ` with `H` the
//! free block of `dF/dx = kappa ((-L) - J) + W`, the half Hessian of `E`, symmetric. `J v` is the
//! right-hand side's change `sum_j dR_j g_ij` under a move `v`: the rotation of cell `i` moves by
//! `dR_i = [u_i] R_i`, `u_i = -(tr(Y_i) I - Y_i)^{-1} vee(A_i - A_i^T)`, with `Y_i = R_i S_i`
//! (symmetric at the fit) and `A_i = R_i dS_i` (the polar decomposition's differential).
//!
//! Given `g = dL/dx*`, the adjoint `λ` solves `H λ = g_f` by conjugate gradients preconditioned with
//! the solve's own factor (`kappa (-L_ff) + W`: `H` less the rotations' part). Then
//! - handle targets: `dL/dt_h = g_h - (H λ)_h` (`λ` zero on handles),
//! - soft targets: `dL/dt_s = w_s λ_s`,
//! - soft weights: `dL/dw_s = -λ_s · (x_s - t_s)`.
//!
//! Rest positions (the cotangent weights' and rest edges' derivatives) and as-similar-as-possible
//! scales are not differentiated.

use nalgebra::Matrix3;
use rayon::prelude::*;

use super::cells::Cells;
use super::rotation::fit_rotation;
use super::{Arap, ArapError};
use crate::linalg::lbfgs::Summation;
use crate::math::Vec3;

/// How [`Arap::adjoint`] solves its linear system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjointOptions {
    /// Stop when the residual of `H λ = g` is at most this fraction of `|g|` (Euclidean norms).
    pub tolerance: f64,
    /// Conjugate-gradient iterations at most.
    pub max_iterations: usize,
}

impl Default for AdjointOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 1000,
        }
    }
}

/// The gradient of a loss with respect to an ARAP solve's inputs ([`Arap::adjoint`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ArapGradients {
    /// `dL/d(handle target)`, in the order the handles were given.
    pub handle_targets: Vec<Vec3>,
    /// `dL/d(soft target)`, in the order the soft vertices were given.
    pub soft_targets: Vec<Vec3>,
    /// `dL/d(soft weight)`, in the same order.
    pub soft_weights: Vec<f64>,
    /// Conjugate-gradient iterations run.
    pub iterations: usize,
    /// Relative residual `|H λ - g| / |g|` reached (0 when `g` vanishes on the free vertices).
    pub residual: f64,
    /// How far the positions given are from a solution: `|F(x)|` over the free vertices divided by
    /// `kappa |(-L) x|` there (the size of the terms `F` is a difference of). The gradients are
    /// those of the fixed point; far from one (say above 1e-8) they are not the solve's.
    pub stationarity: f64,
}

/// The rotations and their differentials' inverses at a solution.
struct Linearization {
    /// `R_i`.
    rotations: Vec<Matrix3<f64>>,
    /// `(tr(Y_i) I - Y_i)^{-1}`.
    inverses: Vec<Matrix3<f64>>,
}

impl Linearization {
    /// At `x` (internal order): every cell's rotation by SVD and its inverse.
    fn at(cells: &Cells, x: &[Vec3]) -> Result<Self, ArapError> {
        let n = x.len();
        let pairs: Vec<Option<(Matrix3<f64>, Matrix3<f64>)>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (s, _) = cells.covariance(x, i);
                let r = fit_rotation(&s);
                let y = r * s;
                let m = Matrix3::identity() * y.trace() - y;
                // A cell whose covariance has rank below two has no unique rotation.
                let scale = s.amax().max(f64::MIN_POSITIVE);
                (m.determinant().abs() > 1e-12 * scale.powi(3))
                    .then(|| m.try_inverse())
                    .flatten()
                    .map(|inv| (r, inv))
            })
            .collect();
        let mut rotations = Vec::with_capacity(n);
        let mut inverses = Vec::with_capacity(n);
        for (i, p) in pairs.into_iter().enumerate() {
            let Some((r, inv)) = p else {
                return Err(ArapError::InvalidOption(format!(
                    "cell {i} is degenerate at these positions (its edges span less than a plane): \
                     its rotation has no derivative"
                )));
            };
            rotations.push(r);
            inverses.push(inv);
        }
        Ok(Self {
            rotations,
            inverses,
        })
    }

    /// `dR_i` of every cell under the move `v` (internal order).
    fn rotation_differentials(&self, cells: &Cells, v: &[Vec3], out: &mut [Matrix3<f64>]) {
        out.par_iter_mut().enumerate().for_each(|(i, d)| {
            let (ds, _) = cells.covariance(v, i);
            let r = &self.rotations[i];
            let a = r * ds;
            let w = Vec3::new(
                a[(2, 1)] - a[(1, 2)],
                a[(0, 2)] - a[(2, 0)],
                a[(1, 0)] - a[(0, 1)],
            );
            let u = -(self.inverses[i] * w);
            *d = u.cross_matrix() * r;
        });
    }
}

impl Arap {
    /// The gradient of a loss `L(x*)` with respect to this problem's inputs, where `positions` is
    /// the solution `x*` of a solve with `handle_targets` and the current soft targets and weights,
    /// and `d_positions` is `dL/dx*` (both in the caller's vertex order; a handle's entry counts
    /// too, since `x*` holds the handle targets there). See the module docs of `arap::adjoint` for
    /// the method: conjugate gradients on the half Hessian, preconditioned by the solve's factor
    /// (nothing is refactored); each iteration costs about one local/global iteration.
    ///
    /// Solve the forward problem to convergence first: the result is the gradient of the fixed
    /// point, and [`ArapGradients::stationarity`] says how close `positions` is to one.
    ///
    /// # Errors
    ///
    /// [`ArapError::LengthMismatch`] / [`ArapError::NonFinite`] for inputs that do not fit,
    /// [`ArapError::InvalidOption`] for options out of range, an as-similar-as-possible scale
    /// range (not differentiated), a degenerate cell, a Hessian that is not positive definite
    /// (`positions` is not a minimum), or conjugate gradients that do not reach the tolerance.
    pub fn adjoint(
        &mut self,
        positions: &[Vec3],
        handle_targets: &[Vec3],
        d_positions: &[Vec3],
        options: &AdjointOptions,
    ) -> Result<ArapGradients, ArapError> {
        let n = self.n_vertices();
        super::solver::check_points("position", positions, n)?;
        super::solver::check_points("loss gradient", d_positions, n)?;
        super::solver::check_points("handle target", handle_targets, self.internal_handles.len())?;
        if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
            return Err(ArapError::InvalidOption(format!(
                "adjoint tolerance {} must be finite and >= 0",
                options.tolerance
            )));
        }
        if options.max_iterations == 0 {
            return Err(ArapError::InvalidOption(
                "adjoint max_iterations must be at least 1".into(),
            ));
        }
        if self.scale_range.is_some() {
            return Err(ArapError::InvalidOption(
                "the adjoint does not differentiate as-similar-as-possible scales: clear the \
                 scale range"
                    .into(),
            ));
        }
        let to_internal = |caller: &[Vec3]| -> Vec<Vec3> {
            self.order.iter().map(|&o| caller[o as usize]).collect()
        };
        let (mut x, g) = (to_internal(positions), to_internal(d_positions));
        for (h, t) in self.internal_handles.iter().zip(handle_targets) {
            x[h.idx()] = *t;
        }
        let cells = &self.cells;
        let lin = Linearization::at(cells, &x)?;
        let kappa = cells.kappa();
        let free = &self.system.free;
        let factor = &mut self.system.factor;
        let soft: Vec<(usize, f64)> = self.soft.iter().map(|&(v, w)| (v.idx(), w)).collect();
        let targets = &self.soft_targets;
        let mut weight = vec![0.0; n];
        let mut t_of = vec![Vec3::zeros(); n];
        for (&(v, w), t) in soft.iter().zip(targets) {
            weight[v] = w;
            t_of[v] = *t;
        }
        let mut d_rot = vec![Matrix3::zeros(); n];
        let ones = vec![1.0; n];
        // H v over every vertex (v given on every vertex).
        let hessian = |v: &[Vec3], d_rot: &mut [Matrix3<f64>], out: &mut [Vec3]| {
            lin.rotation_differentials(cells, v, d_rot);
            out.par_iter_mut().enumerate().for_each(|(i, o)| {
                *o = kappa * (cells.dirichlet_gradient(v, i) - cells.rotated_rhs(d_rot, &ones, i))
                    + v[i] * weight[i];
            });
        };
        // Stationarity: F at x, over the free vertices, against the size of its terms.
        let (mut f_norm, mut scale) = (0.0, 0.0);
        for &v in free {
            let v = v as usize;
            let lx = cells.dirichlet_gradient(&x, v);
            let f = kappa * (lx - cells.rotated_rhs(&lin.rotations, &ones, v))
                + (x[v] - t_of[v]) * weight[v];
            f_norm += f.norm_squared();
            scale += (kappa * lx).norm_squared();
        }
        let stationarity = if scale > 0.0 {
            (f_norm / scale).sqrt()
        } else {
            f_norm.sqrt()
        };
        // Conjugate gradients on the free block, preconditioned by the factor of
        // (-L_ff) + W / kappa (so z = factor^{-1} r / kappa). Vectors on the free vertices; `full`
        // carries one onto every vertex (its handle rows stay zero), `h_full` its product.
        let nf = free.len();
        let gf: Vec<Vec3> = free.iter().map(|&v| g[v as usize]).collect();
        let g_norm = norm(&gf);
        let mut lambda = vec![Vec3::zeros(); nf];
        let mut full = vec![Vec3::zeros(); n];
        let mut h_full = vec![Vec3::zeros(); n];
        let scatter = |from: &[Vec3], full: &mut [Vec3]| {
            for (&v, p) in free.iter().zip(from) {
                full[v as usize] = *p;
            }
        };
        let (mut iterations, mut residual) = (0, 0.0);
        if g_norm > 0.0 {
            let mut r = gf.clone();
            let mut z = vec![Vec3::zeros(); nf];
            let mut ap = vec![Vec3::zeros(); nf];
            let mut precondition = |r: &[Vec3], z: &mut [Vec3]| {
                for (z, r) in z.iter_mut().zip(r) {
                    *z = r / kappa;
                }
                factor.solve_points(z);
            };
            precondition(&r, &mut z);
            let mut p = z.clone();
            let mut rz = dot(&r, &z);
            residual = 1.0;
            while residual > options.tolerance {
                if iterations == options.max_iterations {
                    return Err(ArapError::InvalidOption(format!(
                        "the adjoint's conjugate gradients reached {} iterations at relative \
                         residual {residual:.3e}, above the tolerance {:.3e}",
                        options.max_iterations, options.tolerance
                    )));
                }
                iterations += 1;
                scatter(&p, &mut full);
                hessian(&full, &mut d_rot, &mut h_full);
                for (a, &v) in ap.iter_mut().zip(free) {
                    *a = h_full[v as usize];
                }
                let curvature = dot(&p, &ap);
                if curvature.is_nan() || curvature <= 0.0 {
                    return Err(ArapError::InvalidOption(format!(
                        "the ARAP Hessian is not positive definite at these positions \
                         (curvature {curvature:.3e} after {iterations} adjoint iterations): they \
                         are not a minimum"
                    )));
                }
                let alpha = rz / curvature;
                for k in 0..nf {
                    lambda[k] += p[k] * alpha;
                    r[k] -= ap[k] * alpha;
                }
                residual = norm(&r) / g_norm;
                if residual <= options.tolerance {
                    break;
                }
                precondition(&r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for k in 0..nf {
                    p[k] = z[k] + p[k] * beta;
                }
            }
        }
        // λ on every vertex (zero on handles), and H λ for the handles' rows.
        scatter(&lambda, &mut full);
        hessian(&full, &mut d_rot, &mut h_full);
        let handle_targets_grad = self
            .internal_handles
            .iter()
            .map(|h| g[h.idx()] - h_full[h.idx()])
            .collect();
        let soft_targets = soft.iter().map(|&(v, w)| full[v] * w).collect();
        let soft_weights = soft
            .iter()
            .zip(targets)
            .map(|(&(v, _), t)| -full[v].dot(&(x[v] - t)))
            .collect();
        Ok(ArapGradients {
            handle_targets: handle_targets_grad,
            soft_targets,
            soft_weights,
            iterations,
            residual,
            stationarity,
        })
    }
}

fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    Summation::Chunked.dot(a, b)
}

fn norm(a: &[Vec3]) -> f64 {
    dot(a, a).sqrt()
}
