//! The cloth's constraints and their projections (the local step of projective dynamics).
//!
//! Every element `c` has a linear map `S_c x` of the positions (a deformation gradient, a hinge's
//! curvature vector, a spring's difference vector), a weight `w_c` and a constraint set; its
//! energy is `w_c / 2 |S_c x - P_c(S_c x)|²` with `P_c` the projection onto the set. The global
//! matrix holds `sum_c w_c S_c^T S_c`, constant in time (Bouaziz et al. 2014).

use crate::math::Vec3;

/// Singular values below this are taken as degenerate (a collapsed triangle).
const DEGENERATE: f64 = 1e-12;

/// A triangle's strain element: `F = [x1 - x0, x2 - x0] D^-1`, limits on `F`'s singular values.
#[derive(Clone, Debug)]
pub(crate) struct Strain {
    /// Corner vertices.
    pub v: [u32; 3],
    /// `F[:, k] = sum_j coef[j][k] x_j`.
    pub coef: [[f64; 2]; 3],
    /// `stretch_stiffness * rest area`.
    pub weight: f64,
}

impl Strain {
    /// The element of the rest triangle `p` (metres) with `stiffness` (N/m), `None` when the
    /// triangle has no area.
    pub fn new(v: [u32; 3], p: [Vec3; 3], stiffness: f64) -> Option<Self> {
        let e1 = p[1] - p[0];
        let e2 = p[2] - p[0];
        let cross = e1.cross(&e2);
        let area = 0.5 * cross.norm();
        let l1 = e1.norm();
        if !(area > 1e-14 * l1 * l1 && area.is_finite()) {
            return None;
        }
        let u = e1 / l1;
        let n = cross.normalize();
        let w = n.cross(&u);
        // D = [[l1, e2.u], [0, e2.w]] (columns: the rest edges in the triangle's plane).
        let (a, b, d) = (l1, e2.dot(&u), e2.dot(&w));
        let det = a * d;
        // D^-1 = [[d, -b], [0, a]] / det.
        let inv = [[d / det, -b / det], [0.0, a / det]];
        let c1 = [inv[0][0], inv[0][1]];
        let c2 = [inv[1][0], inv[1][1]];
        let c0 = [-(c1[0] + c2[0]), -(c1[1] + c2[1])];
        Some(Self {
            v,
            coef: [c0, c1, c2],
            weight: stiffness * area,
        })
    }

    /// The deformation gradient's two columns at `x`.
    #[inline]
    pub fn gradient(&self, x: &[Vec3]) -> [Vec3; 2] {
        let mut f = [Vec3::zeros(); 2];
        for (j, &v) in self.v.iter().enumerate() {
            let p = x[v as usize];
            f[0] += self.coef[j][0] * p;
            f[1] += self.coef[j][1] * p;
        }
        f
    }
}

/// The nearest `T` to `f` whose singular values lie in `[lo, hi]`, and `|f - T|²`.
pub(crate) fn project_strain(f: [Vec3; 2], lo: f64, hi: f64) -> ([Vec3; 2], f64) {
    let a = f[0].dot(&f[0]);
    let b = f[0].dot(&f[1]);
    let d = f[1].dot(&f[1]);
    let mean = 0.5 * (a + d);
    let rad = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let l1 = mean + rad;
    let l2 = (mean - rad).max(0.0);
    // Most triangles are within their limits: decided on the squares, without the roots.
    if l1 <= hi * hi && l2 >= lo * lo {
        return (f, 0.0);
    }
    let (s1, s2) = (l1.sqrt(), l2.sqrt());
    if s1 <= hi && s2 >= lo {
        return (f, 0.0);
    }
    // The eigenvector of `F^T F` for `l1`, from the better conditioned of its two forms.
    // (Within round-off of isotropic, any orthonormal pair of vectors is an eigenbasis.)
    let (p, q) = if a >= d { (l1 - d, b) } else { (b, l1 - a) };
    // `p` and `q` are squared singular values' scale: no overflow before the root for any
    // deformation gradient a finite cloth can have.
    let norm = (p * p + q * q).sqrt();
    let v1 = if rad <= 1e-14 * mean || !norm.is_finite() || norm <= 0.0 {
        if a >= d {
            [1.0, 0.0]
        } else {
            [0.0, 1.0]
        }
    } else {
        [p / norm, q / norm]
    };
    let v2 = [-v1[1], v1[0]];
    let t1 = s1.clamp(lo, hi);
    let t2 = s2.clamp(lo, hi);
    let dist2 = (s1 - t1) * (s1 - t1) + (s2 - t2) * (s2 - t2);
    if s1 > DEGENERATE && s2 > DEGENERATE * s1.max(1.0) {
        // `T = U T_Σ V^T = F V Σ^-1 T_Σ V^T = F M` with `M = V diag(t / s) V^T`
        // `= r2 I + (r1 - r2) v1 v1^T`: no left singular vectors needed.
        let (r1, r2) = (t1 / s1, t2 / s2);
        let k = r1 - r2;
        let m = [
            [r2 + k * v1[0] * v1[0], k * v1[0] * v1[1]],
            [k * v1[0] * v1[1], r2 + k * v1[1] * v1[1]],
        ];
        let t = [
            f[0] * m[0][0] + f[1] * m[1][0],
            f[0] * m[0][1] + f[1] * m[1][1],
        ];
        return (t, dist2);
    }
    let fv = |v: [f64; 2]| f[0] * v[0] + f[1] * v[1];
    let u1 = if s1 > DEGENERATE {
        fv(v1) / s1
    } else {
        Vec3::x()
    };
    let u2 = if s2 > DEGENERATE * s1.max(1.0) {
        fv(v2) / s2
    } else {
        // A flattened triangle: any unit vector orthogonal to u1 (the one in F's column space
        // when F has one).
        let c = fv(v2) - u1 * u1.dot(&fv(v2));
        c.try_normalize(1e-300)
            .unwrap_or_else(|| any_orthogonal(u1))
    };
    let t = [
        u1 * (t1 * v1[0]) + u2 * (t2 * v2[0]),
        u1 * (t1 * v1[1]) + u2 * (t2 * v2[1]),
    ];
    (t, dist2)
}

