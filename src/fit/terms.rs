//! The energy terms added to ARAP in a fit, each with its exact gradient:
//! soft handles, fitting to the prior, one-sided penetration, and the silhouette.
//!
//! With `s(x)` the signed distance from `x` to the prior (negative inside) and `δ` the clearance:
//! - **handles**: `w_h sum_h |x_h - t_h|^2` (only when handles are soft);
//! - **fit** (`L_fit`): `w_fit sum_i a_i (s(x_i) - δ)^2` over vertices with `|s(x_i)| < r_fit`
//!   (garment parts near the prior are drawn to sit at the clearance; parts further away, like a
//!   flared hem, hang free). For a scan prior (an open surface, [`PriorTerm::signed`] false) `s` is
//!   the unsigned distance, so with `δ = 0` this is the plain squared distance to the scan;
//! - **penetration**: `w_pen sum_i a_i min(0, s_b(x_i) - δ_b)^2` over all vertices (one-sided),
//!   `s_b` the signed distance to the collision body (closed), `δ_b` its clearance;
//! - **silhouette** (`L_sil`): `w_sil σ² [ sum_i max(0, D(π(x_i)))^2 + (V/P) sum_p min_i |p - π(x_i)|^2 ]`
//!   with `D` the mask's signed distance field in pixels (positive outside, bilinearly sampled),
//!   `p` the mask's `P` contour pixels, `V` the vertex count and `σ` the world units per pixel at
//!   the garment's depth (fixed at the start of a fit): the projected garment must not leave the
//!   mask and must reach all of its outline, in squared world units per vertex like the others.
//!
//! `a_i` is vertex `i`'s Voronoi area over the mean vertex area (so weights do not depend on the
//! resolution). `∇s` is the prior's outward unit normal at the closest point.

use crate::camera::{Camera, DistanceField, Mask};
use crate::math::Vec3;
use crate::mesh::FaceId;
use std::cell::RefCell;

use crate::mesh::geometry::triangle_area_vector;
use crate::query::{Signed, SurfaceQuery};

use super::FitError;

/// The prior surface and how strongly the garment is drawn to it.
pub struct PriorTerm<'a> {
    /// Queries on the prior.
    pub query: &'a SurfaceQuery,
    /// Whether distances are signed (a closed body) or unsigned (an open scan).
    pub signed: bool,
    /// `w_fit`.
    pub weight: f64,
    /// `δ`, in prior units.
    pub clearance: f64,
    /// `r_fit`, in prior units.
    pub radius: f64,
    /// If set, a vertex is drawn to the prior only where the prior's face normal there and the
    /// garment's vertex normal agree (ICP's normal compatibility: a scan sees surfaces from
    /// outside, so a sleeve's underside must not take the torso under it).
    pub normal_check: Option<NormalCheck>,
}

/// The normal-compatibility test of a [`PriorTerm`].
#[derive(Clone, Debug)]
pub struct NormalCheck {
    /// The garment's triangles (counter-clockwise seen from outside), for its vertex normals.
    pub triangles: Vec<[u32; 3]>,
    /// Smallest cosine between the two normals for a vertex to be drawn (e.g. 0.5: 60 degrees).
    pub min_cosine: f64,
}

impl NormalCheck {
    /// Area-weighted unit vertex normals of the garment at `x` (zero for isolated vertices).
    fn normals(&self, x: &[Vec3]) -> Vec<Vec3> {
        let mut n = vec![Vec3::zeros(); x.len()];
        for t in &self.triangles {
            let f = triangle_area_vector(&t.map(|v| x[v as usize]));
            for &v in t {
                n[v as usize] += f;
            }
        }
        for v in &mut n {
            *v = v.try_normalize(1e-300).unwrap_or_else(Vec3::zeros);
        }
        n
    }
}

/// The closed body the garment must stay outside of.
pub struct CollisionTerm<'a> {
    /// Queries on the body (closed and consistently oriented, so the sign is reliable).
    pub query: &'a SurfaceQuery,
    /// `w_pen`.
    pub weight: f64,
    /// `δ_b`, in body units.
    pub clearance: f64,
}

