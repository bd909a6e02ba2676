//! The adjoint of an ARAP solve (`Arap::adjoint`) is the derivative of the converged solution:
//! checked against central finite differences of forward solves converged far below the
//! differences' step, in double precision, for both energies, with hard handles and with soft
//! targets and weights.

mod common;

use darts::arap::{rest_positions, Acceleration, AdjointOptions, Arap, ArapEnergy, SolveOptions};
use darts::math::Vec3;
use darts::mesh::{TriMesh, VertexId};
use darts::rng::SplitMix64;

/// A bumpy `n x n` grid of side 1 (z from a fixed seed), two triangles per square.
fn bumpy_grid(n: u32, seed: u64) -> TriMesh {
    let mut rng = SplitMix64::new(seed);
    let step = 1.0 / (n - 1) as f64;
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f64 * step, j as f64 * step);
            let z = 0.15 * (3.0 * x).sin() * (2.0 * y).cos() + 0.02 * rng.range(-1.0, 1.0);
            p.push(Vec3::new(x, y, z));
        }
    }
    TriMesh::from_triangles(p, &common::grid_triangles(n)).expect("a grid is a valid mesh")
}

/// Solves to the floor of double precision: L-BFGS, no early stop, from `start`.
fn solve(arap: &mut Arap, targets: &[Vec3], start: &[Vec3]) -> Vec<Vec3> {
    let mut x = start.to_vec();
    let options = SolveOptions {
        max_iterations: 3000,
        tolerance: 0.0,
        acceleration: Acceleration::Lbfgs { memory: 8 },
    };
    // Stop once 20 iterations in a row have not lowered the energy by more than round-off.
    let mut stop = |e: &[f64]| {
        e.len() > 21 && e[e.len() - 21] - e[e.len() - 1] <= 1e-15 * e[e.len() - 1].abs()
    };
    arap.solve_until(targets, &mut x, &options, None, &mut stop)
        .expect("the forward solve runs");
    x
}

/// A fixed linear loss `L(x) = sum_i c_i . x_i`.
fn loss_weights(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()))
        .collect()
}

fn loss(c: &[Vec3], x: &[Vec3]) -> f64 {
    c.iter().zip(x).map(|(a, b)| a.dot(b)).sum()
}

fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let size: f64 = b.iter().map(|y| y * y).sum();
    (diff / size).sqrt()
}

const STEP: f64 = 1e-4;

/// `(f(step) - f(-step)) / (2 step)`.
fn central_difference(step: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let plus = f(step);
    (plus - f(-step)) / (2.0 * step)
}

/// The adjoint's gradient `adj` within 1e-6 (relative, Euclidean) of the differences `fd`.
fn assert_close(adj: &[f64], fd: &[f64], what: &str) {
    let err = relative_error(adj, fd);
    eprintln!("{what}: relative error {err:.3e}");
    assert!(
        err < 1e-6,
        "{what}: adjoint vs finite differences {err:.3e}"
    );
}

/// The handle side of a grid bent upward: the first row held, the last row lifted and turned.
fn bent_handles(mesh: &TriMesh, n: u32) -> (Vec<VertexId>, Vec<Vec3>) {
    let p = rest_positions(mesh);
    let mut handles = Vec::new();
    let mut targets = Vec::new();
    for i in 0..n {
        handles.push(VertexId(i));
        targets.push(p[i as usize]);
        let v = (n - 1) * n + i;
        handles.push(VertexId(v));
        let q = p[v as usize];
        targets.push(Vec3::new(q.x, 0.75 + 0.3 * q.z, 0.45 + 0.1 * q.x));
    }
    (handles, targets)
}

fn check_hard_handles(energy: ArapEnergy) {
    let n = 6;
    let mesh = bumpy_grid(n, 7);
    let (handles, targets) = bent_handles(&mesh, n);
    let mut arap = Arap::with_handles(&mesh, energy, &handles).expect("set-up");
    let x = solve(&mut arap, &targets, &rest_positions(&mesh));
    let c = loss_weights(x.len(), 11);
    let grads = arap
        .adjoint(&x, &targets, &c, &AdjointOptions::default())
        .expect("the adjoint solves");
    assert!(
        grads.stationarity < 1e-10,
        "stationarity {}",
        grads.stationarity
    );
    assert!(grads.residual <= 1e-12);
    let (mut fd, mut adj) = (Vec::new(), Vec::new());
    for k in 0..targets.len() {
        for axis in 0..3 {
            fd.push(central_difference(STEP, |d| {
                let mut moved = targets.clone();
                moved[k][axis] += d;
                loss(&c, &solve(&mut arap, &moved, &x))
            }));
            adj.push(grads.handle_targets[k][axis]);
        }
    }
    assert_close(&adj, &fd, &format!("{energy:?}: handle targets"));
}

#[test]
fn the_handle_gradient_of_a_spokes_and_rims_solve_matches_finite_differences() {
    check_hard_handles(ArapEnergy::SpokesAndRims);
}

#[test]
fn the_handle_gradient_of_a_spokes_solve_matches_finite_differences() {
    check_hard_handles(ArapEnergy::Spokes);
}

