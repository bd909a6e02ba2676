//! A point on a triangle mesh surface, given by a face and barycentric coordinates.

use super::{FaceId, TriMesh};
use crate::math::Vec3;

/// A point on the surface of a [`TriMesh`]: face `face` and barycentric weights `bary` of its three
/// corners in [`super::HalfedgeMesh::face_vertices`] order. The weights are non-negative and sum
/// to 1 for points inside the triangle.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfacePoint {
    /// The face the point lies on.
    pub face: FaceId,
    /// Barycentric weights of the face's corners.
    pub bary: [f64; 3],
}

impl SurfacePoint {
    /// The point's position on `mesh` (the same connectivity may carry any pose). O(1).
    pub fn position(&self, mesh: &TriMesh) -> Vec3 {
        let [a, b, c] = mesh.face_points(self.face);
        a * self.bary[0] + b * self.bary[1] + c * self.bary[2]
    }
}
