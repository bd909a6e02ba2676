//! The cloth simulator, specified: free fall, rest, static equilibrium against an independent
//! Newton solve, energy decrease within a step, contact with a body, determinism.

use darts::math::Vec3;
use darts::mesh::{TriMesh, VertexId};
use darts::sim::{Cloth, ClothSpec, CollisionBody, Material, SimOptions};
use nalgebra::{DMatrix, DVector, Matrix3x2};

/// A square sheet of `n x n` vertices and side `size` (body units) in the XZ plane at height `y`.
fn sheet(n: usize, size: f64, y: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (u, v) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64);
            p.push(Vec3::new((u - 0.5) * size, y, (v - 0.5) * size));
        }
    }
    let mut t = Vec::new();
    let id = |i: usize, j: usize| (i * n + j) as u32;
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            // Counter-clockwise seen from +Y.
            t.push([id(i, j), id(i, j + 1), id(i + 1, j)]);
            t.push([id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]);
        }
    }
    (p, t)
}

#[test]
fn a_free_cloth_falls_as_implicit_euler_integrates_gravity() {
    let (rest, tris) = sheet(6, 3.0, 10.0);
    let options = SimOptions::default();
    let frame_time = 1.0 / 24.0;
    let mut cloth = Cloth::new(
        ClothSpec {
            rest: &rest,
            triangles: &tris,
            springs: &[],
            pinned: &[],
        },
        frame_time,
        &options,
    )
    .expect("cloth");
    let h = cloth.substep();
    let g = options.gravity.y / options.metres_per_unit;
    for frame in 1..=24 {
        let stats = cloth.step_frame(None, &[]).expect("step");
        assert!(!stats.energy_rose);
        let t = frame as f64 * frame_time;
        // Implicit Euler: after N steps of h, y = y0 + g h² N (N + 1) / 2 = y0 + g t (t + h) / 2,
        // within g h t / 2 of the exact g t² / 2.
        let expected = g * t * (t + h) / 2.0;
        for (p, r) in cloth.positions().iter().zip(&rest) {
            assert!(
                (p.y - r.y - expected).abs() < 1e-9,
                "frame {frame}: {} vs {expected}",
                p.y - r.y
            );
            assert!((p.x - r.x).abs() < 1e-9 && (p.z - r.z).abs() < 1e-9);
        }
        assert!((expected - g * t * t / 2.0).abs() <= (g * h * t / 2.0).abs() + 1e-12);
    }
}

#[test]
fn a_cloth_without_gravity_or_motion_stays_at_rest() {
    let (rest, tris) = sheet(8, 3.0, 0.0);
    let mut bent = rest.clone();
    // A curved rest shape: bending must be at rest there too.
    for p in &mut bent {
        p.y = 0.3 * (p.x * p.x + 0.5 * p.z * p.z);
    }
    let options = SimOptions {
        gravity: Vec3::zeros(),
        ..SimOptions::default()
    };
    let pinned = [VertexId(0)];
    let mut cloth = Cloth::new(
        ClothSpec {
            rest: &bent,
            triangles: &tris,
            springs: &[],
            pinned: &pinned,
        },
        0.04,
        &options,
    )
    .expect("cloth");
    cloth.set_positions(&bent).expect("positions");
    for _ in 0..10 {
        cloth.step_frame(None, &[bent[0]]).expect("step");
    }
    let drift = cloth
        .positions()
        .iter()
        .zip(&bent)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(drift < 1e-10, "drift {drift}");
}

/// The static energy of the sheet, computed independently of the simulator: strain by the SVD of
/// each deformation gradient, hinge bending, gravity; its gradient analytically.
struct Statics {
    rest: Vec<Vec3>,
    tris: Vec<[u32; 3]>,
    hinges: Vec<[usize; 4]>,
    mass: Vec<f64>,
    m: Material,
    gravity: Vec3,
}

