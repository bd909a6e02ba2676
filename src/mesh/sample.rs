//! Area-uniform random points on one or several triangle meshes, seeded: the one surface sampler
//! of the library (the fit's chamfer distances, SCALE's clothed-body data and its baselines).
//!
//! A face is drawn with probability proportional to its area (the first face whose cumulative
//! area exceeds a uniform draw in `[0, total)`, so zero-area faces are never drawn), then a point
//! uniformly in it (two uniforms folded into the triangle). O(F) to build, O(log F) a draw.

use super::error::MeshError;
use super::geometry::{triangle_double_area, triangle_unit_normal};
use super::ids::FaceId;
use super::TriMesh;
use crate::math::Vec3;
use crate::rng::SplitMix64;

/// One drawn point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSample {
    /// Which of the sampler's meshes (0 for a single mesh).
    pub mesh: usize,
    /// The face drawn.
    pub face: FaceId,
    /// The point.
    pub point: Vec3,
    /// The face's unit normal.
    pub normal: Vec3,
}

/// Draws faces of one or several meshes with probability proportional to their area.
pub struct AreaSampler<'a> {
    meshes: Vec<&'a TriMesh>,
    /// Cumulative area over the faces of all meshes, in mesh order then face order.
    cumulative: Vec<f64>,
    /// Index of the first face of each mesh in `cumulative`.
    starts: Vec<usize>,
}

impl<'a> AreaSampler<'a> {
    /// A sampler over the faces of `meshes` together.
    ///
    /// # Errors
    /// [`MeshError::NoArea`] when the meshes' total area is zero or not finite.
    pub fn new(meshes: Vec<&'a TriMesh>) -> Result<Self, MeshError> {
        let mut cumulative = Vec::new();
        let mut starts = Vec::with_capacity(meshes.len());
        let mut total = 0.0;
        for mesh in &meshes {
            starts.push(cumulative.len());
            for f in mesh.connectivity.faces() {
                total += 0.5 * triangle_double_area(&mesh.face_points(f));
                cumulative.push(total);
            }
        }
        if !(total.is_finite() && total > 0.0) {
            return Err(MeshError::NoArea { total });
        }
        Ok(Self {
            meshes,
            cumulative,
            starts,
        })
    }

    /// The meshes' total area.
    pub fn total_area(&self) -> f64 {
        // `new` guarantees a positive finite total, so the last entry exists.
        self.cumulative[self.cumulative.len() - 1]
    }

    /// One point (three draws of `rng`).
    pub fn draw(&self, rng: &mut SplitMix64) -> SurfaceSample {
        let r = rng.unit() * self.total_area();
        let k = self
            .cumulative
            .partition_point(|&c| c <= r)
            .min(self.cumulative.len() - 1);
        let mesh = self.starts.partition_point(|&s| s <= k) - 1;
        let face = FaceId((k - self.starts[mesh]) as u32);
        let corners = self.meshes[mesh].face_points(face);
        let [a, b, c] = corners;
        let (mut u, mut v) = (rng.unit(), rng.unit());
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        SurfaceSample {
            mesh,
            face,
            point: a + (b - a) * u + (c - a) * v,
            normal: triangle_unit_normal(&corners),
        }
    }
}

/// `n` area-uniform points of `mesh`, seeded: the same arguments give the same points.
///
/// # Errors
/// [`MeshError::NoArea`] when the mesh has no area to sample.
pub fn sample_surface(
    mesh: &TriMesh,
    n: usize,
    seed: u64,
) -> Result<Vec<SurfaceSample>, MeshError> {
    let sampler = AreaSampler::new(vec![mesh])?;
    let mut rng = SplitMix64::new(seed);
    Ok((0..n).map(|_| sampler.draw(&mut rng)).collect())
}
