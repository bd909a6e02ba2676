//! A second analysis of a matrix with a pattern already analysed costs no ordering: the AMD order
//! is remembered by pattern (`darts::linalg::ordering_cache`), counted by
//! `orderings_computed`. One test in this binary, so no other test's solves move the count.

mod common;

use darts::arap::{Arap, ArapEnergy};
use darts::linalg::ordering_cache::orderings_computed;
use darts::mesh::{TriMesh, VertexId};
use darts::sim::{Cloth, ClothSpec, SimOptions};

fn grid(n: u32) -> TriMesh {
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            p.push(darts::math::Vec3::new(
                i as f64,
                j as f64,
                0.1 * ((i * j) % 3) as f64,
            ));
        }
    }
    TriMesh::from_triangles(p, &common::grid_triangles(n)).expect("a grid is a valid mesh")
}

#[test]
fn a_second_analysis_of_the_same_connectivity_orders_nothing() {
    let mesh = grid(30);
    let handles: Vec<VertexId> = (0..30).map(VertexId).collect();
    let start = orderings_computed();
    let first = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &handles).expect("set-up");
    let after_first = orderings_computed();
    assert!(after_first > start, "the first set-up orders");
    // The same connectivity in another pose, the same handles: no ordering.
    let mut moved = mesh.positions.as_slice().to_vec();
    for p in &mut moved {
        p.z += 0.3 * p.x.sin();
    }
    let posed = mesh.with_positions(moved).expect("same count");
    let second = Arap::with_handles(&posed, ArapEnergy::Spokes, &handles).expect("set-up");
    assert_eq!(
        orderings_computed(),
        after_first,
        "the second set-up ordered again"
    );
    drop((first, second));
    // Other handles (a column through the middle) give another reduced pattern: ordered once,
    // then remembered too.
    let other: Vec<VertexId> = (0..30).map(|j| VertexId(30 * j + 7)).collect();
    Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &other).expect("set-up");
    let after_other = orderings_computed();
    assert_eq!(after_other, after_first + 1);
    Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &other).expect("set-up");
    assert_eq!(orderings_computed(), after_other);
    // The cloth simulator's system: the second cloth of one garment orders nothing.
    let triangles = mesh.triangle_indices();
    let spec = ClothSpec::of(&mesh, &triangles, &[], &handles);
    let options = SimOptions {
        metres_per_unit: 0.01,
        ..SimOptions::default()
    };
    Cloth::new(spec, 1.0 / 24.0, &options).expect("a cloth");
    let after_cloth = orderings_computed();
    assert_eq!(after_cloth, after_other + 1);
    Cloth::new(spec, 1.0 / 24.0, &options).expect("a cloth");
    assert_eq!(orderings_computed(), after_cloth);
}