/// A silhouette: mask, camera and weight.
pub struct SilhouetteTerm {
    /// The camera the mask was seen with.
    pub camera: Camera,
    /// Signed distance to the mask outline in pixels (positive outside).
    pub field: DistanceField,
    /// Pixel centres `(u, v)` of the mask's outline (foreground pixels with a background
    /// 4-neighbour), in the camera module's convention (pixel `(i, j)` centred at `(i, j)`).
    pub contour: Vec<(f64, f64)>,
    /// `w_sil`.
    pub weight: f64,
    /// World units per pixel at the garment's depth (`depth / f`), fixed for a fit so the term is
    /// in squared world units like the others; 1 (pixels) until [`SilhouetteTerm::set_scale`].
    pub units_per_pixel: f64,
}

impl SilhouetteTerm {
    /// The silhouette of a `--mask` / `--camera` pair of files: both or neither (a mask without
    /// its camera, or the reverse, is an error).
    ///
    /// # Errors
    /// [`FitError::MaskWithoutCamera`] when only one of the two is given; [`FitError::Camera`]
    /// when the camera JSON or the mask PNG cannot be read, or their sizes differ.
    pub fn from_files(
        mask: Option<&std::path::Path>,
        camera: Option<&std::path::Path>,
        weight: f64,
    ) -> Result<Option<Self>, FitError> {
        match (mask, camera) {
            (Some(m), Some(c)) => {
                let camera = Camera::from_json_file(c)?;
                let mask = Mask::from_png_for_camera(m, &camera)?;
                Ok(Some(Self::new(&mask, camera, weight)?))
            }
            (Some(_), None) => Err(FitError::MaskWithoutCamera(
                "a mask was given without its camera",
            )),
            (None, Some(_)) => Err(FitError::MaskWithoutCamera(
                "a camera was given without a mask",
            )),
            (None, None) => Ok(None),
        }
    }

    /// Prepares the distance field and outline of `mask` (which must match `camera`'s size).
    /// O(pixels).
    ///
    /// # Errors
    /// [`FitError::Camera`] when the mask's size is not the camera's, or the mask lacks either
    /// foreground or background pixels.
    pub fn new(mask: &Mask, camera: Camera, weight: f64) -> Result<Self, FitError> {
        mask.check_camera(&camera)?;
        let field = mask.signed_distance()?;
        let (w, h) = (mask.width(), mask.height());
        let mut contour = Vec::new();
        for j in 0..h {
            for i in 0..w {
                if mask.get(i, j) != Some(true) {
                    continue;
                }
                let edge = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                    .iter()
                    .any(|&(di, dj)| {
                        let (a, b) = (i as i64 + di, j as i64 + dj);
                        a < 0
                            || b < 0
                            || a >= w as i64
                            || b >= h as i64
                            || mask.get(a as u32, b as u32) == Some(false)
                    });
                if edge {
                    contour.push((i as f64, j as f64));
                }
            }
        }
        if contour.is_empty() {
            return Err(FitError::BadOption {
                name: "mask",
                value: 0.0,
                why: "the mask has no foreground pixel",
            });
        }
        Ok(Self {
            camera,
            field,
            contour,
            weight,
            units_per_pixel: 1.0,
        })
    }
}

impl SilhouetteTerm {
    /// Sets [`SilhouetteTerm::units_per_pixel`] from the mean depth of `points` in front of the
    /// camera (points behind it are ignored; none in front leaves the scale unchanged).
    pub fn set_scale(&mut self, points: &[Vec3]) {
        let depths: Vec<f64> = points
            .iter()
            .map(|p| self.camera.to_camera(*p).z)
            .filter(|z| *z > 0.0)
            .collect();
        if !depths.is_empty() {
            let k = self.camera.intrinsics();
            let depth = depths.iter().sum::<f64>() / depths.len() as f64;
            self.units_per_pixel = depth / k.fx.max(k.fy);
        }
    }