impl Statics {
    fn new(rest_units: &[Vec3], tris: &[[u32; 3]], m: Material, gravity: Vec3, mpu: f64) -> Self {
        let rest: Vec<Vec3> = rest_units.iter().map(|p| p * mpu).collect();
        let mut mass = vec![0.0; rest.len()];
        for t in tris {
            let a = 0.5
                * (rest[t[1] as usize] - rest[t[0] as usize])
                    .cross(&(rest[t[2] as usize] - rest[t[0] as usize]))
                    .norm();
            for &v in t {
                mass[v as usize] += m.density * a / 3.0;
            }
        }
        let mut hinges = Vec::new();
        for (a, ta) in tris.iter().enumerate() {
            for tb in &tris[a + 1..] {
                let shared: Vec<u32> = ta.iter().copied().filter(|v| tb.contains(v)).collect();
                if shared.len() == 2 {
                    let k = *ta.iter().find(|v| !shared.contains(v)).expect("third");
                    let l = *tb.iter().find(|v| !shared.contains(v)).expect("third");
                    hinges.push([
                        shared[0] as usize,
                        shared[1] as usize,
                        k as usize,
                        l as usize,
                    ]);
                }
            }
        }
        Self {
            rest,
            tris: tris.to_vec(),
            hinges,
            mass,
            m,
            gravity,
        }
    }

    fn frame(&self, t: &[u32; 3]) -> (nalgebra::Matrix2<f64>, f64) {
        let p = t.map(|v| self.rest[v as usize]);
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let u = e1.normalize();
        let w = e1.cross(&e2).normalize().cross(&u);
        let d = nalgebra::Matrix2::new(e1.dot(&u), e2.dot(&u), e1.dot(&w), e2.dot(&w));
        (
            d.try_inverse().expect("rest triangle"),
            0.5 * e1.cross(&e2).norm(),
        )
    }

    /// Cotangent hinge stencil from the angles at the edge's ends, rest length of `K x`.
    fn stencil(&self, h: &[usize; 4]) -> ([f64; 4], f64, f64) {
        let p = h.map(|i| self.rest[i]);
        let cot = |o: Vec3, a: Vec3, b: Vec3| {
            let (u, v) = (a - o, b - o);
            u.dot(&v) / u.cross(&v).norm()
        };
        let (c0a, c1a) = (cot(p[0], p[1], p[2]), cot(p[1], p[0], p[2]));
        let (c0b, c1b) = (cot(p[0], p[1], p[3]), cot(p[1], p[0], p[3]));
        let k = [-(c1a + c1b), -(c0a + c0b), c0a + c1a, c0b + c1b];
        let area = |a: Vec3, b: Vec3, c: Vec3| 0.5 * (b - a).cross(&(c - a)).norm();
        let areas = area(p[0], p[1], p[2]) + area(p[0], p[1], p[3]);
        let r: Vec3 = (0..4).map(|t| k[t] * p[t]).sum();
        (k, r.norm(), self.m.bending_stiffness * 3.0 / areas)
    }

    fn energy_gradient(&self, x: &[Vec3]) -> (f64, Vec<Vec3>) {
        let mut e = 0.0;
        let mut g = vec![Vec3::zeros(); x.len()];
        for t in &self.tris {
            let (dinv, area) = self.frame(t);
            let p = t.map(|v| x[v as usize]);
            let ds = Matrix3x2::from_columns(&[p[1] - p[0], p[2] - p[0]]);
            let f = ds * dinv;
            let svd = f.svd(true, true);
            let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
            let s = svd.singular_values;
            let clamp = s.map(|v| v.clamp(self.m.min_strain, self.m.max_strain));
            let w = self.m.stretch_stiffness * area;
            e += 0.5 * w * (s - clamp).norm_squared();
            // dE/dF = w U (S - clamp(S)) V^T, and dF/dx through D^-1.
            let df = u * nalgebra::Matrix2::from_diagonal(&(s - clamp)) * vt * w;
            let gd = df * dinv.transpose();
            let (g1, g2) = (gd.column(0).into_owned(), gd.column(1).into_owned());
            g[t[1] as usize] += g1;
            g[t[2] as usize] += g2;
            g[t[0] as usize] -= g1 + g2;
        }
        for h in &self.hinges {
            let (k, r, w) = self.stencil(h);
            let kx: Vec3 = (0..4).map(|t| k[t] * x[h[t]]).sum();
            let n = kx.norm();
            e += 0.5 * w * (n - r) * (n - r);
            let d = kx * (w * (n - r) / n);
            for t in 0..4 {
                g[h[t]] += d * k[t];
            }
        }
        for (i, p) in x.iter().enumerate() {
            e -= self.mass[i] * self.gravity.dot(p);
            g[i] -= self.gravity * self.mass[i];
        }
        (e, g)
    }
}

