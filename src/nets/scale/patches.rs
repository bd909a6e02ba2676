//! The plug-in seam: a [`PatchSource`] supplies the clothed body for a pose as *patches*, an
//! oriented, colored point set ([`OrientedPoints`]) in which every point belongs to a patch, and,
//! when the source has them, triangles over the points (a triangle soup, one small grid per
//! patch). This is what the fit consumes from a learned plug-in: the points as a target surface
//! (`darts fit --scan` reads the triangles), the normals and colors for pictures and losses.
//!
//! [`ScaleModel`] is a source (its [`PatchSource::patches`] samples a 4 x 4 grid per patch, as
//! the official SCALE); [`SampledScale`] is the same model with another [`Sampling`].

use crate::math::Vec3;
use crate::mesh::{build, BuildOptions, MeshError, Polygons};
use crate::nets::scale::OrientedPoints;
use crate::nets::scale::{Prediction, Sampling, ScaleModel};

/// Patches of a clothed body for one pose (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Patches {
    /// Points, unit normals and colors (RGB in `[0, 1]`), in the body's space and units.
    pub points: OrientedPoints,
    /// The patch of each point.
    pub patch_of_point: Vec<u32>,
    /// Triangles over the points (indices into `points`), empty when the source has none.
    pub triangles: Vec<[usize; 3]>,
}

/// Something that supplies patches of the clothed body for a pose of the body (the seam the fit
/// consumes; see the module docs).
pub trait PatchSource {
    /// The patches for the body at `body_positions` (the source's body, in its vertex order and
    /// units).
    ///
    /// # Errors
    /// The source's errors: e.g. a [`crate::nets::NetsError`] for a position count other than the
    /// body's, a non-finite position or a pose at which the body has degenerate faces.
    fn patches(&self, body_positions: &[Vec3]) -> crate::Result<Patches>;
}

impl PatchSource for ScaleModel {
    /// [`ScaleModel::predict`] with [`Sampling::Grid`]`(4)`, with its patch triangles.
    fn patches(&self, body_positions: &[Vec3]) -> crate::Result<Patches> {
        SampledScale {
            model: self,
            sampling: Sampling::Grid(4),
        }
        .patches(body_positions)
    }
}

/// A [`ScaleModel`] with a chosen [`Sampling`] as a [`PatchSource`].
#[derive(Clone, Copy)]
pub struct SampledScale<'a> {
    /// The model.
    pub model: &'a ScaleModel,
    /// How many points each patch gets.
    pub sampling: Sampling,
}

impl PatchSource for SampledScale<'_> {
    /// [`ScaleModel::predict`] with `self.sampling`; triangles for grid sampling only.
    fn patches(&self, body_positions: &[Vec3]) -> crate::Result<Patches> {
        Ok(Patches::from(
            &self.model.predict(body_positions, self.sampling)?,
        ))
    }
}

impl From<&Prediction> for Patches {
    /// The prediction's points and patches, and its patch triangles
    /// ([`Prediction::patch_triangles`], empty unless it was sampled on a grid).
    fn from(p: &Prediction) -> Self {
        Self {
            points: p.points.clone(),
            patch_of_point: p.patch_of_point.clone(),
            triangles: p.patch_triangles(),
        }
    }
}

impl Patches {
    /// The number of patches (one more than the largest patch index; 0 without points).
    pub fn n_patches(&self) -> usize {
        self.patch_of_point
            .iter()
            .max()
            .map_or(0, |&m| m as usize + 1)
    }

    /// Moves every point by `offset`.
    pub fn translate(&mut self, offset: Vec3) {
        for p in &mut self.points.points {
            *p += offset;
        }
    }

    /// The triangles darts' strict mesh reader keeps: all of [`Patches::triangles`] but those of
    /// zero area ([`crate::mesh::ZERO_AREA_RATIO`]: a patch collapsed there), and the number
    /// dropped. When the points cannot make a mesh at all (e.g. a non-finite point), every
    /// triangle is returned.
    pub fn surface_triangles(&self) -> (Vec<[usize; 3]>, usize) {
        let mut faces = Polygons::new();
        for t in &self.triangles {
            faces.push(&t.map(|i| i as u32));
        }
        let Ok(built) = build(self.points.points.clone(), &faces, BuildOptions::lenient()) else {
            return (self.triangles.clone(), 0);
        };
        let mut drop = vec![false; self.triangles.len()];
        for e in &built.dropped {
            if let MeshError::ZeroAreaFace { face, .. } = e {
                drop[face.idx()] = true;
            }
        }
        let kept: Vec<[usize; 3]> = self
            .triangles
            .iter()
            .zip(&drop)
            .filter(|(_, &d)| !d)
            .map(|(t, _)| *t)
            .collect();
        let dropped = self.triangles.len() - kept.len();
        (kept, dropped)
    }
}
