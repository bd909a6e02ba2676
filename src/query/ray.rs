//! Ray casting: the first surface point along a ray, through parry's AABB tree.

use parry3d_f64::query::{Ray, RayCast};

use super::{check_finite, to_parry, QueryError, SurfaceQuery};
use crate::math::Vec3;
use crate::mesh::FaceId;

/// Where a ray first meets the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Ray parameter of the hit: the point is `origin + t * direction` (a distance when the
    /// direction is a unit vector).
    pub t: f64,
    /// The hit point.
    pub point: Vec3,
    /// The face hit (`None` only if parry reports a triangle the mesh does not have).
    pub face: Option<FaceId>,
}

impl SurfaceQuery {
    /// The first point of the surface on the ray `origin + t * direction`, `0 <= t <= max_t`, or
    /// `None` when the ray misses (both sides of every triangle count). O(log F) expected.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] when the origin or direction is not finite (index
    /// 0: origin, 1: direction) and with [`QueryError::ZeroDirection`] for a zero direction.
    pub fn cast_ray(
        &self,
        origin: Vec3,
        direction: Vec3,
        max_t: f64,
    ) -> Result<Option<RayHit>, QueryError> {
        check_finite(&[origin, direction])?;
        if direction.norm_squared() == 0.0 {
            return Err(QueryError::ZeroDirection);
        }
        let ray = Ray::new(to_parry(origin), to_parry(direction));
        Ok(self
            .bvh
            .cast_local_ray_and_get_normal(&ray, max_t, false)
            .map(|hit| RayHit {
                t: hit.time_of_impact,
                point: origin + direction * hit.time_of_impact,
                face: ((hit.subshape as usize) < self.corners.len())
                    .then_some(FaceId(hit.subshape)),
            }))
    }
}
