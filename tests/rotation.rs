//! The rotation fit of one ARAP cell: the warm-started Newton kernel agrees with the SVD, and the
//! four-lane kernel gives each cell exactly what it gets alone.

use darts::arap::{fit_rotation, fit_rotation_warm, fit_rotations_warm, LANES};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn random_rotation(state: &mut u64, max_angle: f64) -> Matrix3<f64> {
    let axis = Unit::new_normalize(
        Vector3::new(lcg(state), lcg(state), lcg(state)) + Vector3::new(1e-3, 0.0, 0.0),
    );
    *Rotation3::from_axis_angle(&axis, max_angle * lcg(state)).matrix()
}

fn is_rotation(r: &Matrix3<f64>) -> bool {
    (r * r.transpose() - Matrix3::identity()).amax() < 1e-14
        && (r.determinant() - 1.0).abs() < 1e-14
}

#[test]
fn svd_fit_recovers_rotations_and_fixes_reflections() {
    let mut st = 7;
    for _ in 0..200 {
        let r = random_rotation(&mut st, 3.0);
        // S = sum e e'^T with e' = R e: S = E E^T R^T, whose best rotation is R.
        let e = Matrix3::from_fn(|_, _| lcg(&mut st));
        let s = e * e.transpose() * r.transpose();
        let fit = fit_rotation(&s);
        assert!((fit - r).amax() < 1e-9, "{fit} vs {r}");
        // A reflected target still gives a proper rotation.
        let flip = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let fit = fit_rotation(&(s * flip));
        assert!(is_rotation(&fit));
    }
    assert_eq!(fit_rotation(&Matrix3::zeros()), Matrix3::identity());
}

#[test]
fn warm_newton_matches_the_svd() {
    let mut st = 11;
    let mut worst: f64 = 0.0;
    for case in 0..5000 {
        let s = match case % 4 {
            // General, near-rank-2 (flat cells), reflected, and badly scaled covariances.
            0 => Matrix3::from_fn(|_, _| lcg(&mut st)),
            1 => {
                let a = Vector3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st));
                let b = Vector3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st));
                a * a.transpose() + b * b.transpose() + Matrix3::from_fn(|_, _| 1e-9 * lcg(&mut st))
            }
            2 => {
                Matrix3::from_fn(|_, _| lcg(&mut st))
                    * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))
            }
            _ => Matrix3::from_fn(|_, _| lcg(&mut st)) * 1e-200,
        };
        let exact = fit_rotation(&s);
        // Warm starts near the answer (as in ARAP iterations) and far from it.
        let near = random_rotation(&mut st, 0.2) * exact;
        let far = random_rotation(&mut st, 3.1);
        for guess in [near, far, Matrix3::identity()] {
            let fast = fit_rotation_warm(&s, &guess);
            assert!(is_rotation(&fast), "case {case}: not a rotation {fast}");
            // Compare objective values (robust where the maximizer is ill-determined) and matrices.
            let (fe, ff) = ((exact * s).trace(), (fast * s).trace());
            assert!(ff >= fe - 1e-13 * s.amax(), "case {case}: tr {ff} < {fe}");
            worst = worst.max((fast - exact).amax());
        }
    }
    assert!(worst < 1e-6, "worst rotation difference {worst:e}");
}

#[test]
fn warm_newton_is_exact_on_well_conditioned_cells() {
    let mut st = 3;
    for _ in 0..2000 {
        let r = random_rotation(&mut st, 3.0);
        let e = Matrix3::from_fn(|_, _| lcg(&mut st)) + Matrix3::identity() * 2.0;
        let s = e * e.transpose() * r.transpose();
        let guess = random_rotation(&mut st, 0.3) * r;
        let fast = fit_rotation_warm(&s, &guess);
        assert!((fast - fit_rotation(&s)).amax() < 1e-13);
    }
}

#[test]
fn each_lane_gets_what_its_cell_gets_alone() {
    let mut st = 19;
    // Cells that stop after different numbers of steps, or take other paths: near and far
    // guesses, a reflection (may need the SVD), a zero and a non-finite covariance (identity),
    // a flat cell.
    let mut pool = Vec::new();
    for _ in 0..40 {
        let r = random_rotation(&mut st, 3.0);
        let e = Matrix3::from_fn(|_, _| lcg(&mut st));
        let s = e * e.transpose() * r.transpose();
        pool.push((s, random_rotation(&mut st, 1e-4) * r));
        pool.push((s, random_rotation(&mut st, 3.1)));
        let flip = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        pool.push((s * flip, Matrix3::identity()));
        let a = Vector3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st));
        pool.push((a * a.transpose(), random_rotation(&mut st, 0.5)));
    }
    pool.push((Matrix3::zeros(), random_rotation(&mut st, 1.0)));
    pool.push((Matrix3::from_element(f64::NAN), Matrix3::identity()));
    pool.push((Matrix3::from_element(f64::INFINITY), Matrix3::identity()));
    for start in 0..pool.len() {
        let group: [(Matrix3<f64>, Matrix3<f64>); LANES] =
            std::array::from_fn(|l| pool[(start * 7 + l * 13) % pool.len()]);
        let fitted = fit_rotations_warm(&group.map(|g| g.0), &group.map(|g| g.1));
        for (l, (s, guess)) in group.iter().enumerate() {
            let alone = fit_rotation_warm(s, guess);
            assert!(
                fitted[l] == alone
                    || (fitted[l].iter().all(|x| x.is_nan()) && alone.iter().all(|x| x.is_nan())),
                "group {start}, lane {l}: {} vs {alone}",
                fitted[l]
            );
            if s.iter().all(|x| x.is_finite()) {
                assert!(
                    is_rotation(&fitted[l]),
                    "group {start}, lane {l}: {}",
                    fitted[l]
                );
            }
        }
    }
    let zero = fit_rotations_warm(
        &[Matrix3::zeros(); LANES],
        &[random_rotation(&mut st, 1.0); LANES],
    );
    assert!(zero.iter().all(|r| *r == Matrix3::identity()));
}
