//! Closest points on the surface, through parry's AABB tree.

use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::TrianglePointLocation;
use rayon::prelude::*;

use super::{check_finite, from_parry, surface_point, to_parry, QueryError, SurfaceQuery};
use crate::math::Vec3;
use crate::mesh::{FaceId, SurfacePoint};

/// The point of the surface nearest to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Where it is on the mesh: face and barycentric weights (non-negative, summing to 1).
    pub point: SurfacePoint,
    /// Its 3D position, in mesh units.
    pub position: Vec3,
    /// Distance from the query point, in mesh units (>= 0).
    pub distance: f64,
}

impl SurfaceQuery {
    /// The closest surface point to `p`. O(log F) expected (best-first descent of the AABB tree).
    /// When several points are equally near (e.g. on a shared edge), any one of them is returned.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] (index 0) when `p` has a NaN or infinite
    /// coordinate.
    pub fn closest_point(&self, p: Vec3) -> Result<Closest, QueryError> {
        check_finite(&[p])?;
        Ok(self.closest_located(p, None).0)
    }

    /// [`Self::closest_point`] for many points, in parallel (rayon); the result is in input order.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] naming the first bad point's index.
    pub fn closest_points(&self, ps: &[Vec3]) -> Result<Vec<Closest>, QueryError> {
        check_finite(ps)?;
        Ok(ps
            .par_iter()
            .map(|&p| self.closest_located(p, None).0)
            .collect())
    }

    /// [`Self::closest_points`] with a hint per point: a face believed to be near (e.g. the
    /// closest face of the previous iteration). The answer is the same as without the hint (the
    /// distance to the hinted face only bounds the search, which then prunes more of the tree), so
    /// a wrong hint costs time, never accuracy. `hints` must be as long as `ps`.
    ///
    /// # Errors
    ///
    /// [`QueryError::NonFinitePoint`] naming the first bad point's index, [`QueryError::HintCount`]
    /// when `hints` and `ps` differ in length.
    pub fn closest_points_hinted(
        &self,
        ps: &[Vec3],
        hints: &[Option<FaceId>],
    ) -> Result<Vec<Closest>, QueryError> {
        check_finite(ps)?;
        check_hints(ps, hints)?;
        Ok(ps
            .par_iter()
            .zip(hints)
            .map(|(&p, h)| self.closest_located(p, *h).0)
            .collect())
    }

    /// The closest point and the feature of its triangle it lies on (`p` must be finite).
    /// With a hinted face, the search is bounded by the distance to that face.
    pub(super) fn closest_located(
        &self,
        p: Vec3,
        hint: Option<FaceId>,
    ) -> (Closest, u32, TrianglePointLocation) {
        let q = to_parry(p);
        let bounded = hint.filter(|h| h.idx() < self.n_faces()).and_then(|h| {
            let tri = self.bvh.triangle(h.0);
            let d = (tri.project_local_point(q, false).point - q).length();
            // A little slack so the hinted face itself always passes the bound.
            self.bvh.project_local_point_and_get_location_with_max_dist(
                q,
                false,
                d * (1.0 + 1e-9) + 1e-300,
            )
        });
        let (projection, (triangle, location)) =
            bounded.unwrap_or_else(|| self.bvh.project_local_point_and_get_location(q, false));
        // A non-solid query never reports `OnSolid`, the only location without weights; a
        // centroid keeps this total should a future parry do it anyway.
        let bary = location.barycentric_coordinates().unwrap_or([1.0 / 3.0; 3]);
        let position = from_parry(projection.point);
        (
            Closest {
                point: surface_point(triangle, bary),
                position,
                distance: (p - position).norm(),
            },
            triangle,
            location,
        )
    }
}

/// Fails when `hints` and `ps` differ in length.
pub(super) fn check_hints(ps: &[Vec3], hints: &[Option<FaceId>]) -> Result<(), QueryError> {
    if hints.len() == ps.len() {
        Ok(())
    } else {
        Err(QueryError::HintCount {
            hints: hints.len(),
            points: ps.len(),
        })
    }
}
