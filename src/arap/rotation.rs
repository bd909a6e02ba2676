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
