//! ARAP: identities (rest pose, rigid motions), monotone energy, Anderson, L-BFGS, soft targets,
//! errors.

mod common;

use common::load;
use darts::arap::{Acceleration, Arap, ArapEnergy, ArapError, SolveOptions};
use darts::math::Vec3;
use darts::mesh::{TriMesh, VertexId};
use darts::rng::SplitMix64;
use nalgebra::{Rotation3, Unit};

const ENERGIES: [ArapEnergy; 2] = [ArapEnergy::SpokesAndRims, ArapEnergy::Spokes];
const ACCELERATIONS: [Acceleration; 3] = [
    Acceleration::None,
    Acceleration::Anderson { window: 5 },
    Acceleration::Lbfgs { memory: 5 },
];

/// Handles: every 50th vertex plus the lowest one.
fn handles(mesh: &TriMesh) -> Vec<VertexId> {
    (0..mesh.n_vertices())
        .step_by(50)
        .map(VertexId::from_idx)
        .collect()
}

/// `sum |p|^2` over the rest positions: what an energy "about zero" is measured against.
fn energy_scale(mesh: &TriMesh) -> f64 {
    mesh.positions
        .as_slice()
        .iter()
        .map(|p| p.norm_squared())
        .sum()
}

fn rigid(p: Vec3) -> Vec3 {
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vec3::new(1.0, 2.0, 3.0)), 0.7);
    r * p + Vec3::new(0.3, -1.2, 2.5)
}

/// Rest pose with handles at rest. Spokes-and-rims cells have positive semidefinite rest covariances
/// on any mesh (each face contributes `A` times its tangent-plane projector), so the rest pose is a
/// fixed point on the body; spokes cells can have indefinite covariances where cotangent weights are
/// negative (obtuse triangles, as in the body's split quads), so spokes is checked on the cactus, whose
/// cells are all positive definite.
#[test]
fn rest_pose_stays_put_with_zero_energy() {
    for (rel, energy) in [
        ("data/makehuman/body_tpose.obj", ArapEnergy::SpokesAndRims),
        ("data/cgal_arap/cactus.off", ArapEnergy::SpokesAndRims),
        ("data/cgal_arap/cactus.off", ArapEnergy::Spokes),
    ] {
        let mesh = load(rel);
        let h = handles(&mesh);
        let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
        let targets: Vec<Vec3> = h.iter().map(|&v| mesh.positions[v]).collect();
        for acceleration in ACCELERATIONS {
            let mut x = mesh.positions.as_slice().to_vec();
            let opts = SolveOptions {
                max_iterations: 5,
                tolerance: 0.0,
                acceleration,
            };
            let report = arap.solve(&targets, &mut x, &opts).unwrap();
            assert_eq!(report.iterations, 5);
            let worst = x
                .iter()
                .zip(mesh.positions.as_slice())
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-12,
                "{energy:?}, {acceleration:?}: moved by {worst:e}"
            );
            assert!(
                report.final_energy() <= 1e-12 * energy_scale(&mesh),
                "{energy:?}, {acceleration:?}: energy {}",
                report.final_energy()
            );
        }
    }
}

#[test]
fn rigid_handle_motion_gives_the_rigid_motion() {
    let mesh = load("data/cgal_arap/cactus.off");
    let h = handles(&mesh);
    for (energy, acceleration) in ENERGIES
        .into_iter()
        .flat_map(|e| ACCELERATIONS[1..].iter().map(move |&a| (e, a)))
    {
        let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
        let targets: Vec<Vec3> = h.iter().map(|&v| rigid(mesh.positions[v])).collect();
        let mut x = mesh.positions.as_slice().to_vec();
        let opts = SolveOptions {
            max_iterations: 2000,
            tolerance: 0.0,
            acceleration,
        };
        let report = arap.solve(&targets, &mut x, &opts).unwrap();
        let worst = x
            .iter()
            .zip(mesh.positions.as_slice())
            .map(|(a, b)| (a - rigid(*b)).norm())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-10,
            "{energy:?}, {acceleration:?}: off the rigid motion by {worst:e} after {} its",
            report.iterations
        );
        assert!(
            report.final_energy() <= 1e-12 * energy_scale(&mesh),
            "{energy:?}: {}",
            report.final_energy()
        );
    }
}

