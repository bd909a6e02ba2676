//! The circularity loss of DARTs (supplementary Eq. 4) for closed loops, with its exact gradient.

use std::f64::consts::TAU;

use nalgebra::{Matrix3, SymmetricEigen};

use super::error::{check_points, LinesError};
use super::polyline::FeatureLine;
use crate::math::Vec3;

/// Value, gradient and the intermediate quantities of [`circularity_loss`].
#[derive(Clone, Debug, PartialEq)]
pub struct CircularityLoss {
    /// The loss (radians², dimensionless).
    pub value: f64,
    /// `d value / d p_k`, one per point (radians² per caller's unit).
    pub grad: Vec<Vec3>,
    /// The vertex centroid `c`.
    pub centroid: Vec3,
    /// The unit normal of the best-fit plane, oriented so that the loop winds positively about it.
    pub normal: Vec3,
    /// `theta_k`, the signed angle from `p_k - c` to `p_{k+1} - c` in the plane, in `(-pi, pi]`.
    pub angles: Vec<f64>,
}

impl CircularityLoss {
    /// The number of turns of the loop about its centroid in the plane: `sum theta_k / 2pi`, an
    /// integer up to rounding (1 for a simple convex loop, 2 for a doubly wound spiral).
    pub fn winding(&self) -> f64 {
        self.angles.iter().sum::<f64>() / TAU
    }
}

/// Relative eigenvalue gap below which the best-fit plane is not well defined.
const PLANE_GAP: f64 = 1e-10;
/// Relative squared in-plane radius below which a point counts as on the axis through the centroid.
const AXIS_RADIUS2: f64 = 1e-20;

/// The circularity loss of the loop through `points` (DARTs, supplementary Eq. 4), squared form:
///
/// `L = (1/n) sum_k (theta_k - 2pi/n)² + var(theta)`, `var(theta) = (1/n) sum_k (theta_k - mean)²`.
///
/// - `c` is the vertex centroid (mean of the points).
/// - The plane is the best fit through `c`: its normal is the eigenvector of the smallest eigenvalue
///   of the covariance `(1/n) sum_k (p_k - c)(p_k - c)ᵀ`, oriented so that the loop's area vector
///   `½ sum_k (p_k - c) × (p_{k+1} - c)` points along it: the loop winds positively, whichever way it
///   is traversed (the paper measures "clockwise"; the orientation only fixes the sign convention).
/// - `theta_k = atan2(n · (u × v), u·v - (n·u)(n·v))` with `u = p_k - c`, `v = p_{k+1} - c`
///   (indices mod n): the signed angle between the projections of `u` and `v` onto the plane, in
///   `(-pi, pi]`, so a step backwards counts negative.
///
/// Why the first term is squared: the printed Eq. 4 sums the plain deviations `theta_k - 2pi/n`,
/// which telescopes to `(sum theta_k - 2pi)/n = 2pi (w - 1)/n` for winding number `w`: zero for any
/// single loop however bunched, negative for `w = 0`, and piecewise constant in the points so its
/// gradient vanishes almost everywhere. Squared, `L = 2 var(theta) + (2pi (w - 1)/n)²`: zero exactly
/// for equal angular spacing of a single turn (a uniformly sampled circle), positive for bunched
/// spacing, and at least `(2pi/n)²` for a loop winding twice. Note that the winding part is still
/// piecewise constant: it raises the value of a spiral, while the gradient comes from the variance.
///
/// The gradient is exact (up to rounding) wherever the angles are differentiable, including the
/// dependence on the centroid and on the normal (first-order eigenvector perturbation
/// `dn = sum_{i≠0} e_i (e_iᵀ dC n)/(λ_0 - λ_i)`); the orientation sign is locally constant. It is
/// discontinuous only where some `theta_k` crosses ±pi.
///
/// O(n).
///
/// # Errors
///
/// [`LinesError::TooFewPoints`] below 3 points, [`LinesError::NonFinite`] for a NaN or infinite
/// coordinate, and [`LinesError::Degenerate`] when all points coincide, the smallest covariance
/// eigenvalue is not separated from the next (collinear points, or no preferred plane), or a
/// point lies on the axis through `c` along the normal. Role `"circularity points"`.
pub fn circularity_loss(points: &[Vec3]) -> Result<CircularityLoss, LinesError> {
    circularity_named("circularity points", points)
}

impl FeatureLine {
    /// [`circularity_loss`] of this loop's points, errors naming the line.
    ///
    /// # Errors
    ///
    /// [`LinesError::NotClosed`] for an open line, otherwise those of [`circularity_loss`].
    pub fn circularity_loss(&self) -> Result<CircularityLoss, LinesError> {
        if !self.closed {
            return Err(LinesError::NotClosed {
                name: self.name.clone(),
            });
        }
        circularity_named(&self.name, &self.points)
    }
}

