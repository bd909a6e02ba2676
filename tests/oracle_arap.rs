//! Parity of the ARAP solver with libigl 2.6.3 (`igl.arap_solve`) and with a double-precision
//! numpy/scipy reference of the same local/global iterations in libigl's order. Fixtures come from
//! `tests/oracle/arap_oracle.py` (rerun by CI).
//!
//! Tolerances, relative to the bounding-box diagonal: `1e-9` against the double-precision reference;
//! `1e-4` against libigl, whose rotations are fitted in float32 (it sits 1e-6..3e-5 from the
//! reference after 10-20 iterations). Both hold for the whole run from the rest pose and for a single
//! iteration from the oracle's own iterate `iters - 1` (`U_ref_prev`, `U_igl_prev`).
//!
//! Exception, whole run of `body_spokes` only: from its 4th iteration the spokes iteration on the body
//! amplifies any difference about 14-fold per iteration (finger cells with negative cotangent
//! weights and reflected covariances), so rounding differences (5e-14 per iteration) grow to ~3e-6 and
//! libigl's float32 errors to ~2e-3 by iteration 10. There the whole run is compared at `1e-4`
//! (reference) and `1e-2` (libigl); the single-iteration checks keep the strict tolerances.

mod common;

use common::{assert_oracle_triangles, fixture_dir, load, Npz};
use darts::arap::{rest_positions, Acceleration, Arap, ArapEnergy, SolveOptions};
use darts::math::Vec3;
use darts::mesh::geometry::bounding_box;
use darts::mesh::{TriMesh, VertexId};

const REF_TOL: f64 = 1e-9;
const IGL_TOL: f64 = 1e-4;

/// (fixture name, mesh path, whole-run tolerances against the reference and libigl, relative to the
/// bounding-box diagonal)
const PROBLEMS: [(&str, &str, f64, f64); 5] = [
    ("cactus_sr", "data/cgal_arap/cactus.off", REF_TOL, IGL_TOL),
    (
        "cactus_spokes",
        "data/cgal_arap/cactus.off",
        REF_TOL,
        IGL_TOL,
    ),
    ("body_sr", "data/makehuman/body_tpose.obj", REF_TOL, IGL_TOL),
    ("body_spokes", "data/makehuman/body_tpose.obj", 1e-4, 1e-2),
    (
        "lowpoly_sr",
        "data/anny_lowpoly/notoes_collapse5pc.obj",
        REF_TOL,
        IGL_TOL,
    ),
];

struct Problem {
    mesh: TriMesh,
    energy: ArapEnergy,
    iters: usize,
    handles: Vec<VertexId>,
    targets: Vec<Vec3>,
    u_ref: Vec<Vec3>,
    u_igl: Vec<Vec3>,
    u_ref_prev: Vec<Vec3>,
    u_igl_prev: Vec<Vec3>,
}