/// A unit vector orthogonal to the unit vector `u`.
fn any_orthogonal(u: Vec3) -> Vec3 {
    let axis = if u.x.abs() < 0.6 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    u.cross(&axis).normalize()
}

/// An interior edge's bending element: the hinge stencil `K` of its four vertices (Bergou et al.
/// 2006), the curvature vector `K x` held at its rest length (projective dynamics' bending
/// constraint, rotation invariant, zero at the rest shape whether it is flat or curved).
#[derive(Clone, Debug)]
pub(crate) struct Hinge {
    /// The edge's ends, then the opposite vertices of its two triangles.
    pub v: [u32; 4],
    /// The stencil.
    pub k: [f64; 4],
    /// `bending_stiffness * 3 / (A1 + A2)`.
    pub weight: f64,
    /// `|K x_rest|`.
    pub rest: f64,
    /// `K x_rest / |K x_rest|` (zero for a flat rest hinge), the direction used when `K x`
    /// vanishes.
    pub rest_dir: Vec3,
}

impl Hinge {
    /// The hinge of edge `(i, j)` with opposite vertices `k` (first triangle) and `l` (second),
    /// positions in metres; `None` when a triangle has no area.
    pub fn new(v: [u32; 4], x: &[Vec3], stiffness: f64) -> Option<Self> {
        let p = v.map(|i| x[i as usize]);
        let cot = |at: Vec3, a: Vec3, b: Vec3| {
            let (u, w) = (a - at, b - at);
            let s = u.cross(&w).norm();
            (s > 0.0).then(|| u.dot(&w) / s)
        };
        // Cotangents of the angles at i and j in each triangle.
        let c0a = cot(p[0], p[1], p[2])?;
        let c1a = cot(p[1], p[0], p[2])?;
        let c0b = cot(p[0], p[1], p[3])?;
        let c1b = cot(p[1], p[0], p[3])?;
        let area = |a: Vec3, b: Vec3, c: Vec3| 0.5 * (b - a).cross(&(c - a)).norm();
        let areas = area(p[0], p[1], p[2]) + area(p[0], p[1], p[3]);
        let k = [-(c1a + c1b), -(c0a + c0b), c0a + c1a, c0b + c1b];
        let kx: Vec3 = (0..4).map(|t| k[t] * p[t]).sum();
        let rest = kx.norm();
        let rest_dir = kx.try_normalize(1e-300).unwrap_or_else(Vec3::zeros);
        Some(Self {
            v,
            k,
            weight: stiffness * 3.0 / areas,
            rest,
            rest_dir,
        })
    }

    /// `K x`.
    #[inline]
    pub fn apply(&self, x: &[Vec3]) -> Vec3 {
        (0..4).map(|t| self.k[t] * x[self.v[t] as usize]).sum()
    }

    /// The nearest vector of length `rest` to `kx`, and the squared distance.
    #[inline]
    pub fn project(&self, kx: Vec3) -> (Vec3, f64) {
        let n = kx.norm();
        let p = if n > 1e-300 {
            kx * (self.rest / n)
        } else {
            self.rest_dir * self.rest
        };
        (p, (kx - p).norm_squared())
    }
}