    /// A per-vertex weight for the quadratic model of the silhouette term: its residuals are
    /// pixels times `units_per_pixel`, which move about `1 / units_per_pixel` pixels per unit at
    /// the garment's depth, so the curvature per vertex is about the weight (the cover term adds
    /// its share at the vertices it picks).
    pub fn curvature_bound(&self, x: &[Vec3]) -> f64 {
        let k = self.camera.intrinsics();
        let f = k.fx.max(k.fy);
        let n = x.len().max(1) as f64;
        let depth = x.iter().map(|p| self.camera.to_camera(*p).z).sum::<f64>() / n;
        self.weight * (self.units_per_pixel * f / depth.max(1e-9)).powi(2)
    }
}

/// All terms besides ARAP, evaluated together.
pub struct Terms<'a> {
    /// Soft handles: `(vertex, target)` with weight `handle_weight`.
    pub handles: Vec<(usize, Vec3)>,
    /// `w_h` (unused when `handles` is empty).
    pub handle_weight: f64,
    /// Per-vertex area factors `a_i`.
    pub area: Vec<f64>,
    /// The prior, if any.
    pub prior: Option<PriorTerm<'a>>,
    /// The collision body, if any.
    pub collision: Option<CollisionTerm<'a>>,
    /// The silhouette, if any.
    pub silhouette: Option<SilhouetteTerm>,
    /// Vertices that moved less than this since their last exact query reuse it to first order
    /// ([`super::FitOptions::requery`]); 0 queries every time.
    pub requery: f64,
    /// Per vertex, where the prior was last queried exactly, and the answer.
    pub prior_cache: DistanceCache,
    /// The same for the collision body.
    pub collision_cache: DistanceCache,
}

/// Per vertex, where a surface was last queried exactly, and the answer.
pub type DistanceCache = RefCell<Vec<Option<(Vec3, Signed)>>>;

/// A vertex's projection into the image and its Jacobian.
type Projected = Option<((f64, f64), [[f64; 3]; 2])>;

/// Distances from `x` to `query` (signed or not), skipping the vertices for which
/// `skip(last distance, distance moved since)` holds (they get `None`). Vertices that moved at most
/// `reuse` since their last exact query get its first-order model: the same closest point for an
/// unsigned distance (an upper bound), the tangent plane `s + n . (x - p)` for a signed one. The
/// others are queried in one parallel batch, hinted by their last closest face, and recorded in
/// `cache`.
fn cached_distances(
    cache: &DistanceCache,
    query: &SurfaceQuery,
    signed: bool,
    x: &[Vec3],
    reuse: f64,
    skip: impl Fn(f64, f64) -> bool,
) -> Result<Vec<Option<Signed>>, FitError> {
    let mut cache = cache.borrow_mut();
    cache.resize(x.len(), None);
    let mut out = vec![None; x.len()];
    let mut need = Vec::new();
    for (i, c) in cache.iter().enumerate() {
        let Some((p, s)) = c else {
            need.push(i);
            continue;
        };
        let moved = (x[i] - p).norm();
        if skip(s.signed_distance, moved) {
            continue;
        }
        if moved > reuse {
            need.push(i);
        } else if signed {
            let mut m = *s;
            m.signed_distance += s.normal.dot(&(x[i] - p));
            out[i] = Some(m);
        } else {
            let d = x[i] - s.closest.position;
            let mut m = *s;
            m.signed_distance = d.norm();
            m.closest.distance = m.signed_distance;
            m.normal = d.try_normalize(1e-300).unwrap_or(s.normal);
            out[i] = Some(m);
        }
    }
    let points: Vec<Vec3> = need.iter().map(|&i| x[i]).collect();
    // The last closest face bounds the search (same answer, faster).
    let hints: Vec<Option<FaceId>> = need
        .iter()
        .map(|&i| cache[i].map(|c| c.1.closest.point.face))
        .collect();
    let found: Vec<Signed> = if signed {
        query.signed_distances_hinted(&points, &hints)?
    } else {
        query
            .closest_points_hinted(&points, &hints)?
            .into_iter()
            .zip(&points)
            .map(|(c, p)| Signed {
                signed_distance: c.distance,
                normal: (p - c.position)
                    .try_normalize(1e-300)
                    .unwrap_or_else(Vec3::zeros),
                closest: c,
            })
            .collect()
    };
    for (&i, s) in need.iter().zip(found) {
        cache[i] = Some((x[i], s));
        out[i] = Some(s);
    }
    Ok(out)
}