fn cylinder_problem() -> (TriMesh, Vec<VertexId>, Vec<Vec3>) {
    twisted_cylinder(24, 32)
}

/// An open cylinder of radius 1 with `rings + 1` rings 0.25 apart: bottom ring fixed, top ring
/// twisted by 45 degrees.
fn twisted_cylinder(rings: u32, around: u32) -> (TriMesh, Vec<VertexId>, Vec<Vec3>) {
    jittered_twisted_cylinder(rings, around, 0.25, 0.0)
}

/// As [`twisted_cylinder`] with rings `spacing` apart and every vertex moved on the surface by up
/// to `jitter` times the ring and angular spacings (deterministic).
fn jittered_twisted_cylinder(
    rings: u32,
    around: u32,
    spacing: f64,
    jitter: f64,
) -> (TriMesh, Vec<VertexId>, Vec<Vec3>) {
    let mut rng = SplitMix64::new(7);
    let mut p = Vec::new();
    for i in 0..=rings {
        for j in 0..around {
            let a = (j as f64 + rng.range(-jitter, jitter)) / around as f64 * std::f64::consts::TAU;
            let y = (i as f64 + rng.range(-jitter, jitter)) * spacing;
            p.push(Vec3::new(a.cos(), y, a.sin()));
        }
    }
    let id = |i: u32, j: u32| i * around + (j % around);
    let mut f = Vec::new();
    for i in 0..rings {
        for j in 0..around {
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
        }
    }
    let mesh = TriMesh::from_triangles(p, &f).unwrap();
    let twist = Rotation3::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_4);
    let mut h = Vec::new();
    let mut t = Vec::new();
    for j in 0..around {
        h.push(VertexId(id(0, j)));
        t.push(mesh.positions[VertexId(id(0, j))]);
        h.push(VertexId(id(rings, j)));
        t.push(twist * mesh.positions[VertexId(id(rings, j))]);
    }
    (mesh, h, t)
}

/// The energy reported is Eq. 6 summed cell by cell with the rotations the solver holds, checked
/// against a direct evaluation on an irregular mesh after a few iterations of a non-rigid pull:
/// spokes-and-rims from each face's half cotangents (a face counts in the cells of its three
/// corners), spokes from the Laplacian's weights (each ordered neighbour pair once).
#[test]
fn the_reported_energy_is_the_sum_over_cells() {
    let mesh = load("data/cgal_arap/cactus.off");
    let h = handles(&mesh);
    let rest = mesh.positions.as_slice().to_vec();
    let t: Vec<Vec3> = h
        .iter()
        .map(|v| {
            let p = rest[v.idx()];
            p + Vec3::new(0.2 * p.y.sin(), 0.1 * p.x, 0.05 * p.z * p.z)
        })
        .collect();
    let laplacian = darts::mesh::cotan_laplacian(&mesh);
    for energy in ENERGIES {
        let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
        let mut x = rest.clone();
        let opts = SolveOptions {
            max_iterations: 5,
            tolerance: 0.0,
            acceleration: Acceleration::None,
        };
        let report = arap.solve(&t, &mut x, &opts).unwrap();
        let r = |v: usize| arap.rotation(VertexId::from_idx(v)).unwrap();
        let (mut direct, mut scale) = (0.0, 0.0);
        match energy {
            ArapEnergy::SpokesAndRims => {
                for f in mesh.connectivity.faces() {
                    let c = mesh.connectivity.face_vertices(f).map(|v| v.idx());
                    for k in 0..3 {
                        let (o, a, b) = (c[k], c[(k + 1) % 3], c[(k + 2) % 3]);
                        let (u, v) = (rest[a] - rest[o], rest[b] - rest[o]);
                        let half_cot = 0.5 * u.dot(&v) / u.cross(&v).norm();
                        let (e, e_new) = (rest[b] - rest[a], x[b] - x[a]);
                        for &i in &c {
                            direct += half_cot * (e_new - r(i) * e).norm_squared();
                            scale += half_cot.abs() * (e_new.norm_squared() + e.norm_squared());
                        }
                    }
                }
            }
            ArapEnergy::Spokes => {
                for (j, i, w) in darts::linalg::triplets(&laplacian) {
                    if i != j {
                        let (e, e_new) = (rest[i] - rest[j], x[i] - x[j]);
                        direct += w * (e_new - r(i) * e).norm_squared();
                        scale += w.abs() * (e_new.norm_squared() + e.norm_squared());
                    }
                }
            }
        }
        let reported = report.final_energy();
        assert!(
            direct > 1e-3 * scale,
            "{energy:?}: the pull deforms the mesh"
        );
        assert!(
            (reported - direct).abs() <= 1e-11 * scale,
            "{energy:?}: reported {reported} vs direct {direct}"
        );
    }
}

