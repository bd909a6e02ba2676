//! Fitting the rotation of one cell: the orthogonal Procrustes problem.

use nalgebra::Matrix3;

/// [`fit_rotation_warm`] stops after a Newton step shorter than this (radians).
const NEWTON_STOP: f64 = 1e-7;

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
/// step is `w = -H^{-1} g` (Cramer's rule), applied through the unit quaternion `(1, w/2)/|(1, w/2)|`,
/// which matches `exp([w])` to second order and so keeps Newton's quadratic convergence. It stops once
/// a step is below `1e-7` radians with `-H` positive definite (leading minors), which makes the point
/// the unique local, hence global, maximum: by the quadratic convergence the rotation left is of the
/// order of that step squared (`1e-14`), and the objective's shortfall of its fourth power. One
/// Newton-Schulz step then restores orthogonality to rounding. When `-H` is not positive definite
/// or twelve steps do not converge, it falls back to the SVD. Agreement with [`fit_rotation`] is checked in `tests/rotation.rs`. Fixed-size arithmetic, no
/// allocation, no transcendental functions.
#[inline]
pub fn fit_rotation_warm(s: &Matrix3<f64>, guess: &Matrix3<f64>) -> Matrix3<f64> {
    let scale = s.amax();
    if scale == 0.0 || !scale.is_finite() {
        return Matrix3::identity();
    }
    let s = s * (1.0 / scale);
    let mut r = *guess;
    for _ in 0..12 {
        let m = r * s;
        let (g0, g1, g2) = (
            m[(1, 2)] - m[(2, 1)],
            m[(2, 0)] - m[(0, 2)],
            m[(0, 1)] - m[(1, 0)],
        );
        let t = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
        // A = -H = tr(M) I - sym(M), symmetric.
        let a00 = t - m[(0, 0)];
        let a11 = t - m[(1, 1)];
        let a22 = t - m[(2, 2)];
        let a01 = -0.5 * (m[(0, 1)] + m[(1, 0)]);
        let a02 = -0.5 * (m[(0, 2)] + m[(2, 0)]);
        let a12 = -0.5 * (m[(1, 2)] + m[(2, 1)]);
        let c00 = a11 * a22 - a12 * a12;
        let c01 = a02 * a12 - a01 * a22;
        let c02 = a01 * a12 - a02 * a11;
        let det = a00 * c00 + a01 * c01 + a02 * c02;
        let minor2 = a00 * a11 - a01 * a01;
        if !(a00 > 0.0 && minor2 > 0.0 && det > 0.0) {
            return fit_rotation(&s);
        }
        let c11 = a00 * a22 - a02 * a02;
        let c12 = a01 * a02 - a00 * a12;
        let c22 = minor2;
        let inv = 1.0 / det;
        let w0 = (c00 * g0 + c01 * g1 + c02 * g2) * inv;
        let w1 = (c01 * g0 + c11 * g1 + c12 * g2) * inv;
        let w2 = (c02 * g0 + c12 * g1 + c22 * g2) * inv;
        let theta2 = w0 * w0 + w1 * w1 + w2 * w2;
        r = quaternion_step(0.5 * w0, 0.5 * w1, 0.5 * w2) * r;
        if theta2 <= NEWTON_STOP * NEWTON_STOP {
            return r * 1.5 - (r * r.transpose() * r) * 0.5;
        }
    }
    fit_rotation(&s)
}

/// The rotation of the unit quaternion `(1, x, y, z) / |(1, x, y, z)|`.
#[inline(always)]
fn quaternion_step(x: f64, y: f64, z: f64) -> Matrix3<f64> {
    let n = 1.0 + x * x + y * y + z * z;
    let k = 2.0 / n;
    let (xx, yy, zz) = (x * x * k, y * y * k, z * z * k);
    let (xy, xz, yz) = (x * y * k, x * z * k, y * z * k);
    let (wx, wy, wz) = (x * k, y * k, z * k);
    Matrix3::new(
        1.0 - yy - zz,
        xy - wz,
        xz + wy,
        xy + wz,
        1.0 - xx - zz,
        yz - wx,
        xz - wy,
        yz + wx,
        1.0 - xx - yy,
    )
}