/// Values of each term at one configuration.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct TermValues {
    /// Soft-handle term.
    pub handles: f64,
    /// `w_fit L_fit`.
    pub fit: f64,
    /// Penetration term.
    pub penetration: f64,
    /// `w_sil L_sil`.
    pub silhouette: f64,
}

impl TermValues {
    /// The sum.
    pub fn total(&self) -> f64 {
        self.handles + self.fit + self.penetration + self.silhouette
    }
}

impl Terms<'_> {
    /// The terms' values at `x` and their gradient (written into `grad`, one per vertex; vertices
    /// no term touches get zero). O(V log F) for the prior, O(V + V x contour) for the silhouette.
    ///
    /// # Errors
    /// [`FitError::Query`] when a distance query fails (a non-finite position);
    /// [`FitError::Diverged`] when the terms' total is not finite.
    pub fn evaluate(&self, x: &[Vec3], grad: &mut [Vec3]) -> Result<TermValues, FitError> {
        self.evaluate_with_curvature(x, grad, None)
    }

    /// [`Terms::evaluate`], also writing into `curvature` (when given) each vertex's weight of
    /// the terms active at it: the terms are `sum_i c_i (r_i(x_i))^2` with unit-gradient residuals,
    /// so `c_i` is half their curvature along the gradient, the weight a quadratic model needs.
    ///
    /// # Errors
    /// As [`Terms::evaluate`].
    pub fn evaluate_with_curvature(
        &self,
        x: &[Vec3],
        grad: &mut [Vec3],
        mut curvature: Option<&mut [f64]>,
    ) -> Result<TermValues, FitError> {
        grad.iter_mut().for_each(|g| *g = Vec3::zeros());
        if let Some(c) = curvature.as_deref_mut() {
            c.iter_mut().for_each(|c| *c = 0.0);
        }
        let mut curve = |i: usize, w: f64| {
            if let Some(c) = curvature.as_deref_mut() {
                c[i] += w;
            }
        };
        let mut values = TermValues::default();
        for &(v, t) in &self.handles {
            let d = x[v] - t;
            values.handles += self.handle_weight * d.norm_squared();
            grad[v] += 2.0 * self.handle_weight * d;
            curve(v, self.handle_weight);
        }
        let shared = match (&self.prior, &self.collision) {
            (Some(p), Some(c)) => p.signed && std::ptr::eq(p.query, c.query),
            _ => false,
        };
        if let Some(prior) = &self.prior {
            let collision = self.collision.as_ref().filter(|_| shared);
            // A vertex whose last exact distance, less how far it moved since (distances are
            // 1-Lipschitz), is beyond every term's reach cannot be active: it is not queried.
            let skip = |s_ref: f64, moved: f64| {
                let far_for_fit = s_ref.abs() - moved >= prior.radius;
                let far_for_collision = collision.is_none_or(|c| s_ref - moved >= c.clearance);
                far_for_fit && far_for_collision
            };
            let found = cached_distances(
                &self.prior_cache,
                prior.query,
                prior.signed,
                x,
                self.requery,
                skip,
            )?;
            let normals = prior
                .normal_check
                .as_ref()
                .map(|c| (c.normals(x), c.min_cosine));
            for (i, s) in found.iter().enumerate() {
                let Some(s) = s else { continue };
                let compatible = normals.as_ref().is_none_or(|(n, min_cosine)| {
                    prior
                        .query
                        .face_normal(s.closest.point.face)
                        .is_some_and(|m| m.dot(&n[i]) >= *min_cosine)
                });
                if compatible && s.signed_distance.abs() < prior.radius {
                    let r = s.signed_distance - prior.clearance;
                    values.fit += prior.weight * self.area[i] * r * r;
                    grad[i] += (2.0 * prior.weight * self.area[i] * r) * s.normal;
                    curve(i, prior.weight * self.area[i]);
                }
                if let Some(body) = collision {
                    let r = s.signed_distance - body.clearance;
                    if r < 0.0 {
                        values.penetration += body.weight * self.area[i] * r * r;
                        grad[i] += (2.0 * body.weight * self.area[i] * r) * s.normal;
                        curve(i, body.weight * self.area[i]);
                    }
                }
            }
        }
        if let Some(body) = self.collision.as_ref().filter(|_| !shared) {
            let skip = |s_ref: f64, moved: f64| s_ref - moved >= body.clearance;
            let found = cached_distances(
                &self.collision_cache,
                body.query,
                true,
                x,
                self.requery,
                skip,
            )?;
            for (i, s) in found.iter().enumerate() {
                let Some(s) = s else { continue };
                let r = s.signed_distance - body.clearance;
                if r < 0.0 {
                    values.penetration += body.weight * self.area[i] * r * r;
                    grad[i] += (2.0 * body.weight * self.area[i] * r) * s.normal;
                    curve(i, body.weight * self.area[i]);
                }
            }
        }
        if let Some(sil) = &self.silhouette {
            values.silhouette = silhouette(sil, x, grad)?;
            let c = sil.curvature_bound(x);
            for i in 0..x.len() {
                curve(i, c);
            }
        }
        let total = values.total();
        if !total.is_finite() {
            return Err(FitError::Diverged(format!(
                "non-finite fitting terms {values:?}"
            )));
        }
        Ok(values)
    }
}