#[test]
fn energy_never_increases_over_plain_iterations() {
    let (mesh, h, t) = cylinder_problem();
    for energy in ENERGIES {
        let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
        let mut x = mesh.positions.as_slice().to_vec();
        let opts = SolveOptions {
            max_iterations: 60,
            tolerance: 0.0,
            acceleration: Acceleration::None,
        };
        let report = arap.solve(&t, &mut x, &opts).unwrap();
        assert_eq!(report.energies.len(), 61);
        for w in report.energies.windows(2) {
            assert!(
                w[1] <= w[0] * (1.0 + 1e-10),
                "{energy:?}: energy rose {} -> {}",
                w[0],
                w[1]
            );
        }
        assert!(report.energies[60] < 0.5 * report.energies[0]);
    }
}

#[test]
fn anderson_reaches_the_same_energy_in_fewer_iterations() {
    let (mesh, h, t) = cylinder_problem();
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h).unwrap();
    let goal = hundred_from_rest(&mut arap, &mesh, &t, Acceleration::None).final_energy();
    let fast = hundred_from_rest(&mut arap, &mesh, &t, Acceleration::Anderson { window: 5 });
    let reached = fast
        .energies
        .iter()
        .position(|&e| e <= goal)
        .expect("Anderson reaches the goal");
    assert!(
        reached < 60,
        "Anderson needed {reached} iterations for plain's 100"
    );
    for w in fast.energies.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-10),
            "safeguard failed: {} -> {}",
            w[0],
            w[1]
        );
    }
}

/// A 45-degree twist of a long, finely meshed cylinder first collapses into the top of the
/// cylinder, then relaxes down its length along soft modes, on an energy plateau that plain
/// iterations leave slowly. Anderson's history sees the plateau as slow or growing modes; its step
/// must neither jump back towards the stationary point it is leaving nor overshoot along the soft
/// modes, or the energy safeguard rejects it and Anderson creeps at the plain rate.
#[test]
fn anderson_leaves_the_plateau_of_a_long_twist() {
    let (mesh, h, t) = jittered_twisted_cylinder(100, 250, 4.0 / 100.0, 0.2);
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h).unwrap();
    let mut run = |acceleration| hundred_from_rest(&mut arap, &mesh, &t, acceleration);
    let plain = run(Acceleration::None);
    let goal = plain.final_energy();
    // The plateau: after a fast start, plain iterations lose less than 2% of the energy between
    // iterations 15 and 40, and more than 30% by iteration 100.
    let e = &plain.energies;
    assert!(
        e[40] > 0.98 * e[15] && goal < 0.7 * e[15],
        "no plateau: {e:?}"
    );
    let fast = run(Acceleration::Anderson { window: 5 });
    let reached = first_at(&fast.energies, goal);
    assert!(
        reached.is_some_and(|k| k <= 40),
        "Anderson reaches plain's 100-iteration energy {goal:.6e} at {reached:?} ({} rejections)",
        fast.rejections
    );
    for w in fast.energies.windows(2) {
        assert!(w[1] <= w[0], "Anderson's energy rose {} -> {}", w[0], w[1]);
    }
}

/// Exactly 100 iterations from the rest pose towards the handle targets `t`.
fn hundred_from_rest(
    arap: &mut Arap,
    mesh: &TriMesh,
    t: &[Vec3],
    acceleration: Acceleration,
) -> darts::arap::SolveReport {
    let mut x = mesh.positions.as_slice().to_vec();
    let opts = SolveOptions {
        max_iterations: 100,
        tolerance: 0.0,
        acceleration,
    };
    arap.solve(t, &mut x, &opts).unwrap()
}

/// The first iteration whose energy is at most `goal`.
fn first_at(energies: &[f64], goal: f64) -> Option<usize> {
    energies.iter().position(|&e| e <= goal)
}