fn points(npz: &mut Npz, name: &str, rows: usize) -> Vec<Vec3> {
    assert_eq!(npz.shape(name), vec![rows as u64, 3], "{name}: shape");
    npz.f64s(name)
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

fn problem(name: &str, rel: &str) -> Problem {
    let mesh = load(rel);
    let mut npz = Npz::open(&fixture_dir("arap").join(format!("{name}.npz")));
    assert_oracle_triangles(name, &mesh, &mut npz);
    let energy = match npz.i64s("energy")[..] {
        [0] => ArapEnergy::SpokesAndRims,
        [1] => ArapEnergy::Spokes,
        ref e => panic!("{name}: energy {e:?}"),
    };
    let iters = npz.i64s("iters")[0] as usize;
    let handles: Vec<VertexId> = npz
        .i64s("b")
        .iter()
        .map(|&v| VertexId::from_idx(v as usize))
        .collect();
    let n = mesh.n_vertices();
    Problem {
        energy,
        iters,
        targets: points(&mut npz, "bc", handles.len()),
        u_ref: points(&mut npz, "U_ref", n),
        u_igl: points(&mut npz, "U_igl", n),
        u_ref_prev: points(&mut npz, "U_ref_prev", n),
        u_igl_prev: points(&mut npz, "U_igl_prev", n),
        handles,
        mesh,
    }
}

fn max_dist(a: &[Vec3], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

fn plain(iters: usize) -> SolveOptions {
    SolveOptions {
        max_iterations: iters,
        tolerance: 0.0,
        acceleration: Acceleration::None,
    }
}

/// Checks `error <= tol`, collecting a failure message.
fn check(failures: &mut Vec<String>, name: &str, what: &str, error: f64, tol: f64) {
    if error.is_nan() || error > tol {
        failures.push(format!("{name}: {what} {error:e} > {tol:e}"));
    }
}

#[test]
fn arap_matches_reference_and_libigl() {
    let mut failures = Vec::new();
    for (name, rel, ref_tol, igl_tol) in PROBLEMS {
        let p = problem(name, rel);
        let diag = bounding_box(&p.mesh).diagonal();
        let mut arap = Arap::new(&p.mesh, p.energy, &p.handles, &[]).unwrap();

        let mut x = rest_positions(&p.mesh);
        let report = arap.solve(&p.targets, &mut x, &plain(p.iters)).unwrap();
        assert_eq!(report.iterations, p.iters, "{name}");
        let e_ref = max_dist(&x, &p.u_ref) / diag;
        let e_igl = max_dist(&x, &p.u_igl) / diag;

        // One iteration from each oracle's iterate `iters - 1` against its next iterate.
        let mut y = p.u_ref_prev.clone();
        arap.solve(&p.targets, &mut y, &plain(1)).unwrap();
        let step_ref = max_dist(&y, &p.u_ref) / diag;
        let mut y = p.u_igl_prev.clone();
        arap.solve(&p.targets, &mut y, &plain(1)).unwrap();
        let step_igl = max_dist(&y, &p.u_igl) / diag;

        eprintln!(
            "{name}: {} vertices, {} handles, {:?}, {} iterations: max|x - U_ref|/diag {e_ref:.3e}, \
             max|x - U_igl|/diag {e_igl:.3e}; one iteration: ref {step_ref:.3e}, igl {step_igl:.3e}",
            p.mesh.n_vertices(),
            p.handles.len(),
            p.energy,
            p.iters
        );
        check(
            &mut failures,
            name,
            "whole run vs reference",
            e_ref,
            ref_tol,
        );
        check(&mut failures, name, "whole run vs libigl", e_igl, igl_tol);
        check(
            &mut failures,
            name,
            "one iteration vs reference",
            step_ref,
            REF_TOL,
        );
        check(
            &mut failures,
            name,
            "one iteration vs libigl",
            step_igl,
            IGL_TOL,
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Anderson acceleration (window 5) reaches the energy of 200 plain iterations in fewer iterations.
#[test]
fn anderson_reaches_plain_energy_sooner() {
    let p = problem("cactus_sr", "data/cgal_arap/cactus.off");
    let mut arap = Arap::new(&p.mesh, p.energy, &p.handles, &[]).unwrap();
    let mut x = rest_positions(&p.mesh);
    let plain_report = arap.solve(&p.targets, &mut x, &plain(200)).unwrap();
    let mut x = rest_positions(&p.mesh);
    let options = SolveOptions {
        acceleration: Acceleration::Anderson { window: 5 },
        ..plain(200)
    };
    let aa_report = arap.solve(&p.targets, &mut x, &options).unwrap();
    assert_eq!(plain_report.energies.len(), 201);
    assert_eq!(aa_report.energies.len(), 201);
    let goal = plain_report.final_energy();
    let reached = aa_report.energies.iter().position(|&e| e <= goal);
    eprintln!(
        "cactus_sr: plain energy {:.12e} -> {goal:.12e} after 200 iterations; Anderson(5) final \
         {:.12e}, reaches the plain final energy at iteration {reached:?}, {} rejections",
        plain_report.energies[0],
        aa_report.final_energy(),
        aa_report.rejections
    );
    let k = reached.expect("Anderson never reaches the plain run's final energy");
    assert!(k < 200, "Anderson needs {k} iterations");
}
