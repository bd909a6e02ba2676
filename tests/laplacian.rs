//! The cotangent Laplacian and mass matrices: identities that hold for any mesh.

mod common;

use common::load;
use darts::linalg::{mul_vec, triplets};
use darts::math::Vec3;
use darts::mesh::halfedge_half_cotan;
use darts::mesh::vertex_masses;
use darts::mesh::{cotan_laplacian, mass_matrix, MassKind, TriMesh};

const MESHES: [&str; 5] = [
    "data/makehuman/body_tpose.obj",
    "data/makehuman/helper_tights_apose.obj",
    "data/makehuman/helper_skirt_apose.obj",
    "data/cgal_arap/cactus.off",
    "data/anny_lowpoly/notoes_collapse3pc.obj",
];

/// The unit cube, each face split into two right triangles.
fn cube() -> TriMesh {
    let v = [
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [1., 1., 1.],
        [0., 1., 1.],
    ];
    let f = [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    TriMesh::from_triangles(v.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect(), &f).unwrap()
}

/// A deterministic pseudo-random sequence in [-1, 1).
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn rows_sum_to_zero() {
    for rel in MESHES {
        let l = cotan_laplacian(&load(rel));
        let ones = vec![1.0; l.ncols()];
        let worst = mul_vec(&l, &ones)
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(worst <= 1e-12, "{rel}: |L 1| = {worst:e}");
    }
}

#[test]
fn symmetric_and_negative_semidefinite() {
    for rel in MESHES {
        let l = cotan_laplacian(&load(rel));
        let dense: std::collections::HashMap<(usize, usize), f64> =
            triplets(&l).map(|(i, j, v)| ((i, j), v)).collect();
        for (&(i, j), &v) in &dense {
            assert_eq!(
                dense.get(&(j, i)),
                Some(&v),
                "{rel}: L[{i},{j}] != L[{j},{i}]"
            );
        }
        for seed in 0..5 {
            let x = noise(l.ncols(), seed);
            let lx = mul_vec(&l, &x);
            let q: f64 = x.iter().zip(&lx).map(|(a, b)| a * b).sum();
            assert!(q <= 1e-12, "{rel}: x^T L x = {q} > 0");
        }
    }
}

#[test]
fn cube_has_diagonal_minus_three_and_unit_or_zero_entries() {
    let mesh = cube();
    let l = cotan_laplacian(&mesh);
    for (i, j, v) in triplets(&l) {
        if i == j {
            assert_eq!(v, -3.0, "diagonal {i}");
        } else {
            assert!(
                (v - 1.0).abs() < 1e-15 || v.abs() < 1e-15,
                "L[{i},{j}] = {v}"
            );
        }
    }
    // Per angle (libigl's cotmatrix_entries): half cotangents of 45 and 90 degrees.
    for h in mesh.connectivity.halfedges() {
        let c = halfedge_half_cotan(&mesh.connectivity, mesh.positions.as_slice(), h);
        assert!((c - 0.5).abs() < 1e-15 || c.abs() < 1e-15, "{h}: {c}");
    }
}

fn scaled(mesh: &TriMesh, s: f64) -> TriMesh {
    mesh.with_positions(mesh.positions.as_slice().iter().map(|p| p * s).collect())
        .unwrap()
}

#[test]
fn laplacian_is_scale_invariant_and_mass_scales_quadratically() {
    let mesh = load("data/makehuman/body_tpose.obj");
    let l = cotan_laplacian(&mesh);
    let m = vertex_masses(&mesh, MassKind::Voronoi);
    let lmax = l.val().iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for s in [1e8, 1e-8] {
        let other = scaled(&mesh, s);
        let ls = cotan_laplacian(&other);
        let worst = l
            .val()
            .iter()
            .zip(ls.val())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12 * lmax, "scale {s}: L changed by {worst:e}");
        let ms = vertex_masses(&other, MassKind::Voronoi);
        for (a, b) in m.as_slice().iter().zip(ms.as_slice()) {
            assert!(
                (a * s * s - b).abs() <= 1e-12 * b.abs(),
                "scale {s}: mass {a} -> {b}"
            );
        }
    }
}

#[test]
fn masses_sum_to_the_surface_area() {
    for rel in MESHES {
        let mesh = load(rel);
        let area: f64 = darts::mesh::geometry::face_areas(&mesh)
            .as_slice()
            .iter()
            .sum();
        for kind in [MassKind::Voronoi, MassKind::Barycentric] {
            let total: f64 = vertex_masses(&mesh, kind).as_slice().iter().sum();
            assert!(
                (total - area).abs() <= 1e-12 * area,
                "{rel} {kind:?}: {total} vs {area}"
            );
            assert!(vertex_masses(&mesh, kind)
                .as_slice()
                .iter()
                .all(|&m| m > 0.0));
        }
    }
}

#[test]
fn conversions_keep_every_entry() {
    let mesh = load("data/cgal_arap/cactus.off");
    let l = cotan_laplacian(&mesh);
    #[cfg(feature = "nalgebra-sparse")]
    {
        let na = darts::linalg::to_nalgebra(&l);
        assert_eq!(na.nnz(), l.compute_nnz());
        for (i, j, v) in triplets(&l) {
            assert_eq!(na.get_entry(i, j).map(|e| e.into_value()), Some(v));
        }
    }
    #[cfg(feature = "sprs")]
    {
        let sp = darts::linalg::to_sprs(&l);
        assert_eq!(sp.nnz(), l.compute_nnz());
        for (i, j, v) in triplets(&l) {
            assert_eq!(sp.get(i, j), Some(&v));
        }
    }
    let m = mass_matrix(&mesh, MassKind::Voronoi);
    assert_eq!(m.compute_nnz(), mesh.n_vertices());
}

#[test]
fn matrix_market_round_trips_exactly() {
    let mesh = load("data/anny_lowpoly/notoes_collapse3pc.obj");
    let l = cotan_laplacian(&mesh);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("L.mtx");
    darts::io::mtx::write_matrix_market(&path, &l).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('%'));
    let header: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(header, vec![l.nrows(), l.ncols(), l.compute_nnz()]);
    for ((i, j, v), line) in triplets(&l).zip(lines) {
        let t: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(t[0].parse::<usize>().unwrap(), i + 1);
        assert_eq!(t[1].parse::<usize>().unwrap(), j + 1);
        assert_eq!(t[2].parse::<f64>().unwrap().to_bits(), v.to_bits());
    }
}