/// On a long twisted cylinder the twist relaxes through a soft mode that plain iterations crawl
/// through; L-BFGS, preconditioned by the same factor, does not.
#[test]
fn lbfgs_reaches_plain_energy_sooner_and_never_rises() {
    for (rings, around) in [(24, 32), (120, 16)] {
        let (mesh, h, t) = twisted_cylinder(rings, around);
        for energy in ENERGIES {
            let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
            let run =
                |arap: &mut Arap, acceleration| hundred_from_rest(arap, &mesh, &t, acceleration);
            let plain = run(&mut arap, Acceleration::None);
            let goal = plain.final_energy();
            let anderson = run(&mut arap, Acceleration::Anderson { window: 5 }); // for the log
            let lbfgs = run(&mut arap, Acceleration::Lbfgs { memory: 5 });
            for w in lbfgs.energies.windows(2) {
                // No rise beyond the evaluation's round-off once converged (the energy is a
                // difference of terms of the size of the initial energy).
                assert!(
                    w[1] <= w[0] + 1e-10 * lbfgs.energies[0],
                    "{energy:?}: L-BFGS energy rose {} -> {}",
                    w[0],
                    w[1]
                );
            }
            let reached = first_at(&lbfgs.energies, goal);
            eprintln!(
                "{rings}x{around} {energy:?}: plain E100 {goal:.6e}; Anderson reaches it at {:?}, \
                 L-BFGS at {reached:?} ({} rejections) and ends at {:.6e}",
                first_at(&anderson.energies, goal),
                lbfgs.rejections,
                lbfgs.final_energy()
            );
            assert!(
                reached.is_some_and(|k| k <= 30),
                "{rings}x{around} {energy:?}: L-BFGS reaches plain's 100-iteration energy at {reached:?}"
            );
            if rings > 100 {
                // The soft mode: plain iterations are far from the minimum after 100.
                assert!(lbfgs.final_energy() < 0.8 * goal);
            }
        }
    }
}

#[test]
fn early_stop_follows_the_tolerance() {
    let (mesh, h, t) = cylinder_problem();
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h).unwrap();
    let mut x = mesh.positions.as_slice().to_vec();
    let r = arap
        .solve(
            &t,
            &mut x,
            &SolveOptions {
                max_iterations: 1000,
                tolerance: 1e-6,
                acceleration: Acceleration::None,
            },
        )
        .unwrap();
    assert!(r.converged && r.iterations < 1000);
    let e = &r.energies;
    let n = e.len();
    assert!((e[n - 2] - e[n - 1]).abs() <= 1e-6 * e[n - 2]);
    assert!((e[n - 3] - e[n - 2]).abs() > 1e-6 * e[n - 3]);
}

#[test]
fn an_interrupt_stops_the_solve_at_the_last_iterate() {
    use darts::interrupt::Interrupt;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    let (mesh, h, t) = cylinder_problem();
    for acceleration in [
        Acceleration::None,
        Acceleration::Anderson { window: 5 },
        Acceleration::Lbfgs { memory: 3 },
    ] {
        let options = |max_iterations| SolveOptions {
            max_iterations,
            tolerance: 0.0,
            acceleration,
        };
        let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h).unwrap();
        let mut seven = mesh.positions.as_slice().to_vec();
        arap.solve(&t, &mut seven, &options(7)).unwrap();
        // Asked once per iteration: "stop" on the seventh question.
        let asked = Arc::new(AtomicUsize::new(0));
        let counter = asked.clone();
        arap.set_interrupt(Some(Interrupt::new(move || {
            counter.fetch_add(1, Ordering::Relaxed) + 1 >= 7
        })));
        let mut x = mesh.positions.as_slice().to_vec();
        let err = arap.solve(&t, &mut x, &options(100)).unwrap_err();
        assert_eq!(
            err,
            ArapError::Interrupted { iterations: 7 },
            "{acceleration:?}"
        );
        assert_eq!(err.to_string(), "interrupted after 7 iterations");
        assert_eq!(asked.load(Ordering::Relaxed), 7);
        assert_eq!(
            x, seven,
            "{acceleration:?}: the positions are the seventh iterate"
        );
        arap.set_interrupt(None);
        arap.solve(&t, &mut x, &options(3)).unwrap();
    }
}

