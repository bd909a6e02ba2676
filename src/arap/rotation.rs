//! Fitting the rotation of one cell: the orthogonal Procrustes problem.

use nalgebra::Matrix3;

pub use super::lanes::LANES;
use super::lanes::{and, matmul, select, transpose, Mask, F4, M4};

/// [`fit_rotation_warm`] stops after a Newton step shorter than this (radians).
const NEWTON_STOP: f64 = 1e-7;

/// The rotation `R` maximizing `tr(R S)` for a covariance `S = sum_j w_j e_j e'_j^T` (rest edge times
/// deformed edge), so that `R e_j ~ e'_j`.
///
/// From the SVD `S = U Σ V^T`, `R = V U^T`; when `det(R) < 0` the column of `U` of the smallest
/// singular value is negated (Sorkine & Alexa 2007, as the DARTs paper describes), which gives the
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
/// the same cell in the previous iteration, so two or three steps suffice). One cell of
/// [`fit_rotations_warm`], which documents the method; the same arithmetic, lane for lane.
#[inline]
pub fn fit_rotation_warm(s: &Matrix3<f64>, guess: &Matrix3<f64>) -> Matrix3<f64> {
    fit_rotations_warm(&[*s; LANES], &[*guess; LANES])[0]
}

/// [`fit_rotation`] of [`LANES`] cells at once by Newton's method on SO(3), each warm-started at its
/// `guess`, the cells in the lanes of one vector.
///
/// Maximizes `f(R) = tr(R S)`: with `M = R S`, the gradient with respect to a left rotation
/// `exp([w]) R` is `g = (M23 - M32, M31 - M13, M12 - M21)` and the Hessian `H = sym(M) - tr(M) I`; the
/// step is `w = -H^{-1} g` (Cramer's rule), applied through the unit quaternion `(1, w/2)/|(1, w/2)|`,
/// which matches `exp([w])` to second order and so keeps Newton's quadratic convergence. A cell
/// stops once a step is below `1e-7` radians with `-H` positive definite (leading minors), which
/// makes the point the unique local, hence global, maximum: by the quadratic convergence the
/// rotation left is of the order of that step squared (`1e-14`), and the objective's shortfall of
/// its fourth power. One Newton-Schulz step then restores orthogonality to rounding. A cell whose
/// `-H` is not positive definite, or that does not converge in twelve steps, gets the SVD.
///
/// The lanes step in lockstep until every cell has stopped; a stopped cell is left as it is, so each
/// result is the one the cell would get alone. Branch-free in the steps, no allocation, no
/// transcendental functions; compiled for AVX2 as well, and that version is taken when the CPU has
/// it. Agreement with [`fit_rotation`] is checked in `tests/rotation.rs`.
#[inline]
pub fn fit_rotations_warm(
    s: &[Matrix3<f64>; LANES],
    guess: &[Matrix3<f64>; LANES],
) -> [Matrix3<f64>; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above, and AVX2 is all `newton_avx2` requires.
        return unsafe { newton_avx2(s, guess) };
    }
    newton(s, guess)
}

/// [`newton`] compiled for AVX2 (four lanes per instruction).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn newton_avx2(s: &[Matrix3<f64>; LANES], guess: &[Matrix3<f64>; LANES]) -> [Matrix3<f64>; LANES] {
    newton(s, guess)
}

/// Newton steps allowed before the SVD takes over.
const NEWTON_STEPS: usize = 12;

/// The kernel of [`fit_rotations_warm`].
#[inline(always)]
fn newton(s: &[Matrix3<f64>; LANES], guess: &[Matrix3<f64>; LANES]) -> [Matrix3<f64>; LANES] {
    let zero = F4::splat(0.0);
    let (mut sm, mut r): (M4, M4) = ([zero; 9], [zero; 9]);
    let mut scaled = [Matrix3::zeros(); LANES];
    // Cells with a zero (or non-finite) covariance get the identity and take no steps.
    let mut live: Mask = [false; LANES];
    for l in 0..LANES {
        let scale = s[l].amax();
        if scale == 0.0 || !scale.is_finite() {
            continue;
        }
        // Scaling does not change the rotation and keeps the arithmetic far from under/overflow.
        scaled[l] = s[l] * (1.0 / scale);
        live[l] = true;
        for k in 0..9 {
            sm[k].0[l] = scaled[l][(k / 3, k % 3)];
            r[k].0[l] = guess[l][(k / 3, k % 3)];
        }
    }
    let active = live;
    let mut converged: Mask = [false; LANES];
    for _ in 0..NEWTON_STEPS {
        if !live.contains(&true) {
            break;
        }
        let m = matmul(&r, &sm);
        let (g0, g1, g2) = (m[5] - m[7], m[6] - m[2], m[1] - m[3]);
        let t = m[0] + m[4] + m[8];
        // A = -H = tr(M) I - sym(M), symmetric.
        let (a00, a11, a22) = (t - m[0], t - m[4], t - m[8]);
        let a01 = (m[1] + m[3]) * -0.5;
        let a02 = (m[2] + m[6]) * -0.5;
        let a12 = (m[5] + m[7]) * -0.5;
        let c00 = a11 * a22 - a12 * a12;
        let c01 = a02 * a12 - a01 * a22;
        let c02 = a01 * a12 - a02 * a11;
        let det = a00 * c00 + a01 * c01 + a02 * c02;
        let minor2 = a00 * a11 - a01 * a01;
        // A cell whose -H is not positive definite leaves the steps (and gets the SVD).
        live = and(
            live,
            and(and(a00.positive(), minor2.positive()), det.positive()),
        );
        let (c11, c12, c22) = (a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, minor2);
        let inv = F4::splat(1.0) / det;
        let w0 = (c00 * g0 + c01 * g1 + c02 * g2) * inv;
        let w1 = (c01 * g0 + c11 * g1 + c12 * g2) * inv;
        let w2 = (c02 * g0 + c12 * g1 + c22 * g2) * inv;
        let theta2 = w0 * w0 + w1 * w1 + w2 * w2;
        let stepped = matmul(&quaternion_step(w0 * 0.5, w1 * 0.5, w2 * 0.5), &r);
        r = select(live, &stepped, &r);
        let small = theta2.at_most(NEWTON_STOP * NEWTON_STOP);
        for l in 0..LANES {
            if live[l] && small[l] {
                (converged[l], live[l]) = (true, false);
            }
        }
    }
    let rrr = matmul(&matmul(&r, &transpose(&r)), &r);
    let mut out = [Matrix3::identity(); LANES];
    for l in 0..LANES {
        if converged[l] {
            for k in 0..9 {
                out[l][(k / 3, k % 3)] = r[k].0[l] * 1.5 - rrr[k].0[l] * 0.5;
            }
        } else if active[l] {
            out[l] = fit_rotation(&scaled[l]);
        }
    }
    out
}

/// The rotation of the unit quaternion `(1, x, y, z) / |(1, x, y, z)|`, per lane.
#[inline(always)]
fn quaternion_step(x: F4, y: F4, z: F4) -> M4 {
    let n = F4::splat(1.0) + x * x + y * y + z * z;
    let k = F4::splat(2.0) / n;
    let (xx, yy, zz) = (x * x * k, y * y * k, z * z * k);
    let (xy, xz, yz) = (x * y * k, x * z * k, y * z * k);
    let (wx, wy, wz) = (x * k, y * k, z * k);
    let one = F4::splat(1.0);
    [
        one - yy - zz,
        xy - wz,
        xz + wy,
        xy + wz,
        one - xx - zz,
        yz - wx,
        xz - wy,
        yz + wx,
        one - xx - yy,
    ]
}