/// A spring between two vertices: `x_a - x_b` held at its rest length (Liu et al. 2013).
#[derive(Clone, Debug)]
pub(crate) struct Link {
    /// Its ends.
    pub a: u32,
    /// The other end.
    pub b: u32,
    /// Rest length, metres.
    pub rest: f64,
    /// Stiffness, N/m.
    pub weight: f64,
}

impl Link {
    /// The nearest vector of length `rest` to `d`, and the squared distance.
    #[inline]
    pub fn project(&self, d: Vec3) -> (Vec3, f64) {
        let n = d.norm();
        let p = if n > 1e-300 {
            d * (self.rest / n)
        } else {
            Vec3::new(self.rest, 0.0, 0.0)
        };
        (p, (d - p).norm_squared())
    }
}

/// The interior edges of a triangle list as hinges `[i, j, k, l]` (edge `i-j`, opposite vertices
/// `k` and `l`), in the order of their first triangle; edges with more than two triangles are
/// left out.
pub(crate) fn interior_hinges(triangles: &[[u32; 3]]) -> Vec<[u32; 4]> {
    use std::collections::HashMap;
    let mut seen: HashMap<(u32, u32), (u32, Option<u32>, u32)> = HashMap::new();
    let mut order = Vec::new();
    for t in triangles {
        for c in 0..3 {
            let (i, j, k) = (t[c], t[(c + 1) % 3], t[(c + 2) % 3]);
            let key = (i.min(j), i.max(j));
            match seen.get_mut(&key) {
                None => {
                    seen.insert(key, (k, None, 1));
                    order.push(key);
                }
                Some(e) => {
                    e.2 += 1;
                    e.1 = Some(k);
                }
            }
        }
    }
    order
        .into_iter()
        .filter_map(|key| {
            let (k, l, count) = seen[&key];
            (count == 2).then(|| [key.0, key.1, k, l.unwrap_or(k)])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strain_projection_clamps_singular_values() {
        // A stretch by 1.5 along x and 0.5 along the second axis, rotated.
        let f = [Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.0, 0.0, 0.5)];
        let (t, d2) = project_strain(f, 0.9, 1.1);
        assert!((t[0] - Vec3::new(0.0, 1.1, 0.0)).norm() < 1e-12);
        assert!((t[1] - Vec3::new(0.0, 0.0, 0.9)).norm() < 1e-12);
        assert!((d2 - (0.4f64.powi(2) + 0.4f64.powi(2))).abs() < 1e-12);
        let inside = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.05, 1.0, 0.0)];
        assert_eq!(project_strain(inside, 0.9, 1.1).1, 0.0);
    }

    #[test]
    fn strain_projection_is_the_nearest_gradient_within_the_limits() {
        // Against an SVD of [f0 f1] (3 x 2): T = U clamp(Σ) V^T, for random gradients.
        let mut rng = crate::rng::SplitMix64::new(3);
        for _ in 0..2000 {
            let f = [
                Vec3::new(
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                ),
                Vec3::new(
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                ),
            ];
            let m = nalgebra::Matrix3x2::from_columns(&[f[0], f[1]]);
            let svd = m.svd(true, true);
            let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
            let clamped = svd.singular_values.map(|s| s.clamp(0.85, 1.06));
            let t = u * nalgebra::Matrix2::from_diagonal(&clamped) * vt;
            let (p, d2) = project_strain(f, 0.85, 1.06);
            let scale = 1.0 + m.norm();
            assert!((p[0] - t.column(0)).norm() < 1e-10 * scale, "{f:?}");
            assert!((p[1] - t.column(1)).norm() < 1e-10 * scale, "{f:?}");
            let want = (svd.singular_values - clamped).norm_squared();
            assert!((d2 - want).abs() < 1e-10 * scale * scale);
        }
    }

    #[test]
    fn strain_gradient_of_rest_is_a_rotation() {
        let p = [
            Vec3::zeros(),
            Vec3::new(1.0, 0.2, 0.0),
            Vec3::new(0.3, 0.1, 0.9),
        ];
        let s = Strain::new([0, 1, 2], p, 1.0).expect("area");
        let f = s.gradient(&p);
        assert!((f[0].norm() - 1.0).abs() < 1e-12 && (f[1].norm() - 1.0).abs() < 1e-12);
        assert!(f[0].dot(&f[1]).abs() < 1e-12);
    }

    #[test]
    fn hinge_stencil_vanishes_on_a_flat_hinge() {
        let x = [
            Vec3::zeros(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.3, 0.8, 0.0),
            Vec3::new(0.6, -0.7, 0.0),
        ];
        let h = Hinge::new([0, 1, 2, 3], &x, 1.0).expect("areas");
        assert!(h.rest < 1e-12);
        let mut bent = x;
        bent[3].z = 0.5;
        assert!(h.apply(&bent).norm() > 0.1);
    }
}