#[test]
fn soft_targets_pull_without_refactoring() {
    let mesh = load("data/cgal_arap/cactus.off");
    let fixed: Vec<VertexId> = (0..mesh.n_vertices())
        .filter(|&i| mesh.positions.as_slice()[i].y < -0.6)
        .map(VertexId::from_idx)
        .collect();
    let top = (0..mesh.n_vertices())
        .max_by(|&a, &b| {
            mesh.positions.as_slice()[a]
                .y
                .total_cmp(&mesh.positions.as_slice()[b].y)
        })
        .map(VertexId::from_idx)
        .unwrap();
    let targets: Vec<Vec3> = fixed.iter().map(|&v| mesh.positions[v]).collect();
    let mut arap = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &fixed, &[(top, 1e3)]).unwrap();
    let opts = SolveOptions {
        max_iterations: 50,
        tolerance: 0.0,
        acceleration: Acceleration::None,
    };
    // Soft target at rest: nothing moves.
    let mut x = mesh.positions.as_slice().to_vec();
    arap.solve(&targets, &mut x, &opts).unwrap();
    assert!((x[top.idx()] - mesh.positions[top]).norm() < 1e-10);
    let mut last_gap = f64::INFINITY;
    for shift in [0.05, 0.1, 0.2] {
        let goal = mesh.positions[top] + Vec3::new(shift, 0.0, 0.0);
        arap.set_soft_targets(&[goal]).unwrap();
        let mut x = mesh.positions.as_slice().to_vec();
        arap.solve(&targets, &mut x, &opts).unwrap();
        let moved = x[top.idx()] - mesh.positions[top];
        assert!(moved.x > 0.5 * shift, "shift {shift}: moved {moved:?}");
        let gap = (x[top.idx()] - goal).norm();
        assert!(gap < 0.5 * shift);
        last_gap = last_gap.min(gap);
    }
    assert!(last_gap.is_finite());
}