#[test]
fn a_pinned_cloth_comes_to_rest_at_the_static_equilibrium_found_by_newton() {
    let n = 6;
    let size = 2.0; // dm
    let (rest, tris) = sheet(n, size, 0.0);
    let material = Material {
        min_strain: 1.0,
        max_strain: 1.0,
        stretch_stiffness: 5.0,
        bending_stiffness: 2e-5,
        damping: 0.01,
        ..Material::default()
    };
    let options = SimOptions {
        material,
        substeps: 1,
        // Every step converged to round-off (tolerance 0: all iterations), steps of a second: the
        // cloth settles in a few hundred steps.
        max_iterations: 3000,
        tolerance: 0.0,
        thickness: 0.0,
        ..SimOptions::default()
    };
    // Two adjacent corners pinned: the sheet swings down and hangs.
    let pinned = [VertexId(0), VertexId((n - 1) as u32)];
    let mut cloth = Cloth::new(
        ClothSpec {
            rest: &rest,
            triangles: &tris,
            springs: &[],
            pinned: &pinned,
        },
        1.0,
        &options,
    )
    .expect("cloth");
    let pins: Vec<Vec3> = pinned.iter().map(|v| rest[v.idx()]).collect();
    let mut last = cloth.positions();
    let mut settled = false;
    for _ in 0..400 {
        cloth.step_frame(None, &pins).expect("step");
        let now = cloth.positions();
        let change = now
            .iter()
            .zip(&last)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        last = now;
        if change < 1e-12 * size {
            settled = true;
            break;
        }
    }
    assert!(settled, "the cloth did not come to rest");
    // Newton on the static energy from the simulated rest state (metres), pins held.
    let mpu = options.metres_per_unit;
    let statics = Statics::new(&rest, &tris, material, options.gravity, mpu);
    let free: Vec<usize> = (0..rest.len())
        .filter(|i| !pinned.iter().any(|p| p.idx() == *i))
        .collect();
    let mut x: Vec<Vec3> = last.iter().map(|p| p * mpu).collect();
    let dim = 3 * free.len();
    let grad_of = |x: &[Vec3]| -> DVector<f64> {
        let (_, g) = statics.energy_gradient(x);
        DVector::from_iterator(dim, free.iter().flat_map(|&i| [g[i].x, g[i].y, g[i].z]))
    };
    for _ in 0..30 {
        let g = grad_of(&x);
        if g.norm() < 1e-13 {
            break;
        }
        let eps = 1e-7 * size * mpu;
        let mut hess = DMatrix::zeros(dim, dim);
        for c in 0..dim {
            let (i, axis) = (free[c / 3], c % 3);
            let mut xp = x.clone();
            xp[i][axis] += eps;
            let mut xm = x.clone();
            xm[i][axis] -= eps;
            let col = (grad_of(&xp) - grad_of(&xm)) / (2.0 * eps);
            hess.set_column(c, &col);
        }
        let hess = (&hess + hess.transpose()) * 0.5;
        let step = hess.lu().solve(&(-&g)).expect("Newton system");
        for (k, &i) in free.iter().enumerate() {
            x[i] += Vec3::new(step[3 * k], step[3 * k + 1], step[3 * k + 2]);
        }
    }
    let g = grad_of(&x);
    assert!(
        g.norm() < 1e-10,
        "Newton did not converge: |grad| {}",
        g.norm()
    );
    let worst = x
        .iter()
        .zip(&last)
        .map(|(a, b)| (a / mpu - b).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6 * size,
        "simulated rest is {worst} dm from Newton's equilibrium"
    );
    // The sheet really hangs (it is not still flat).
    let drop = rest
        .iter()
        .zip(&last)
        .map(|(a, b)| a.y - b.y)
        .fold(0.0, f64::max);
    assert!(drop > 0.5 * size, "drop {drop}");
}

