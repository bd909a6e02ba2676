//! The body the cloth collides with: a fixed triangulation posed per frame and interpolated per
//! substep.

use super::SimError;
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;

/// A collision body: the triangles the cloth is tested against, posed by the positions of its
/// vertices per frame.
pub struct CollisionBody {
    /// The collision triangles in the rest pose (body units).
    mesh: TriMesh,
}

impl CollisionBody {
    /// The whole of `body`.
    pub fn whole(body: &TriMesh) -> Self {
        Self { mesh: body.clone() }
    }

    /// Collision triangles.
    pub fn n_faces(&self) -> usize {
        self.mesh.n_faces()
    }

    /// `body` (a posed body's vertices, body units) once its count is checked.
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] when `body` does not have the body's vertex count.
    pub(crate) fn check<'a>(&self, body: &'a [Vec3]) -> Result<&'a [Vec3], SimError> {
        if body.len() != self.mesh.n_vertices() {
            return Err(SimError::LengthMismatch {
                what: "posed body vertices",
                expected: self.mesh.n_vertices(),
                got: body.len(),
            });
        }
        Ok(body)
    }

    /// The collision mesh at `positions` (collision vertices) and its query.
    pub(crate) fn posed(&self, positions: Vec<Vec3>) -> Result<(TriMesh, SurfaceQuery), SimError> {
        let mesh = self.mesh.with_positions(positions)?;
        let query = SurfaceQuery::new(&mesh)?;
        Ok((mesh, query))
    }
}
