//! The clothed surface as an oriented, colored point set: area-uniform samples of the garment and
//! of the body where the garment does not cover it ([`sample_clothed`]), or of a bare surface
//! ([`sample_surface`]). What SCALE is trained to output, and what its baselines are scored as.
//!
//! **Density.** Candidates are drawn area-uniformly from the union of the garment's and the body's
//! triangles (a face with probability proportional to its area, a point uniform in it); every
//! garment candidate is kept, a body candidate only when it is not covered; drawing goes on in
//! batches until exactly `n` are kept (the first `n` in draw order). So the result is area-uniform
//! over the visible clothed surface and every frame has the same count.
//!
//! **Covered test** ([`CoverOptions`]). A body point `p` with outward unit normal `n` is covered
//! when either
//! - the garment's closest point is within [`CoverOptions::near`] of `p` (the fabric lies on the
//!   skin: waistbands, shoulders, tight sleeves), or
//! - the ray `p + t n`, `0 < t <= reach`, meets the garment (the skin faces the fabric from inside:
//!   legs inside a skirt, a torso inside a loose top, far from the fabric).
//!
//! Both sides of the garment's triangles count for the ray, and the ray starts at
//! `p + 1e-6 n` so that fabric exactly on the skin is left to the first test. Body points of the
//! result therefore have their closest garment point farther than `near`.
//!
//! **Normals** are the unit normals of the sampled triangles (right-handed in their corner order):
//! the body's and the garment's meshes are oriented outward (counter-clockwise seen from outside,
//! as every darts [`TriMesh`] of the body and of the template library is), so garment normals
//! point away from the body.
//!
//! **Colors** are RGB in `[0, 1]`: [`GARMENT_COLOR`] on the garment, [`SKIN_COLOR`] on the body
//! (the colors darts draws garments and bodies in).
//!
//! Units are the meshes' (the bundled body: decimetres).

use rayon::prelude::*;

use crate::math::Vec3;
use crate::mesh::{AreaSampler, SurfaceSample, TriMesh};
use crate::nets::shared::{GARMENT_COLOR, SKIN_COLOR};
use crate::nets::NetsError;
use crate::query::SurfaceQuery;
use crate::rng::SplitMix64;

/// Points on a surface with their unit normals and colors (equal lengths).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrientedPoints {
    /// Positions.
    pub points: Vec<Vec3>,
    /// Unit outward normals.
    pub normals: Vec<Vec3>,
    /// RGB colors in `[0, 1]`.
    pub colors: Vec<[f32; 3]>,
}

impl OrientedPoints {
    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there is no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// How many points have color `color` (e.g. [`GARMENT_COLOR`]).
    pub fn count_colored(&self, color: [f32; 3]) -> usize {
        self.colors.iter().filter(|&&c| c == color).count()
    }

    fn with_capacity(n: usize) -> Self {
        Self {
            points: Vec::with_capacity(n),
            normals: Vec::with_capacity(n),
            colors: Vec::with_capacity(n),
        }
    }

    fn push(&mut self, point: Vec3, normal: Vec3, color: [f32; 3]) {
        self.points.push(point);
        self.normals.push(normal);
        self.colors.push(color);
    }
}

/// When a body point counts as covered by the garment (see the module docs). Mesh units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoverOptions {
    /// A body point whose closest garment point is nearer than this is covered.
    pub near: f64,
    /// A body point whose outward normal ray meets the garment within this distance is covered.
    pub reach: f64,
}

impl Default for CoverOptions {
    /// `near` 0.15 dm (1.5 cm: three times the templates' 0.05 dm offset from the body, so fabric
    /// lying on the skin covers it), `reach` 4 dm (more than any garment's stand-off from the
    /// bundled body).
    fn default() -> Self {
        Self {
            near: 0.15,
            reach: 4.0,
        }
    }
}