fn circularity_named(name: &str, points: &[Vec3]) -> Result<CircularityLoss, LinesError> {
    check_points(name, points, 3)?;
    let degenerate = |reason: String| LinesError::Degenerate {
        name: name.into(),
        reason,
    };
    let m = points.len();
    let mf = m as f64;
    let centroid = points.iter().sum::<Vec3>() / mf;
    let u: Vec<Vec3> = points.iter().map(|p| p - centroid).collect();
    let cov = u.iter().map(|x| x * x.transpose()).sum::<Matrix3<f64>>() / mf;

    // Eigenpairs sorted by ascending eigenvalue.
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let lambda = order.map(|i| eig.eigenvalues[i]);
    let e = order.map(|i| Vec3::from(eig.eigenvectors.column(i)));
    if lambda[2] <= 0.0 || !lambda[2].is_finite() {
        return Err(degenerate("all points coincide".into()));
    }
    if lambda[1] - lambda[0] <= PLANE_GAP * lambda[2] {
        return Err(degenerate(format!(
            "no unique best-fit plane (covariance eigenvalues {:.3e}, {:.3e}, {:.3e})",
            lambda[0], lambda[1], lambda[2]
        )));
    }
    let area: Vec3 = (0..m).map(|k| u[k].cross(&u[(k + 1) % m])).sum::<Vec3>() * 0.5;
    let normal = if e[0].dot(&area) >= 0.0 { e[0] } else { -e[0] };

    // In-plane radii, checked before any angle is taken.
    let scale2 = lambda[1] + lambda[2];
    for (k, uk) in u.iter().enumerate() {
        let a = normal.dot(uk);
        if uk.norm_squared() - a * a <= AXIS_RADIUS2 * scale2 {
            return Err(degenerate(format!(
                "point {k} lies on the axis through the centroid"
            )));
        }
    }

    let angles: Vec<f64> = (0..m)
        .map(|k| {
            let (x, y) = plane_angle_args(&u[k], &u[(k + 1) % m], &normal);
            y.atan2(x)
        })
        .collect();
    let ideal = TAU / mf;
    let mean = angles.iter().sum::<f64>() / mf;
    let value = angles
        .iter()
        .map(|t| (t - ideal).powi(2) + (t - mean).powi(2))
        .sum::<f64>()
        / mf;

    // Back-propagation: angles -> (u_k, u_{k+1}, normal).
    let mut grad_u = vec![Vec3::zeros(); m];
    let mut grad_n = Vec3::zeros();
    for k in 0..m {
        let g = 2.0 / mf * ((angles[k] - ideal) + (angles[k] - mean));
        let (uk, vk) = (u[k], u[(k + 1) % m]);
        let (x, y) = plane_angle_args(&uk, &vk, &normal);
        let (a, b) = (normal.dot(&uk), normal.dot(&vk));
        // d theta = (x dy - y dx) / (x² + y²).
        let s = g / (x * x + y * y);
        grad_u[k] += (vk.cross(&normal) * x - (vk - normal * b) * y) * s;
        grad_u[(k + 1) % m] += (normal.cross(&uk) * x - (uk - normal * a) * y) * s;
        grad_n += (uk.cross(&vk) * x + (uk * b + vk * a) * y) * s;
    }
    // Normal -> covariance: dL = <dC, M> with M = sum_{i≠0} (g_n·e_i)/(λ_0 - λ_i) e_i nᵀ; then
    // C = (1/n) sum u uᵀ gives dL/du_k = (2/n) sym(M) u_k.
    let mut big_m = Matrix3::zeros();
    for i in 1..3 {
        big_m += e[i] * normal.transpose() * (grad_n.dot(&e[i]) / (lambda[0] - lambda[i]));
    }
    let sym = (big_m + big_m.transpose()) * 0.5;
    for (g, uk) in grad_u.iter_mut().zip(&u) {
        *g += sym * uk * (2.0 / mf);
    }
    // u_k = p_k - c with c the mean: subtract the mean gradient.
    let mean_grad = grad_u.iter().sum::<Vec3>() / mf;
    let grad = grad_u.iter().map(|g| g - mean_grad).collect();

    Ok(CircularityLoss {
        value,
        grad,
        centroid,
        normal,
        angles,
    })
}

/// `(x, y)` with `theta = atan2(y, x)` the signed in-plane angle from `u` to `v` about unit `n`:
/// `x = u·v - (n·u)(n·v)` (dot product of the projections), `y = n · (u × v)`.
fn plane_angle_args(u: &Vec3, v: &Vec3, n: &Vec3) -> (f64, f64) {
    (u.dot(v) - n.dot(u) * n.dot(v), n.dot(&u.cross(v)))
}
