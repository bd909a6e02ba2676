//! Closest points, signed distances and winding numbers of `darts::query`, against brute force
//! and analytic shapes.

mod common;

use std::time::Instant;

use darts::math::Vec3;
use darts::mesh::geometry::{bounding_box, vertex_normals, NormalWeighting};
use darts::mesh::{TriMesh, VertexId};
use darts::query::{QueryError, SignMethod, SurfaceQuery};

use darts::rng::SplitMix64;

/// A point uniform in the box `[min, max]`.
fn in_box(rng: &mut SplitMix64, min: Vec3, max: Vec3) -> Vec3 {
    Vec3::new(
        rng.range(min.x, max.x),
        rng.range(min.y, max.y),
        rng.range(min.z, max.z),
    )
}

fn body() -> TriMesh {
    common::load("data/makehuman/body_apose.obj")
}

/// The cube [-1, 1]^3, faces counter-clockwise seen from outside.
fn cube() -> TriMesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1], // z = -1
        [4, 5, 7, 6], // z = +1
        [0, 1, 5, 4], // y = -1
        [2, 6, 7, 3], // y = +1
        [0, 4, 6, 2], // x = -1
        [1, 3, 7, 5], // x = +1
    ];
    let tris: Vec<[u32; 3]> = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    let mesh = TriMesh::from_triangles(p, &tris).expect("the cube is a valid mesh");
    assert!(signed_volume(&mesh) > 0.0, "cube faces must point outward");
    mesh
}

/// A latitude-longitude unit sphere, faces counter-clockwise seen from outside.
fn sphere(n_lat: u32, n_lon: u32) -> TriMesh {
    let mut p = vec![Vec3::new(0.0, 0.0, 1.0)];
    for i in 1..n_lat {
        let theta = std::f64::consts::PI * i as f64 / n_lat as f64;
        for j in 0..n_lon {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / n_lon as f64;
            p.push(Vec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    p.push(Vec3::new(0.0, 0.0, -1.0));
    let south = p.len() as u32 - 1;
    let ring = |i: u32, j: u32| 1 + (i - 1) * n_lon + j % n_lon;
    let mut t = Vec::new();
    for j in 0..n_lon {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)]);
    }
    for i in 1..n_lat - 1 {
        for j in 0..n_lon {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            t.push([a, c, d]);
            t.push([a, d, b]);
        }
    }
    let mesh = TriMesh::from_triangles(p, &t).expect("the sphere is a valid mesh");
    assert!(
        signed_volume(&mesh) > 0.0,
        "sphere faces must point outward"
    );
    mesh
}