fn check_soft(energy: ArapEnergy) {
    let n = 6;
    let mesh = bumpy_grid(n, 3);
    let p = rest_positions(&mesh);
    // The first row hard, the last row soft with unequal weights, pulled up.
    let handles: Vec<VertexId> = (0..n).map(VertexId).collect();
    let hard: Vec<Vec3> = (0..n).map(|i| p[i as usize]).collect();
    let soft: Vec<(VertexId, f64)> = (0..n)
        .map(|i| (VertexId((n - 1) * n + i), 2.0 + i as f64))
        .collect();
    let soft_targets: Vec<Vec3> = soft
        .iter()
        .map(|&(v, _)| {
            let q = p[v.idx()];
            Vec3::new(q.x, 0.7, 0.5 + 0.2 * q.x)
        })
        .collect();
    let mut arap = Arap::new(&mesh, energy, &handles, &soft).expect("set-up");
    arap.set_soft_targets(&soft_targets).expect("targets");
    let x = solve(&mut arap, &hard, &p);
    let c = loss_weights(x.len(), 5);
    let grads = arap
        .adjoint(&x, &hard, &c, &AdjointOptions::default())
        .expect("the adjoint solves");
    assert!(
        grads.stationarity < 1e-10,
        "stationarity {}",
        grads.stationarity
    );
    let (mut fd, mut adj) = (Vec::new(), Vec::new());
    for k in 0..soft.len() {
        for axis in 0..3 {
            fd.push(central_difference(STEP, |d| {
                let mut moved = soft_targets.clone();
                moved[k][axis] += d;
                arap.set_soft_targets(&moved).expect("targets");
                loss(&c, &solve(&mut arap, &hard, &x))
            }));
            adj.push(grads.soft_targets[k][axis]);
        }
    }
    arap.set_soft_targets(&soft_targets).expect("targets");
    assert_close(&adj, &fd, &format!("{energy:?}: soft targets"));
    let weights: Vec<f64> = soft.iter().map(|s| s.1).collect();
    let (mut fd, mut adj) = (Vec::new(), Vec::new());
    for k in 0..soft.len() {
        fd.push(central_difference(STEP * weights[k], |d| {
            let mut moved = weights.clone();
            moved[k] += d;
            arap.set_soft_weights(&moved).expect("weights");
            loss(&c, &solve(&mut arap, &hard, &x))
        }));
        adj.push(grads.soft_weights[k]);
    }
    assert_close(&adj, &fd, &format!("{energy:?}: soft weights"));
}

#[test]
fn the_soft_target_and_weight_gradients_of_a_spokes_and_rims_solve_match_finite_differences() {
    check_soft(ArapEnergy::SpokesAndRims);
}

#[test]
fn the_soft_target_and_weight_gradients_of_a_spokes_solve_match_finite_differences() {
    check_soft(ArapEnergy::Spokes);
}

#[test]
fn a_loss_on_the_handles_alone_passes_straight_through() {
    // L = sum of the handle positions' x coordinates: x* holds the targets there, and the free
    // vertices do not enter L, so dL/dt is (1, 0, 0) per handle and the adjoint is zero.
    let n = 5;
    let mesh = bumpy_grid(n, 9);
    let (handles, targets) = bent_handles(&mesh, n);
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &handles).expect("set-up");
    let x = solve(&mut arap, &targets, &rest_positions(&mesh));
    let mut c = vec![Vec3::zeros(); x.len()];
    for h in &handles {
        c[h.idx()] = Vec3::x();
    }
    let grads = arap
        .adjoint(&x, &targets, &c, &AdjointOptions::default())
        .expect("adjoint");
    assert_eq!(grads.iterations, 0);
    for g in &grads.handle_targets {
        assert!((g - Vec3::x()).norm() < 1e-14, "{g}");
    }
}

#[test]
fn positions_that_are_not_a_solution_say_so_in_the_stationarity() {
    let n = 5;
    let mesh = bumpy_grid(n, 2);
    let (handles, targets) = bent_handles(&mesh, n);
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::Spokes, &handles).expect("set-up");
    let c = loss_weights(mesh.n_vertices(), 1);
    // The rest positions with the handles moved are far from the solution.
    let grads = arap
        .adjoint(
            &rest_positions(&mesh),
            &targets,
            &c,
            &AdjointOptions::default(),
        )
        .expect("adjoint");
    assert!(
        grads.stationarity > 1e-3,
        "stationarity {}",
        grads.stationarity
    );
}

#[test]
fn bad_adjoint_inputs_are_refused_with_what_is_wrong() {
    let n = 4;
    let mesh = bumpy_grid(n, 2);
    let (handles, targets) = bent_handles(&mesh, n);
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::Spokes, &handles).expect("set-up");
    let x = rest_positions(&mesh);
    let short = vec![Vec3::zeros(); 3];
    let err = arap
        .adjoint(&x, &targets, &short, &AdjointOptions::default())
        .expect_err("short gradient");
    assert!(err.to_string().contains("loss gradient"), "{err}");
    let mut nan = vec![Vec3::zeros(); x.len()];
    nan[2].y = f64::NAN;
    let err = arap
        .adjoint(&x, &targets, &nan, &AdjointOptions::default())
        .expect_err("NaN gradient");
    assert!(err.to_string().contains("loss gradient"), "{err}");
    let bad = AdjointOptions {
        tolerance: -1.0,
        ..AdjointOptions::default()
    };
    let err = arap.adjoint(&x, &targets, &x, &bad).expect_err("tolerance");
    assert!(err.to_string().contains("tolerance"), "{err}");
    arap.set_scale_range(Some((0.9, 1.1))).expect("range");
    let err = arap
        .adjoint(&x, &targets, &x, &AdjointOptions::default())
        .expect_err("scales");
    assert!(err.to_string().contains("scale"), "{err}");
}