/// A closed UV sphere of radius `r` at `c`, counter-clockwise from outside.
fn sphere(c: Vec3, r: f64, rings: usize, segments: usize) -> TriMesh {
    let mut p = vec![c + Vec3::new(0.0, r, 0.0)];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            p.push(
                c + Vec3::new(
                    r * th.sin() * ph.cos(),
                    r * th.cos(),
                    r * th.sin() * ph.sin(),
                ),
            );
        }
    }
    p.push(c - Vec3::new(0.0, r, 0.0));
    let last = (p.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut t = Vec::new();
    for j in 0..segments {
        t.push([0, ring(1, j + 1), ring(1, j)]);
        t.push([last, ring(rings - 1, j), ring(rings - 1, j + 1)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            t.push([ring(i, j), ring(i, j + 1), ring(i + 1, j)]);
            t.push([ring(i + 1, j), ring(i, j + 1), ring(i + 1, j + 1)]);
        }
    }
    TriMesh::from_triangles(p, &t).expect("sphere")
}

#[test]
fn a_cloth_dropped_on_a_ball_drapes_over_it_and_stays_outside() {
    let ball = sphere(Vec3::zeros(), 1.0, 24, 48);
    let (rest, tris) = sheet(24, 4.0, 1.3);
    let options = SimOptions::default();
    let mut cloth = Cloth::new(
        ClothSpec {
            rest: &rest,
            triangles: &tris,
            springs: &[],
            pinned: &[],
        },
        1.0 / 24.0,
        &options,
    )
    .expect("cloth");
    let body = CollisionBody::whole(&ball);
    let pose = ball.positions.as_slice().to_vec();
    let clearance = options.clearance / options.metres_per_unit;
    for frame in 0..36 {
        let stats = cloth
            .step_frame(Some((&body, &pose, &pose)), &[])
            .expect("step");
        assert!(!stats.energy_rose, "frame {frame}");
        assert!(
            stats.max_depth < 1e-3,
            "frame {frame}: {} m deep",
            stats.max_depth
        );
        assert!(
            stats.worst_stretch < options.material.max_strain * 1.1,
            "frame {frame}: stretch {}",
            stats.worst_stretch
        );
    }
    let p = cloth.positions();
    let centre = p[12 * 24 + 12];
    // The middle rests on top of the ball at the clearance; the corners hang below its top.
    assert!(
        (centre.y - (1.0 + clearance)).abs() < 0.02,
        "centre at {}",
        centre.y
    );
    assert!(p[0].y < 0.5, "corner at {}", p[0].y);
    for q in &p {
        assert!(
            q.norm() > 1.0 - 0.01,
            "a vertex {} dm inside the ball",
            1.0 - q.norm()
        );
    }
}

#[test]
fn the_same_inputs_give_the_same_bytes() {
    let ball = sphere(Vec3::new(0.0, 0.0, 0.3), 1.0, 16, 32);
    let (rest, tris) = sheet(16, 4.0, 1.3);
    let run = || {
        let options = SimOptions::default();
        let mut cloth = Cloth::new(
            ClothSpec {
                rest: &rest,
                triangles: &tris,
                springs: &[],
                pinned: &[VertexId(0)],
            },
            1.0 / 24.0,
            &options,
        )
        .expect("cloth");
        let body = CollisionBody::whole(&ball);
        let pose = ball.positions.as_slice().to_vec();
        for _ in 0..12 {
            cloth
                .step_frame(Some((&body, &pose, &pose)), &[rest[0]])
                .expect("step");
        }
        cloth.positions()
    };
    let (a, b) = (run(), run());
    let bits = |p: &[Vec3]| {
        p.iter()
            .flat_map(|q| q.iter().map(|c| c.to_bits()))
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn bad_set_ups_are_refused_with_what_is_wrong() {
    let (rest, tris) = sheet(3, 1.0, 0.0);
    let spec = ClothSpec {
        rest: &rest,
        triangles: &tris,
        springs: &[],
        pinned: &[VertexId(99)],
    };
    let e = Cloth::new(spec, 0.04, &SimOptions::default())
        .err()
        .expect("refused");
    assert!(e.to_string().contains("pinned vertex 99"), "{e}");
    let spec = ClothSpec {
        pinned: &[],
        ..spec
    };
    let e = Cloth::new(spec, 0.0, &SimOptions::default())
        .err()
        .expect("refused");
    assert!(e.to_string().contains("frame time"), "{e}");
    let bad = SimOptions {
        substeps: 0,
        ..SimOptions::default()
    };
    let e = Cloth::new(spec, 0.04, &bad).err().expect("refused");
    assert!(e.to_string().contains("substeps"), "{e}");
    let mut cloth = Cloth::new(spec, 0.04, &SimOptions::default()).expect("cloth");
    let e = cloth.set_positions(&rest[..2]).expect_err("refused");
    assert!(e.to_string().contains("expected 9"), "{e}");
}