impl CoverOptions {
    fn check(&self) -> Result<(), NetsError> {
        for (name, v) in [("near", self.near), ("reach", self.reach)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(NetsError::Invalid(format!(
                    "cover option {name} must be finite and >= 0, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// `n` area-uniform samples of `mesh` with its triangles' unit normals, all [`SKIN_COLOR`] (the
/// undressed-body baseline). Seeded: the same arguments give the same points. O(F + n log F).
///
/// # Errors
/// [`NetsError::Invalid`] when the mesh has no area to sample.
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> Result<OrientedPoints, NetsError> {
    let mut out = OrientedPoints::with_capacity(n);
    for d in crate::mesh::sample_surface(mesh, n, seed).map_err(no_area)? {
        out.push(d.point, d.normal, SKIN_COLOR);
    }
    Ok(out)
}

/// A mesh error of sampling as the plug-in's error (its message kept).
fn no_area(e: crate::mesh::MeshError) -> NetsError {
    NetsError::Invalid(e.to_string())
}

/// Whether body point `p` with outward unit normal `normal` is covered by the garment of
/// `garment` (see the module docs).
///
/// # Errors
/// [`NetsError::Query`] ([`crate::query::QueryError::NonFinitePoint`]) for a non-finite point or
/// normal.
pub fn is_covered(
    garment: &SurfaceQuery,
    p: Vec3,
    normal: Vec3,
    cover: &CoverOptions,
) -> Result<bool, NetsError> {
    if garment.closest_point(p)?.distance < cover.near {
        return Ok(true);
    }
    if normal.norm_squared() == 0.0 || cover.reach <= 0.0 {
        return Ok(false);
    }
    Ok(garment
        .cast_ray(p + normal * 1e-6, normal, cover.reach)?
        .is_some())
}

/// Exactly `n` samples of the clothed surface: area-uniform on the garment and on the body where
/// the garment does not cover it (see the module docs for the density, the covered test, the
/// normals and the colors). `body` and `garment` must be in the same frame and units. Seeded.
/// O((F_b + F_g) + m log F), `m` the candidates drawn (about `n` times the total area over the
/// visible area).
///
/// # Errors
/// [`NetsError::Invalid`] when the garment has no area or a cover option is negative or not
/// finite, or when 64 batches of candidates do not yield `n` samples (the garment covers almost
/// all of a much larger body); [`NetsError::Query`] when a mesh has a non-finite position.
pub fn sample_clothed(
    body: &TriMesh,
    garment: &TriMesh,
    n: usize,
    seed: u64,
    cover: &CoverOptions,
) -> Result<OrientedPoints, NetsError> {
    cover.check()?;
    let query = SurfaceQuery::new(garment)?;
    // The garment alone must have area, or the loop below could never stop.
    AreaSampler::new(vec![garment]).map_err(no_area)?;
    let sampler = AreaSampler::new(vec![garment, body]).map_err(no_area)?;
    let mut rng = SplitMix64::new(seed);
    let mut out = OrientedPoints::with_capacity(n);
    const MAX_BATCHES: usize = 64;
    for _ in 0..MAX_BATCHES {
        if out.len() >= n {
            break;
        }
        let batch: Vec<SurfaceSample> = (0..n.max(64)).map(|_| sampler.draw(&mut rng)).collect();
        let keep: Vec<bool> = batch
            .par_iter()
            .map(|d| match d.mesh {
                0 => Ok(true),
                _ => is_covered(&query, d.point, d.normal, cover).map(|c| !c),
            })
            .collect::<Result<_, _>>()?;
        for (d, _) in batch.iter().zip(&keep).filter(|(_, &k)| k) {
            if out.len() == n {
                break;
            }
            let color = if d.mesh == 0 {
                GARMENT_COLOR
            } else {
                SKIN_COLOR
            };
            out.push(d.point, d.normal, color);
        }
    }
    if out.len() < n {
        return Err(NetsError::Invalid(format!(
            "only {} of {n} clothed samples after {MAX_BATCHES} batches: the garment covers \
             almost all of the body",
            out.len()
        )));
    }
    Ok(out)
}