#[test]
fn bad_problems_give_named_errors() {
    let mesh = load("data/cgal_arap/cactus.off");
    let n = mesh.n_vertices();
    let e = ArapEnergy::SpokesAndRims;
    assert!(matches!(
        Arap::with_handles(&mesh, e, &[VertexId(0), VertexId(n as u32)]),
        Err(ArapError::VertexOutOfRange {
            role: "handle",
            position: 1,
            ..
        })
    ));
    assert!(matches!(
        Arap::with_handles(&mesh, e, &[VertexId(3), VertexId(3)]),
        Err(ArapError::RepeatedVertex {
            vertex: VertexId(3),
            ..
        })
    ));
    assert!(matches!(
        Arap::with_handles(&mesh, e, &[]),
        Err(ArapError::FreeComponent { component: 0, .. })
    ));
    assert!(matches!(
        Arap::new(&mesh, e, &[VertexId(1)], &[(VertexId(1), 1.0)]),
        Err(ArapError::SoftTargetOnHandle { .. })
    ));
    assert!(matches!(
        Arap::new(&mesh, e, &[VertexId(1)], &[(VertexId(2), f64::NAN)]),
        Err(ArapError::BadWeight { .. })
    ));
    let mut arap = Arap::with_handles(&mesh, e, &[VertexId(1), VertexId(2)]).unwrap();
    let mut x = mesh.positions.as_slice().to_vec();
    let opts = SolveOptions::default();
    assert!(matches!(
        arap.solve(&[Vec3::zeros()], &mut x, &opts),
        Err(ArapError::LengthMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        arap.solve(
            &[Vec3::zeros(), Vec3::new(f64::INFINITY, 0.0, 0.0)],
            &mut x,
            &opts
        ),
        Err(ArapError::NonFinite {
            what: "handle target",
            index: 1
        })
    ));
    x[7].y = f64::NAN;
    assert!(matches!(
        arap.solve(&[Vec3::zeros(), Vec3::zeros()], &mut x, &opts),
        Err(ArapError::NonFinite {
            what: "initial position",
            index: 7
        })
    ));
    let mut x = mesh.positions.as_slice().to_vec();
    for acceleration in [
        Acceleration::Anderson { window: 0 },
        Acceleration::Lbfgs { memory: 0 },
    ] {
        let bad = SolveOptions {
            acceleration,
            ..opts
        };
        assert!(matches!(
            arap.solve(&[Vec3::zeros(), Vec3::zeros()], &mut x, &bad),
            Err(ArapError::InvalidOption(_))
        ));
    }
    // Two components, one anchored: the other is reported.
    let mut p = mesh.positions.as_slice().to_vec();
    p.extend(
        mesh.positions
            .as_slice()
            .iter()
            .map(|q| q + Vec3::new(5.0, 0.0, 0.0)),
    );
    let mut f = mesh.triangle_indices();
    f.extend(
        mesh.triangle_indices()
            .iter()
            .map(|t| t.map(|v| v + n as u32)),
    );
    let two = TriMesh::from_triangles(p, &f).unwrap();
    assert!(matches!(
        Arap::with_handles(&two, e, &[VertexId(0)]),
        Err(ArapError::FreeComponent { component: 1, vertex, vertices }) if vertex.idx() == n && vertices == n
    ));
    // A soft target anchors a component too.
    assert!(Arap::new(&two, e, &[VertexId(0)], &[(VertexId(n as u32), 1.0)]).is_ok());
}

#[test]
fn a_new_handle_set_gives_the_same_result_as_a_fresh_problem() {
    let (mesh, h, t) = cylinder_problem();
    let opts = SolveOptions {
        max_iterations: 20,
        tolerance: 0.0,
        acceleration: Acceleration::None,
    };
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h[..4]).unwrap();
    arap.set_handles(&h, &[]).unwrap();
    let mut x = mesh.positions.as_slice().to_vec();
    let a = arap.solve(&t, &mut x, &opts).unwrap();
    let mut fresh = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &h).unwrap();
    let mut y = mesh.positions.as_slice().to_vec();
    let b = fresh.solve(&t, &mut y, &opts).unwrap();
    assert_eq!(a.energies, b.energies);
    assert_eq!(x, y);
    assert!(matches!(
        arap.set_handles(&[], &[]),
        Err(ArapError::FreeComponent { .. })
    ));
    // With soft targets too: first at their rest positions, then moved.
    let soft = [(VertexId(200), 10.0), (VertexId(333), 5.0)];
    arap.set_handles(&h, &soft).unwrap();
    let mut fresh = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &h, &soft).unwrap();
    let (mut x, mut y) = (
        mesh.positions.as_slice().to_vec(),
        mesh.positions.as_slice().to_vec(),
    );
    let (a, b) = (
        arap.solve(&t, &mut x, &opts).unwrap(),
        fresh.solve(&t, &mut y, &opts).unwrap(),
    );
    assert_eq!(a.energies, b.energies);
    assert_eq!(x, y);
    let goals = [
        mesh.positions[VertexId(200)] + Vec3::new(0.1, 0.0, 0.0),
        mesh.positions[VertexId(333)],
    ];
    arap.set_soft_targets(&goals).unwrap();
    fresh.set_soft_targets(&goals).unwrap();
    let (mut x, mut y) = (
        mesh.positions.as_slice().to_vec(),
        mesh.positions.as_slice().to_vec(),
    );
    let (a, b) = (
        arap.solve(&t, &mut x, &opts).unwrap(),
        fresh.solve(&t, &mut y, &opts).unwrap(),
    );
    assert_eq!(a.energies, b.energies);
    assert_eq!(x, y);
}

