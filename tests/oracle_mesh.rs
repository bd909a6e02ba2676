//! Parity with libigl 2.6.3 on the bundled meshes: cotangent Laplacian, mass matrices, boundary loops
//! and vertex normals. Fixtures come from `tests/oracle/mesh_oracle.py` (rerun by CI).
//!
//! Tolerances: matrix entries within `1e-12 * max|entry|`; normals within `1e-12` per component;
//! triangles identical; boundary loops equal as cyclic sequences.

mod common;

use common::{assert_oracle_triangles, cyclic_eq, fixture_dir, load, Npz};
use darts::linalg::triplets;
use darts::mesh::geometry::{vertex_normals, NormalWeighting};
use darts::mesh::topology::boundary_loops;
use darts::mesh::vertex_masses;
use darts::mesh::{cotan_laplacian, MassKind, TriMesh};

const MESHES: [(&str, &str); 7] = [
    ("body_tpose", "data/makehuman/body_tpose.obj"),
    ("helper_tights", "data/makehuman/helper_tights_apose.obj"),
    ("helper_skirt", "data/makehuman/helper_skirt_apose.obj"),
    ("cactus", "data/cgal_arap/cactus.off"),
    ("lowpoly_3pc", "data/anny_lowpoly/notoes_collapse3pc.obj"),
    ("lowpoly_5pc", "data/anny_lowpoly/notoes_collapse5pc.obj"),
    ("lowpoly_10pc", "data/anny_lowpoly/notoes_collapse10pc.obj"),
];

fn each(check: impl Fn(&str, &TriMesh, &mut Npz)) {
    for (name, rel) in MESHES {
        let mesh = load(rel);
        let mut npz = Npz::open(&fixture_dir("mesh").join(format!("{name}.npz")));
        check(name, &mesh, &mut npz);
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn triangulation_is_the_one_the_oracle_used() {
    each(assert_oracle_triangles);
}

#[test]
fn cotan_laplacian_matches_libigl() {
    each(|name, mesh, npz| {
        let l = cotan_laplacian(mesh);
        let indptr = npz.i64s("L_indptr");
        let indices = npz.i64s("L_indices");
        let data = npz.f64s("L_data");
        let tol = 1e-12 * max_abs(&data);
        // Same sparsity pattern (libigl keeps structurally present entries even if zero).
        let (sym, val) = l.parts();
        let ours_ptr: Vec<i64> = sym.col_ptr().iter().map(|&x| x as i64).collect();
        let ours_idx: Vec<i64> = sym.row_idx().iter().map(|&x| x as i64).collect();
        assert_eq!(ours_ptr, indptr, "{name}: column pointers differ");
        assert_eq!(ours_idx, indices, "{name}: row indices differ");
        let worst = val
            .iter()
            .zip(&data)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= tol,
            "{name}: max |L - L_igl| = {worst:e} > {tol:e}"
        );
    });
}

#[test]
fn mass_matrices_match_libigl() {
    each(|name, mesh, npz| {
        for (kind, key) in [
            (MassKind::Voronoi, "M_voronoi"),
            (MassKind::Barycentric, "M_barycentric"),
        ] {
            let ours = vertex_masses(mesh, kind);
            let theirs = npz.f64s(key);
            let tol = 1e-12 * max_abs(&theirs);
            let worst = ours
                .as_slice()
                .iter()
                .zip(&theirs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert_eq!(ours.len(), theirs.len());
            assert!(
                worst <= tol,
                "{name} {kind:?}: max diff {worst:e} > {tol:e}"
            );
        }
    });
}

#[test]
fn boundary_loops_match_libigl() {
    each(|name, mesh, npz| {
        let flat = npz.i64s("loops_flat");
        let offsets = npz.i64s("loops_offsets");
        let mut theirs: Vec<Vec<i64>> = offsets
            .windows(2)
            .map(|w| flat[w[0] as usize..w[1] as usize].to_vec())
            .collect();
        let ours: Vec<Vec<i64>> = boundary_loops(&mesh.connectivity)
            .iter()
            .map(|l| l.iter().map(|v| i64::from(v.0)).collect())
            .collect();
        assert_eq!(ours.len(), theirs.len(), "{name}: loop count");
        for l in &ours {
            let k = theirs
                .iter()
                .position(|t| cyclic_eq(l, t))
                .unwrap_or_else(|| panic!("{name}: loop {l:?} not found in libigl's {theirs:?}"));
            theirs.swap_remove(k);
        }
    });
}

#[test]
fn vertex_normals_match_libigl() {
    each(|name, mesh, npz| {
        for (w, key) in [
            (NormalWeighting::Angle, "N_angle"),
            (NormalWeighting::Area, "N_area"),
        ] {
            let ours = vertex_normals(mesh, w);
            let theirs = npz.f64s(key);
            let worst = ours
                .as_slice()
                .iter()
                .enumerate()
                .flat_map(|(i, n)| (0..3).map(move |k| (n[k], i, k)))
                .map(|(x, i, k)| (x - theirs[3 * i + k]).abs())
                .fold(0.0, f64::max);
            assert!(worst <= 1e-12, "{name} {w:?}: max normal diff {worst:e}");
        }
    });
}

#[test]
fn laplacian_triplets_cover_every_entry() {
    let mesh = load("data/cgal_arap/cactus.off");
    let l = cotan_laplacian(&mesh);
    assert_eq!(triplets(&l).count(), mesh.n_vertices() + 2 * mesh.n_edges());
}
