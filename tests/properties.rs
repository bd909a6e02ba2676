//! Property tests on random meshes: jittered grids (random point sets triangulated on a regular
//! connectivity, with random heights), their subdivisions and perturbations, and near-degenerate
//! triangles. The invariants: Laplacian rows sum to zero (relative to the row's magnitude), masses
//! are positive and add up to the area, the n-gon triangulation follows its documented rule, and
//! ARAP keeps the rest pose and follows rigid motions of its handles exactly.

use darts::math::Vec3;
use darts::mesh::geometry::face_areas;
use darts::mesh::subdivide::upsample;
use darts::mesh::triangulate_polygon;
use darts::mesh::vertex_masses;
use darts::mesh::{
    build, cotan_laplacian, BuildOptions, FaceId, MassKind, Polygons, TriMesh, VertexId,
};
use proptest::prelude::*;

/// An `n x m` grid of points jittered in the plane by up to `jitter` of a cell and lifted by random
/// heights, split into triangles along alternating diagonals.
fn grid(n: usize, m: usize, jitter: &[(f64, f64, f64)], scale: f64) -> Option<TriMesh> {
    let mut positions = Vec::with_capacity(n * m);
    for i in 0..n {
        for j in 0..m {
            let (dx, dy, z) = jitter[(i * m + j) % jitter.len()];
            positions.push(Vec3::new(i as f64 + dx, j as f64 + dy, z) * scale);
        }
    }
    let mut faces = Polygons::new();
    let id = |i: usize, j: usize| (i * m + j) as u32;
    for i in 0..n - 1 {
        for j in 0..m - 1 {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                faces.push(&[a, b, c]);
                faces.push(&[a, c, d]);
            } else {
                faces.push(&[a, b, d]);
                faces.push(&[b, c, d]);
            }
        }
    }
    build(positions, &faces, BuildOptions::default())
        .ok()
        .map(|b| b.mesh)
}

fn check_invariants(mesh: &TriMesh) -> Result<(), TestCaseError> {
    let l = cotan_laplacian(mesh);
    let n = mesh.n_vertices();
    let (mut sum, mut mag) = (vec![0.0; n], vec![0.0f64; n]);
    for (i, _, v) in darts::linalg::triplets(&l) {
        prop_assert!(v.is_finite(), "non-finite Laplacian entry {v}");
        sum[i] += v;
        mag[i] += v.abs();
    }
    for i in 0..n {
        prop_assert!(
            sum[i].abs() <= 1e-12 * mag[i].max(f64::MIN_POSITIVE),
            "row {i}: sum {} of |{}|",
            sum[i],
            mag[i]
        );
    }
    let area: f64 = face_areas(mesh).as_slice().iter().sum();
    for kind in [MassKind::Voronoi, MassKind::Barycentric] {
        let m = vertex_masses(mesh, kind);
        prop_assert!(
            m.as_slice().iter().all(|&x| x.is_finite() && x > 0.0),
            "{kind:?}: a mass is not positive"
        );
        let total: f64 = m.as_slice().iter().sum();
        prop_assert!(
            (total - area).abs() <= 1e-10 * area,
            "{kind:?}: total mass {total} vs area {area}"
        );
    }
    Ok(())
}

fn jitter(amount: f64) -> impl Strategy<Value = Vec<(f64, f64, f64)>> {
    prop::collection::vec((-amount..amount, -amount..amount, -1.0..1.0f64), 1..64)
}