#[test]
fn the_energy_gradient_matches_finite_differences() {
    let (mesh, handles, _) = cylinder_problem();
    for energy in [ArapEnergy::SpokesAndRims, ArapEnergy::Spokes] {
        let soft = [(VertexId(100), 2.5), (VertexId(340), 0.5)];
        let mut arap = Arap::new(&mesh, energy, &handles, &soft).unwrap();
        arap.set_soft_targets(&[Vec3::new(0.1, 0.2, 0.3), Vec3::new(-0.2, 0.0, 0.1)])
            .unwrap();
        // A smooth non-rigid configuration.
        let x: Vec<Vec3> = mesh
            .positions
            .as_slice()
            .iter()
            .map(|p| p + Vec3::new(0.1 * p.y.sin(), 0.05 * p.x * p.z, 0.02 * p.y * p.y))
            .collect();
        let mut g = vec![Vec3::zeros(); x.len()];
        let e = arap.energy_gradient(&x, &mut g).unwrap();
        assert!(e > 0.0);
        let h = 1e-6;
        let mut scratch = vec![Vec3::zeros(); x.len()];
        for i in (0..x.len()).step_by(x.len() / 25) {
            for a in 0..3 {
                let mut xp = x.clone();
                xp[i][a] += h;
                let mut xm = x.clone();
                xm[i][a] -= h;
                let fd = (arap.energy_gradient(&xp, &mut scratch).unwrap()
                    - arap.energy_gradient(&xm, &mut scratch).unwrap())
                    / (2.0 * h);
                assert!(
                    (fd - g[i][a]).abs() <= 1e-6 * (1.0 + g[i][a].abs()),
                    "{energy:?} vertex {i} axis {a}: {} vs {fd}",
                    g[i][a]
                );
            }
        }
    }
}

#[test]
fn changing_soft_weights_refactors_and_matches_a_fresh_problem() {
    let (mesh, handles, targets) = cylinder_problem();
    let soft: Vec<(VertexId, f64)> = (0..mesh.n_vertices() as u32)
        .step_by(11)
        .filter(|v| !handles.contains(&VertexId(*v)))
        .map(|v| (VertexId(v), 1.0))
        .collect();
    let heavier: Vec<(VertexId, f64)> = soft
        .iter()
        .map(|&(v, _)| (v, 3.0 + (v.0 % 5) as f64))
        .collect();
    let options = SolveOptions {
        max_iterations: 20,
        tolerance: 0.0,
        acceleration: Acceleration::None,
    };
    let mut changed = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &handles, &soft).unwrap();
    changed
        .set_soft_weights(&heavier.iter().map(|s| s.1).collect::<Vec<_>>())
        .unwrap();
    let mut fresh = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &handles, &heavier).unwrap();
    let mut a = mesh.positions.as_slice().to_vec();
    let mut b = a.clone();
    changed.solve(&targets, &mut a, &options).unwrap();
    fresh.solve(&targets, &mut b, &options).unwrap();
    let d = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    assert!(d < 1e-10, "differs by {d}");
    assert!(matches!(
        changed.set_soft_weights(&vec![0.0; soft.len()]),
        Err(ArapError::InvalidOption(_))
    ));
    assert!(matches!(
        changed.set_soft_weights(&[1.0]),
        Err(ArapError::InvalidOption(_))
    ));
}

#[test]
fn with_a_scale_range_a_uniformly_scaled_target_costs_nothing() {
    let (mesh, handles, _) = cylinder_problem();
    let scaled = |p: &Vec3| p * 1.3 + Vec3::new(0.2, 0.0, -0.1);
    let targets: Vec<Vec3> = handles
        .iter()
        .map(|&h| scaled(&mesh.positions[h]))
        .collect();
    let options = SolveOptions {
        max_iterations: 300,
        tolerance: 0.0,
        acceleration: Acceleration::Anderson { window: 5 },
    };
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &handles).unwrap();
    let mut rigid = mesh.positions.as_slice().to_vec();
    let rigid_energy = arap
        .solve(&targets, &mut rigid, &options)
        .unwrap()
        .final_energy();
    arap.set_scale_range(Some((0.5, 2.0))).unwrap();
    let mut similar = mesh.positions.as_slice().to_vec();
    let report = arap.solve(&targets, &mut similar, &options).unwrap();
    let want: Vec<Vec3> = mesh.positions.as_slice().iter().map(scaled).collect();
    let d = similar
        .iter()
        .zip(&want)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    assert!(d < 1e-6, "off the scaled mesh by {d}");
    assert!(
        report.final_energy() < 1e-9 * rigid_energy,
        "{} vs rigid {rigid_energy}",
        report.final_energy()
    );
    // The gradient stays exact with scales.
    let x: Vec<Vec3> = want
        .iter()
        .map(|p| p + Vec3::new(0.05 * p.y.sin(), 0.0, 0.03 * p.x))
        .collect();
    let mut g = vec![Vec3::zeros(); x.len()];
    arap.energy_gradient(&x, &mut g).unwrap();
    let mut scratch = g.clone();
    let h = 1e-6;
    for i in (0..x.len()).step_by(53) {
        let mut xp = x.clone();
        xp[i].x += h;
        let mut xm = x.clone();
        xm[i].x -= h;
        let fd = (arap.energy_gradient(&xp, &mut scratch).unwrap()
            - arap.energy_gradient(&xm, &mut scratch).unwrap())
            / (2.0 * h);
        assert!(
            (fd - g[i].x).abs() <= 1e-6 * (1.0 + g[i].x.abs()),
            "vertex {i}: {} vs {fd}",
            g[i].x
        );
    }
    assert!(matches!(
        arap.set_scale_range(Some((1.2, 2.0))),
        Err(ArapError::InvalidOption(_))
    ));
}

