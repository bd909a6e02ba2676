//! ARAP: identities (rest pose, rigid motions), monotone energy, Anderson, soft targets, errors.

mod common;

use common::load;
use darts::arap::{Arap, ArapEnergy, ArapError, SolveOptions};
use darts::mesh::geometry::bounding_box;
use darts::mesh::{TriMesh, Vec3, VertexId};
use nalgebra::{Rotation3, Unit};

const ENERGIES: [ArapEnergy; 2] = [ArapEnergy::SpokesAndRims, ArapEnergy::Spokes];

/// Handles: every 50th vertex plus the lowest one.
fn handles(mesh: &TriMesh) -> Vec<VertexId> {
    (0..mesh.n_vertices())
        .step_by(50)
        .map(VertexId::from_idx)
        .collect()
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
        let mut arap = Arap::new(&mesh, energy, &h, &[]).unwrap();
        let targets: Vec<Vec3> = h.iter().map(|&v| mesh.positions[v]).collect();
        let mut x = mesh.positions.as_slice().to_vec();
        let opts = SolveOptions {
            max_iterations: 5,
            tolerance: 0.0,
            anderson: None,
        };
        let report = arap.solve(&targets, &mut x, &opts).unwrap();
        assert_eq!(report.iterations, 5);
        let worst = x
            .iter()
            .zip(mesh.positions.as_slice())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12, "{energy:?}: moved by {worst:e}");
        let scale: f64 = mesh
            .positions
            .as_slice()
            .iter()
            .map(|p| p.norm_squared())
            .sum();
        assert!(
            report.final_energy() <= 1e-12 * scale,
            "{energy:?}: energy {}",
            report.final_energy()
        );
    }
}

#[test]
fn rigid_handle_motion_gives_the_rigid_motion() {
    let mesh = load("data/cgal_arap/cactus.off");
    let h = handles(&mesh);
    for energy in ENERGIES {
        let mut arap = Arap::new(&mesh, energy, &h, &[]).unwrap();
        let targets: Vec<Vec3> = h.iter().map(|&v| rigid(mesh.positions[v])).collect();
        let mut x = mesh.positions.as_slice().to_vec();
        let opts = SolveOptions {
            max_iterations: 2000,
            tolerance: 0.0,
            anderson: Some(5),
        };
        let report = arap.solve(&targets, &mut x, &opts).unwrap();
        let worst = x
            .iter()
            .zip(mesh.positions.as_slice())
            .map(|(a, b)| (a - rigid(*b)).norm())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-10,
            "{energy:?}: off the rigid motion by {worst:e} after {} its",
            report.iterations
        );
        let scale: f64 = mesh
            .positions
            .as_slice()
            .iter()
            .map(|p| p.norm_squared())
            .sum();
        assert!(
            report.final_energy() <= 1e-12 * scale,
            "{energy:?}: {}",
            report.final_energy()
        );
    }
}
