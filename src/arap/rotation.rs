//! Fitting the rotation of one cell: the orthogonal Procrustes problem.

use nalgebra::Matrix3;

/// The rotation `R` maximizing `tr(R S)` for a covariance `S = sum_j w_j e_j e'_j^T` (rest edge times
/// deformed edge), so that `R e_j ~ e'_j`.
///
/// From the SVD `S = U Σ V^T`, `R = V U^T`; when `det(R) < 0` the column of `U` of the smallest
/// singular value is negated (Sorkine & Alexa 2007, as the DARTs seed describes), which gives the
/// proper rotation closest to the reflection. Double precision throughout. A zero covariance (a cell
/// whose edges all vanish) gives the identity.
#[inline]
pub fn fit_rotation(s: &Matrix3<f64>) -> Matrix3<f64> {
    let scale = s.amax();
    if scale == 0.0 || !scale.is_finite() {
        return Matrix3::identity();
    }
    // Scaling does not change the rotation and keeps the SVD far from under/overflow.
    let svd = (s / scale).svd(true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let mut r = v_t.transpose() * u.transpose();
    if r.determinant() < 0.0 {
        let sv = svd.singular_values;
        let k = if sv[0] <= sv[1] && sv[0] <= sv[2] {
            0
        } else if sv[1] <= sv[2] {
            1
        } else {
            2
        };
        u.column_mut(k).neg_mut();
        r = v_t.transpose() * u.transpose();
    }
    r
}

/// [`fit_rotation`] by Newton's method on SO(3), warm-started at `guess` (typically the rotation of
/// the same cell in the previous iteration, so two or three steps suffice).
///
/// Maximizes `f(R) = tr(R S)`: with `M = R S`, the gradient with respect to a left rotation
/// `exp([w]) R` is `g = (M23 - M32, M31 - M13, M12 - M21)` and the Hessian `H = sym(M) - tr(M) I`; the
/// step is `w = -H^{-1} g`. Stops when `|w| <= 1e-12` with `-H` positive definite, which makes the
/// point the (unique) local and so global maximum; the result is then re-orthonormalized. When `-H`
/// is not positive definite or ten steps do not converge, falls back to the SVD. The result agrees with
/// [`fit_rotation`] to about `1e-15` (see `tests/rotation.rs`), at a fraction of the cost: no branches
/// in the common path, fixed-size arithmetic only.
#[inline]
pub fn fit_rotation_warm(s: &Matrix3<f64>, guess: &Matrix3<f64>) -> Matrix3<f64> {
    let scale = s.amax();
    if scale == 0.0 || !scale.is_finite() {
        return Matrix3::identity();
    }
    let s = s / scale;
    let mut r = *guess;
    for _ in 0..10 {
        let m = r * s;
        let g = nalgebra::Vector3::new(
            m[(1, 2)] - m[(2, 1)],
            m[(2, 0)] - m[(0, 2)],
            m[(0, 1)] - m[(1, 0)],
        );
        let t = m.trace();
        // -H = tr(M) I - sym(M).
        let mut neg_h = -(m + m.transpose()) * 0.5;
        for i in 0..3 {
            neg_h[(i, i)] += t;
        }
        let Some(chol) = neg_h.cholesky() else {
            return fit_rotation(&s);
        };
        let w = chol.solve(&g);
        let theta = w.norm();
        r = exp_so3(&w, theta) * r;
        if theta <= 1e-12 {
            // One Newton-Schulz step removes the rounding drift from orthogonality.
            return r * 1.5 - (r * r.transpose() * r) * 0.5;
        }
    }
    fit_rotation(&s)
}

/// Rodrigues' formula `exp([w])` for a rotation vector `w` of length `theta`.
#[inline(always)]
fn exp_so3(w: &nalgebra::Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let k = Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0);
    let (a, b) = if theta < 1e-4 {
        // Series: sin(t)/t and (1 - cos t)/t^2 to O(t^4).
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / (theta * theta))
    };
    Matrix3::identity() + k * a + k * k * b
}