/// Adds the silhouette gradient to `grad` and returns its value.
fn silhouette(sil: &SilhouetteTerm, x: &[Vec3], grad: &mut [Vec3]) -> Result<f64, FitError> {
    // Both sums are on the per-vertex scale (the cover sum is weighted by vertices per contour
    // pixel) and in world units squared (pixels times `units_per_pixel`).
    let k = sil.weight * sil.units_per_pixel * sil.units_per_pixel;
    let mut projected: Vec<Projected> = Vec::with_capacity(x.len());
    let mut leave = 0.0;
    for (i, p) in x.iter().enumerate() {
        let pj = sil.camera.project_with_jacobian(*p);
        if let Some(((u, v), jac)) = pj {
            let (d, du, dv) = sil.field.bilinear(u, v)?;
            if d > 0.0 {
                leave += d * d;
                let (gu, gv) = (2.0 * d * du, 2.0 * d * dv);
                for a in 0..3 {
                    grad[i][a] += k * (gu * jac[0][a] + gv * jac[1][a]);
                }
            }
        }
        projected.push(pj);
    }
    let m = sil.contour.len() as f64 / x.len().max(1) as f64;
    let mut cover = 0.0;
    for &(cu, cv) in &sil.contour {
        let mut best: Option<(f64, usize)> = None;
        for (i, pj) in projected.iter().enumerate() {
            if let Some(((u, v), _)) = pj {
                let d2 = (u - cu).powi(2) + (v - cv).powi(2);
                if best.is_none_or(|(b, _)| d2 < b) {
                    best = Some((d2, i));
                }
            }
        }
        if let Some((d2, i)) = best {
            cover += d2 / m;
            let ((u, v), jac) = projected[i].expect("the nearest vertex was projected");
            let (gu, gv) = (2.0 * (u - cu) / m, 2.0 * (v - cv) / m);
            for a in 0..3 {
                grad[i][a] += k * (gu * jac[0][a] + gv * jac[1][a]);
            }
        }
    }
    Ok(k * (leave + cover))
}