/// Run to convergence, L-BFGS lands where plain local/global iterations land: it accelerates the
/// same iteration, it does not change the minimiser.
#[test]
fn lbfgs_converges_to_the_plain_iterations_minimiser() {
    let (mesh, h, t) = cylinder_problem();
    for energy in ENERGIES {
        let mut arap = Arap::with_handles(&mesh, energy, &h).unwrap();
        let run = |arap: &mut Arap, acceleration, iterations| {
            let mut x = mesh.positions.as_slice().to_vec();
            let opts = SolveOptions {
                max_iterations: iterations,
                tolerance: 1e-14,
                acceleration,
            };
            let r = arap.solve(&t, &mut x, &opts).unwrap();
            (x, r)
        };
        let (plain, rp) = run(&mut arap, Acceleration::None, 20_000);
        let (fast, rf) = run(&mut arap, Acceleration::Lbfgs { memory: 5 }, 20_000);
        let worst = plain
            .iter()
            .zip(&fast)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        // Bounding-box diagonal of the cylinder: sqrt(2^2 + 2^2 + 6^2) ~ 6.6.
        assert!(
            worst <= 1e-6,
            "{energy:?}: {worst:e} apart (plain {} its, L-BFGS {} its)",
            rp.iterations,
            rf.iterations
        );
        assert!(
            rf.iterations < rp.iterations / 2,
            "{} vs {}",
            rf.iterations,
            rp.iterations
        );
    }
}

/// A soft-target update (closest points on a plane, weights doubled after a few evaluations, which
/// refactors): L-BFGS drops its pairs when the matrix changes and ends where Anderson ends.
#[test]
fn lbfgs_follows_soft_updates_and_weight_changes() {
    let (mesh, h, t) = cylinder_problem();
    // The middle ring (ring 12 of 24, 32 around) is pulled onto the plane z = 0.3.
    let soft: Vec<(VertexId, f64)> = (12 * 32..13 * 32).map(|v| (VertexId(v), 1.0)).collect();
    let mut results = Vec::new();
    for acceleration in [
        Acceleration::Anderson { window: 5 },
        Acceleration::Lbfgs { memory: 5 },
    ] {
        let mut arap = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &h, &soft).unwrap();
        let mut calls = 0;
        let mut update = |x: &[Vec3], targets: &mut [Vec3], weights: &mut [f64]| {
            calls += 1;
            for ((v, _), (t, w)) in soft.iter().zip(targets.iter_mut().zip(weights.iter_mut())) {
                let p = x[v.idx()];
                *t = Vec3::new(p.x, p.y, 0.3);
                if calls > 4 {
                    *w = 2.0;
                }
            }
            0.0
        };
        let mut x = mesh.positions.as_slice().to_vec();
        let opts = SolveOptions {
            max_iterations: 5000,
            tolerance: 1e-13,
            acceleration,
        };
        let r = arap
            .solve_with(&t, &mut x, &opts, Some(&mut update))
            .unwrap();
        assert!(r.converged, "{acceleration:?}: {} iterations", r.iterations);
        // Once the weights stop changing the objective is fixed and must not rise.
        for w in r.energies[6..].windows(2) {
            assert!(
                w[1] <= w[0] + 1e-10 * r.energies[0],
                "{acceleration:?}: {} -> {}",
                w[0],
                w[1]
            );
        }
        assert!(arap.soft_weights().iter().all(|&w| w == 2.0));
        results.push(x);
    }
    let worst = results[0]
        .iter()
        .zip(&results[1])
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-5, "Anderson and L-BFGS end {worst:e} apart");
}