/// An `n x m` triangular lattice (rows half a cell apart, nearly equilateral triangles) jittered by
/// up to `jitter` of a cell in the plane and in height: every angle stays acute for small jitter.
fn lattice(n: usize, m: usize, jitter: &[(f64, f64, f64)], scale: f64) -> Option<TriMesh> {
    let h = 3f64.sqrt() / 2.0;
    let mut positions = Vec::with_capacity(n * m);
    for j in 0..m {
        for i in 0..n {
            let (dx, dy, dz) = jitter[(j * n + i) % jitter.len()];
            let x = i as f64 + 0.5 * (j % 2) as f64;
            positions.push(Vec3::new(x + dx, j as f64 * h + dy, dz) * scale);
        }
    }
    let id = |i: usize, j: usize| (j * n + i) as u32;
    let mut faces = Polygons::new();
    for j in 0..m - 1 {
        for i in 0..n - 1 {
            if j % 2 == 0 {
                faces.push(&[id(i, j), id(i + 1, j), id(i, j + 1)]);
                faces.push(&[id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                faces.push(&[id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                faces.push(&[id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            }
        }
    }
    build(positions, &faces, BuildOptions::default())
        .ok()
        .map(|b| b.mesh)
}

/// ARAP on `mesh` with its four extreme vertices (smallest and largest x + y, x - y) as handles:
/// at rest it stays at rest with zero energy, from the rigidly moved mesh it stays there, and from
/// rest with the handles moved rigidly it reaches the rigid motion. On meshes without obtuse
/// angles only: a negative cotangent weight makes the energy indefinite, so that even the rest pose
/// is not its minimum (libigl's ARAP moves it too).
fn check_arap(mesh: &TriMesh, axis: Vec3, angle: f64, shift: Vec3) -> Result<(), TestCaseError> {
    use darts::arap::{Acceleration, Arap, ArapEnergy, SolveOptions};
    let p = mesh.positions.as_slice();
    let pick = |f: &dyn Fn(&Vec3) -> f64, largest: bool| {
        let order = |a: &usize, b: &usize| f(&p[*a]).total_cmp(&f(&p[*b]));
        let it = 0..p.len();
        if largest {
            it.max_by(order)
        } else {
            it.min_by(order)
        }
        .unwrap_or(0)
    };
    let mut handles: Vec<usize> = vec![
        pick(&|q| q.x + q.y, false),
        pick(&|q| q.x + q.y, true),
        pick(&|q| q.x - q.y, false),
        pick(&|q| q.x - q.y, true),
    ];
    handles.sort_unstable();
    handles.dedup();
    let ids: Vec<VertexId> = handles.iter().map(|&h| VertexId(h as u32)).collect();
    if !no_obtuse_angle(mesh) {
        return Ok(());
    }
    let diag = darts::mesh::geometry::bounding_box(mesh).diagonal();
    let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    let moved = |q: &Vec3| rot * q + shift * diag;
    for energy in [ArapEnergy::SpokesAndRims, ArapEnergy::Spokes] {
        let Ok(mut arap) = Arap::with_handles(mesh, energy, &ids) else {
            return Ok(()); // a component without a handle: refused with a named error
        };
        let options = |max_iterations, acceleration| SolveOptions {
            max_iterations,
            tolerance: 0.0,
            acceleration,
        };
        let rest_targets: Vec<Vec3> = handles.iter().map(|&h| p[h]).collect();
        let mut x = p.to_vec();
        let r = arap
            .solve(&rest_targets, &mut x, &options(5, Acceleration::None))
            .unwrap();
        let off = max_distance(&x, p);
        prop_assert!(
            off <= 1e-9 * diag,
            "{energy:?}: the rest pose moved by {off} (diag {diag})"
        );
        // The energy is a difference of terms of size |e|^2: zero up to their round-off.
        prop_assert!(r.final_energy().abs() <= 1e-12 * diag * diag * p.len() as f64);
        let want: Vec<Vec3> = p.iter().map(moved).collect();
        let targets: Vec<Vec3> = handles.iter().map(|&h| want[h]).collect();
        let mut x = want.clone();
        arap.solve(&targets, &mut x, &options(5, Acceleration::None))
            .unwrap();
        let off = max_distance(&x, &want);
        prop_assert!(
            off <= 1e-9 * diag,
            "{energy:?}: the rigid motion moved by {off}"
        );
        let mut x = p.to_vec();
        let acceleration = Acceleration::Anderson { window: 5 };
        arap.solve(&targets, &mut x, &options(400, acceleration))
            .unwrap();
        let off = max_distance(&x, &want);
        prop_assert!(
            off <= 1e-6 * diag,
            "{energy:?}: {off} from the rigid motion (diag {diag})"
        );
    }
    Ok(())
}

/// The largest distance between corresponding points.
fn max_distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

/// Whether every angle of every triangle is at most a right angle (every cotangent >= 0).
fn no_obtuse_angle(mesh: &TriMesh) -> bool {
    let p = mesh.positions.as_slice();
    mesh.connectivity.triangles().iter().all(|t| {
        (0..3).all(|k| {
            let (a, b, c) = (
                p[t[k].idx()],
                p[t[(k + 1) % 3].idx()],
                p[t[(k + 2) % 3].idx()],
            );
            (b - a).dot(&(c - a)) >= 0.0
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn arap_keeps_the_rest_pose_and_follows_rigid_motions(
        n in 3usize..9, m in 3usize..9,
        j in prop::collection::vec((-0.08..0.08f64, -0.08..0.08f64, -0.15..0.15f64), 1..64),
        e in -40i32..40,
        axis in (-1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64), angle in -1.2..1.2f64,
        shift in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
    ) {
        let mesh = lattice(n, m, &j, 2f64.powi(e));
        prop_assume!(mesh.as_ref().is_some_and(no_obtuse_angle));
        if let Some(mesh) = mesh {
            check_arap(&mesh, Vec3::new(axis.0, axis.1, axis.2), angle, Vec3::new(shift.0, shift.1, shift.2))?;
        }
    }

    #[test]
    fn random_grids_keep_the_invariants(n in 2usize..12, m in 2usize..12, j in jitter(0.3), e in -60i32..60) {
        // Scales from 2^-60 to 2^60: the invariants are scale-free.
        if let Some(mesh) = grid(n, m, &j, 2f64.powi(e)) {
            check_invariants(&mesh)?;
        }
    }

    #[test]
    fn subdivided_and_perturbed_grids_keep_the_invariants(n in 2usize..6, m in 2usize..6, j in jitter(0.3), levels in 1usize..3, push in prop::collection::vec(-0.05..0.05f64, 1..32)) {
        let Some(mesh) = grid(n, m, &j, 1.0) else { return Ok(()) };
        let fine = upsample(&mesh, levels).unwrap();
        check_invariants(&fine)?;
        let mut moved = fine.clone();
        for (k, p) in moved.positions.as_mut_slice().iter_mut().enumerate() {
            p.z += push[k % push.len()];
        }
        check_invariants(&moved)?;
    }

    #[test]
    fn near_degenerate_triangles_keep_the_invariants(eps in 1e-9..1e-3f64, x in -3.0..3.0f64) {
        // A fan of triangles around a vertex pushed almost onto an edge.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.5 + x * 0.1, eps, 0.0),
        ];
        let faces = Polygons::from_triangles(&[[0, 4, 3], [4, 1, 2], [4, 2, 3], [0, 1, 4]]);
        if let Ok(b) = build(positions, &faces, BuildOptions::default()) {
            check_invariants(&b.mesh)?;
        }
    }

    #[test]
    fn ngon_triangulation_follows_the_shortest_diagonal_rule(pts in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 5..40)) {
        let positions: Vec<Vec3> = pts.iter().map(|&(x, y)| Vec3::new(x, y, 0.0)).collect();
        let face: Vec<u32> = (0..positions.len() as u32).collect();
        let (mut got, mut src) = (Vec::new(), Vec::new());
        triangulate_polygon(&face, FaceId(0), &positions, &mut got, &mut src);
        prop_assert_eq!(got, reference_clipping(&face, &positions));
    }
}

/// The rule as documented, by brute force: cut the corner with the shortest closing diagonal
/// (ties to the lowest position), O(n^2).
fn reference_clipping(face: &[u32], positions: &[Vec3]) -> Vec<[VertexId; 3]> {
    let mut ring = face.to_vec();
    let mut out = Vec::new();
    while ring.len() > 3 {
        let n = ring.len();
        let len = |i: usize| {
            (positions[ring[(i + n - 1) % n] as usize] - positions[ring[(i + 1) % n] as usize])
                .norm_squared()
        };
        let best = (0..n).fold(0, |b, i| if len(i) < len(b) { i } else { b });
        out.push([ring[(best + n - 1) % n], ring[best], ring[(best + 1) % n]].map(VertexId));
        ring.remove(best);
    }
    out.push([ring[0], ring[1], ring[2]].map(VertexId));
    out
}

/// A polygon given by its k-th corner.
type Shape = Box<dyn Fn(usize) -> Vec3>;

/// Times the triangulation of million-corner polygons (convex, star, comb). Run with
/// `cargo test --release --test properties -- --ignored --nocapture`.
#[test]
#[ignore = "timing, run by hand"]
fn million_corner_polygons_triangulate_fast() {
    let n = 1_000_000usize;
    let shapes: [(&str, Shape); 3] = [
        (
            "convex",
            Box::new(move |k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                Vec3::new(t.cos(), t.sin(), 0.0)
            }),
        ),
        (
            "star",
            Box::new(move |k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                let r = if k % 2 == 0 { 1.0 } else { 0.5 };
                Vec3::new(r * t.cos(), r * t.sin(), 0.0)
            }),
        ),
        (
            "comb",
            Box::new(move |k| {
                // Teeth along x on the way out, a straight spine on the way back.
                let half = n / 2;
                if k < half {
                    Vec3::new(
                        (k / 2) as f64,
                        if (k / 2) % 2 == 0 { 0.0 } else { 10.0 } + (k % 2) as f64 * 0.0,
                        0.0,
                    ) + Vec3::new((k % 2) as f64 * 0.5, 0.0, 0.0)
                } else {
                    Vec3::new(
                        (n - 1 - k) as f64 * (half as f64 / (n - half) as f64) / 2.0,
                        -5.0,
                        0.0,
                    )
                }
            }),
        ),
    ];
    for (name, f) in shapes {
        let positions: Vec<Vec3> = (0..n).map(&f).collect();
        let face: Vec<u32> = (0..n as u32).collect();
        let (mut out, mut src) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (t, cpu) = (std::time::Instant::now(), thread_cpu_seconds());
        triangulate_polygon(&face, FaceId(0), &positions, &mut out, &mut src);
        println!(
            "{name}: {n} corners -> {} triangles in {:.3} s wall, {:.3} s CPU",
            out.len(),
            t.elapsed().as_secs_f64(),
            thread_cpu_seconds() - cpu
        );
        assert_eq!(out.len(), n - 2);
    }
}

/// CPU time of the calling thread (the machine may be shared: wall time overstates the cost).
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