fn signed_volume(mesh: &TriMesh) -> f64 {
    mesh.connectivity
        .faces()
        .map(|f| {
            let [a, b, c] = mesh.face_points(f);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

/// Closest point of triangle `abc` to `p` (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

fn brute_force_distance(mesh: &TriMesh, p: Vec3) -> f64 {
    mesh.connectivity
        .faces()
        .map(|f| {
            let [a, b, c] = mesh.face_points(f);
            (p - closest_on_triangle(p, a, b, c)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Random points in the bounding box grown by `grow` of its diagonal on every side.
fn points_around(mesh: &TriMesh, n: usize, grow: f64, rng: &mut SplitMix64) -> Vec<Vec3> {
    let bb = bounding_box(mesh);
    let pad = Vec3::repeat(grow * bb.diagonal());
    (0..n)
        .map(|_| in_box(rng, bb.min - pad, bb.max + pad))
        .collect()
}

fn check_closest_against_brute_force(mesh: &TriMesh, n: usize, seed: u64) {
    let q = SurfaceQuery::new(mesh).unwrap();
    let mut rng = SplitMix64::new(seed);
    let ps = points_around(mesh, n, 0.2, &mut rng);
    let scale = bounding_box(mesh).diagonal();
    let found = q.closest_points(&ps).unwrap();
    for (p, c) in ps.iter().zip(&found) {
        let expected = brute_force_distance(mesh, *p);
        assert!(
            (c.distance - expected).abs() <= 1e-10 * scale,
            "{p:?}: distance {} vs brute force {expected}",
            c.distance
        );
        assert!(((p - c.position).norm() - c.distance).abs() <= 1e-12 * scale);
        let sum: f64 = c.point.bary.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "barycentrics sum to {sum}");
        assert!(c.point.bary.iter().all(|&b| (0.0..=1.0).contains(&b)));
        assert!(
            (c.point.position(mesh) - c.position).norm() <= 1e-10 * scale,
            "the SurfacePoint (face {}, {:?}) is not at the closest position",
            c.point.face,
            c.point.bary
        );
        assert_eq!(
            q.closest_point(*p).unwrap(),
            *c,
            "batch and single queries agree"
        );
    }
}

#[test]
fn closest_points_match_brute_force_on_body() {
    check_closest_against_brute_force(&body(), 300, 1);
}

#[test]
fn closest_points_match_brute_force_on_sphere_and_cube() {
    check_closest_against_brute_force(&sphere(12, 24), 2000, 2);
    check_closest_against_brute_force(&cube(), 2000, 3);
}

#[test]
fn points_on_the_surface_have_zero_distance() {
    let mesh = body();
    let q = SurfaceQuery::new(&mesh).unwrap();
    for f in mesh.connectivity.faces().step_by(97) {
        let [a, b, c] = mesh.face_points(f);
        let p = (a + b * 2.0 + c * 3.0) / 6.0;
        let s = q.signed_distance(p).unwrap();
        assert!(s.closest.distance < 1e-12, "{}", s.closest.distance);
        assert!((s.normal.norm() - 1.0).abs() < 1e-12);
    }
}

/// Signed distance of the box [-1, 1]^3.
fn box_sdf(p: Vec3) -> f64 {
    let q = p.abs() - Vec3::repeat(1.0);
    q.map(|x| x.max(0.0)).norm() + q.max().min(0.0)
}

#[test]
fn cube_signed_distance_is_exact() {
    let mesh = cube();
    let q = SurfaceQuery::new(&mesh).unwrap();
    let mut rng = SplitMix64::new(4);
    let ps: Vec<Vec3> = (0..5000)
        .map(|_| in_box(&mut rng, Vec3::repeat(-2.0), Vec3::repeat(2.0)))
        .collect();
    for (p, s) in ps.iter().zip(q.signed_distances(&ps).unwrap()) {
        assert!(
            (s.signed_distance - box_sdf(*p)).abs() < 1e-12,
            "{p:?}: {} vs {}",
            s.signed_distance,
            box_sdf(*p)
        );
        assert!((s.normal.norm() - 1.0).abs() < 1e-12);
    }
    // Points right next to the cube's edges and corners, where the sign comes from the edge and
    // vertex pseudonormals.
    for p in [
        Vec3::new(1.0 + 1e-9, 1.0 + 1e-9, 0.3),
        Vec3::new(1.0 - 1e-9, 1.0 - 1e-9, 0.3),
        Vec3::new(1.0 + 1e-9, 1.0 + 1e-9, 1.0 + 1e-9),
        Vec3::new(1.0 - 1e-9, 1.0 - 1e-9, 1.0 - 1e-9),
        Vec3::new(-1.0 - 1e-7, 0.2, -1.0 + 1e-9),
    ] {
        let s = q.signed_distance(p).unwrap();
        assert_eq!(s.signed_distance.signum(), box_sdf(p).signum(), "{p:?}");
    }
}

#[test]
fn sphere_sign_and_value() {
    let mesh = sphere(24, 48);
    let q = SurfaceQuery::new(&mesh).unwrap();
    let mut rng = SplitMix64::new(5);
    let ps: Vec<Vec3> = (0..5000)
        .map(|_| in_box(&mut rng, Vec3::repeat(-2.0), Vec3::repeat(2.0)))
        .collect();
    // The chord error of this polygonization is below 1 - cos(pi / 24) < 0.01.
    for (p, s) in ps.iter().zip(q.signed_distances(&ps).unwrap()) {
        let analytic = p.norm() - 1.0;
        assert!((s.signed_distance - analytic).abs() < 0.01, "{p:?}");
        if analytic.abs() > 0.01 {
            assert_eq!(s.signed_distance.signum(), analytic.signum(), "{p:?}");
            let w = q.winding_number(*p).unwrap();
            let expected = if analytic < 0.0 { 1.0 } else { 0.0 };
            assert!((w - expected).abs() < 1e-9, "{p:?}: winding number {w}");
        }
    }
}

#[test]
fn body_sign_along_vertex_normals() {
    let mesh = body();
    let q = SurfaceQuery::new(&mesh).unwrap();
    let normals = vertex_normals(&mesh, NormalWeighting::Angle);
    let mut rng = SplitMix64::new(6);
    let step = 0.05; // decimetres
    let (mut checked, mut tried) = (0, 0);
    for _ in 0..1000 {
        let v = VertexId((rng.next_u64() % mesh.n_vertices() as u64) as u32);
        for side in [-1.0, 1.0] {
            let p = mesh.position(v) + normals[v] * (side * step);
            tried += 1;
            let s = q.signed_distance(p).unwrap();
            // Only points whose nearest surface is still about `step` away are unambiguous (thin
            // parts such as ears and fingers may put another sheet closer).
            if (s.closest.distance - step).abs() > 0.2 * step {
                continue;
            }
            checked += 1;
            assert_eq!(
                s.signed_distance.signum(),
                side,
                "vertex {v}, side {side}: signed distance {}",
                s.signed_distance
            );
            if checked % 20 == 0 {
                let w = q.winding_number(p).unwrap();
                let inside = w > 0.5;
                assert_eq!(
                    inside,
                    side < 0.0,
                    "vertex {v}, side {side}: winding number {w}"
                );
                let by_winding = q
                    .signed_distance_with(p, SignMethod::WindingNumber)
                    .unwrap();
                assert_eq!(by_winding.signed_distance, s.signed_distance);
            }
        }
    }
    assert!(
        checked * 10 >= tried * 8,
        "only {checked} of {tried} points were unambiguous"
    );
}

#[test]
fn gradient_matches_finite_differences() {
    let mesh = body();
    let q = SurfaceQuery::new(&mesh).unwrap();
    let mut rng = SplitMix64::new(7);
    let ps = points_around(&mesh, 400, 0.05, &mut rng);
    let h = 1e-6;
    let sd = |p: Vec3| q.signed_distance(p).unwrap().signed_distance;
    let mut checked = 0;
    for p in ps {
        let s = q.signed_distance(p).unwrap();
        let fd = Vec3::from_fn(|k, _| {
            let e = Vec3::ith(k, h);
            (sd(p + e) - sd(p - e)) / (2.0 * h)
        });
        // The distance is smooth, with a unit gradient, away from the medial axis (where the
        // closest point jumps) and from the surface; skip points near either.
        let near_medial_axis = (fd.norm() - 1.0).abs() > 1e-4;
        if near_medial_axis || s.closest.distance < 1e-3 {
            continue;
        }
        checked += 1;
        assert!(
            (fd - s.normal).norm() < 1e-5,
            "{p:?}: gradient {:?} vs finite differences {fd:?}",
            s.normal
        );
    }
    assert!(
        checked >= 300,
        "only {checked} points away from the medial axis"
    );
}

#[test]
fn non_finite_points_are_refused() {
    let q = SurfaceQuery::new(&cube()).unwrap();
    let bad = Vec3::new(0.0, f64::NAN, 0.0);
    assert!(matches!(
        q.closest_point(bad),
        Err(QueryError::NonFinitePoint { index: 0, .. })
    ));
    assert!(q
        .signed_distance(Vec3::new(f64::INFINITY, 0.0, 0.0))
        .is_err());
    assert!(q.winding_number(bad).is_err());
    let batch = [Vec3::zeros(), Vec3::x(), bad];
    assert!(matches!(
        q.closest_points(&batch),
        Err(QueryError::NonFinitePoint { index: 2, .. })
    ));
    assert!(matches!(
        q.signed_distances(&batch),
        Err(QueryError::NonFinitePoint { index: 2, .. })
    ));
    let as_crate_error: darts::Error = q.closest_point(bad).unwrap_err().into();
    assert!(as_crate_error.to_string().contains("not finite"));
}

#[test]
#[ignore = "reason: prints a timing, asserts nothing; run with --ignored"]
fn throughput_on_body() {
    let mesh = body();
    let t = Instant::now();
    let q = SurfaceQuery::new(&mesh).unwrap();
    let build = t.elapsed();
    let mut rng = SplitMix64::new(8);
    let ps = points_around(&mesh, 100_000, 0.05, &mut rng);
    let t = Instant::now();
    let closest = q.closest_points(&ps).unwrap();
    let closest_time = t.elapsed();
    let t = Instant::now();
    let signed = q.signed_distances(&ps).unwrap();
    let signed_time = t.elapsed();
    let t = Instant::now();
    for p in &ps[..10_000] {
        q.closest_point(*p).unwrap();
    }
    let serial_time = t.elapsed();
    assert_eq!(closest.len(), signed.len());
    println!(
        "body ({} faces): build {:.1} ms; 100k closest points {:.1} ms ({:.2} M/s, {} threads); \
         100k signed distances {:.1} ms; serial {:.2} us/query",
        mesh.n_faces(),
        build.as_secs_f64() * 1e3,
        closest_time.as_secs_f64() * 1e3,
        0.1 / closest_time.as_secs_f64(),
        rayon::current_num_threads(),
        signed_time.as_secs_f64() * 1e3,
        serial_time.as_secs_f64() * 1e6 / 10_000.0,
    );
}

#[test]
fn rays_hit_the_first_surface_at_the_right_distance_or_miss() {
    let q = SurfaceQuery::new(&cube()).unwrap();
    // From x = -5 toward +x: the face x = -1 at t = 4 (then x = +1, which is behind it).
    let hit = q
        .cast_ray(Vec3::new(-5.0, 0.3, -0.2), Vec3::x(), 100.0)
        .unwrap()
        .expect("the ray crosses the cube");
    assert!((hit.t - 4.0).abs() < 1e-12, "t = {}", hit.t);
    assert!((hit.point - Vec3::new(-1.0, 0.3, -0.2)).norm() < 1e-12);
    let face = hit.face.expect("a face is hit");
    let normal = (cube().face_points(face)[1] - cube().face_points(face)[0])
        .cross(&(cube().face_points(face)[2] - cube().face_points(face)[0]));
    assert!(normal.x < 0.0 && normal.y.abs() < 1e-12 && normal.z.abs() < 1e-12);
    // A non-unit direction scales t; from inside, the first face out is hit.
    let half = q
        .cast_ray(Vec3::new(-5.0, 0.3, -0.2), 2.0 * Vec3::x(), 100.0)
        .unwrap()
        .unwrap();
    assert!((half.t - 2.0).abs() < 1e-12);
    let inside = q
        .cast_ray(Vec3::zeros(), Vec3::y(), 100.0)
        .unwrap()
        .unwrap();
    assert!((inside.t - 1.0).abs() < 1e-12);
    // Misses: past the cube, too short, pointing away.
    assert!(q
        .cast_ray(Vec3::new(-5.0, 2.0, 0.0), Vec3::x(), 100.0)
        .unwrap()
        .is_none());
    assert!(q
        .cast_ray(Vec3::new(-5.0, 0.0, 0.0), Vec3::x(), 3.9)
        .unwrap()
        .is_none());
    assert!(q
        .cast_ray(Vec3::new(-5.0, 0.0, 0.0), -Vec3::x(), 100.0)
        .unwrap()
        .is_none());
    // Bad rays.
    assert_eq!(
        q.cast_ray(Vec3::zeros(), Vec3::zeros(), 1.0),
        Err(QueryError::ZeroDirection)
    );
    assert!(matches!(
        q.cast_ray(Vec3::new(f64::NAN, 0.0, 0.0), Vec3::x(), 1.0),
        Err(QueryError::NonFinitePoint { index: 0, .. })
    ));
    assert!(matches!(
        q.cast_ray(Vec3::zeros(), Vec3::new(0.0, f64::INFINITY, 0.0), 1.0),
        Err(QueryError::NonFinitePoint { index: 1, .. })
    ));
}

#[test]
fn a_refitted_query_answers_as_a_new_one_for_the_moved_mesh() {
    let b = body();
    let mut rng = SplitMix64::new(5);
    // A smooth, large deformation: a twist about Y and a bulge.
    let moved: Vec<Vec3> = b
        .positions
        .as_slice()
        .iter()
        .map(|p| {
            let a = 0.08 * p.y;
            let (s, c) = a.sin_cos();
            Vec3::new(c * p.x - s * p.z, p.y * 1.05, s * p.x + c * p.z) * (1.0 + 0.02 * p.y.sin())
        })
        .collect();
    let posed = b.with_positions(moved).expect("pose");
    let mut refitted = SurfaceQuery::new(&b).expect("query");
    refitted.refit(&posed).expect("same counts");
    let fresh = SurfaceQuery::new(&posed).expect("query");
    let points = points_around(&posed, 4000, 0.3, &mut rng);
    let a = refitted.signed_distances(&points).expect("refitted");
    let f = fresh.signed_distances(&points).expect("fresh");
    for (i, (x, y)) in a.iter().zip(&f).enumerate() {
        assert!(
            (x.signed_distance - y.signed_distance).abs() < 1e-12,
            "point {i}: {} vs {}",
            x.signed_distance,
            y.signed_distance
        );
        assert!(
            (x.normal - y.normal).norm() < 1e-9,
            "point {i}: normals differ"
        );
    }
    // Near the surface too, and with hints (the faces nearest in the rest pose).
    let normals = vertex_normals(&posed, NormalWeighting::Area);
    let near: Vec<Vec3> = posed
        .positions
        .as_slice()
        .iter()
        .zip(normals.as_slice())
        .enumerate()
        .map(|(i, (p, n))| p + n * (0.01 * ((i % 7) as f64 - 3.0)))
        .collect();
    let hints: Vec<_> = SurfaceQuery::new(&b)
        .expect("query")
        .closest_points(&near)
        .expect("rest")
        .iter()
        .map(|c| Some(c.point.face))
        .collect();
    let a = refitted
        .signed_distances_hinted(&near, &hints)
        .expect("refitted");
    let f = fresh.signed_distances(&near).expect("fresh");
    for (i, (x, y)) in a.iter().zip(&f).enumerate() {
        assert!(
            (x.signed_distance - y.signed_distance).abs() < 1e-12,
            "near point {i}: {} vs {}",
            x.signed_distance,
            y.signed_distance
        );
    }
    let e = refitted.refit(&cube()).expect_err("other counts");
    assert!(matches!(e, QueryError::RefitMismatch { .. }), "{e}");
}
