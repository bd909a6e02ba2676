//! The body the cloth collides with: a fixed triangulation (the whole body, or the part of it near
//! the garment) posed per frame and interpolated per substep.

use super::SimError;
use crate::math::Vec3;
use crate::mesh::submesh::extract_faces;
use crate::mesh::{FaceId, TriMesh};
use crate::query::SurfaceQuery;

/// A collision body: the triangles the cloth is tested against and the map from the posed
/// body's vertices to them.
pub struct CollisionBody {
    /// The collision triangles in the rest pose (body units).
    mesh: TriMesh,
    /// For each collision vertex, the body vertex it is (`None`: the whole body, same ids).
    parent: Option<Vec<u32>>,
    /// Vertices of the posed bodies this body is given.
    n_body_vertices: usize,
}

impl CollisionBody {
    /// The whole of `body`.
    pub fn whole(body: &TriMesh) -> Self {
        Self {
            mesh: body.clone(),
            parent: None,
            n_body_vertices: body.n_vertices(),
        }
    }

    /// The faces of `body` with a corner within `radius` (body units) of a point of `near`
    /// (typically the garment's rest shape), or the whole body when that is every face. Keeping
    /// the body's far parts out makes each substep's query cheaper; a radius larger than the
    /// garment's reach keeps every face it can touch.
    ///
    /// # Errors
    /// [`SimError::Body`] when the kept faces do not form a valid mesh (none kept:
    /// [`SimError::InvalidOption`]).
    pub fn near(body: &TriMesh, near: &[Vec3], radius: f64) -> Result<Self, SimError> {
        if near.is_empty() {
            return Err(SimError::InvalidOption(
                "no garment points to keep the body near".into(),
            ));
        }
        let positions = body.positions.as_slice();
        let nearest = crate::lines::nearest_indices(positions, near)
            .map_err(|e| SimError::InvalidOption(e.to_string()))?;
        let close: Vec<bool> = positions
            .iter()
            .zip(&nearest)
            .map(|(p, &i)| (p - near[i]).norm() <= radius)
            .collect();
        let faces: Vec<FaceId> = body
            .connectivity
            .faces()
            .filter(|&f| {
                body.connectivity
                    .face_vertices(f)
                    .iter()
                    .any(|v| close[v.idx()])
            })
            .collect();
        if faces.is_empty() {
            return Err(SimError::InvalidOption(format!(
                "no body face is within {radius} of the garment"
            )));
        }
        if faces.len() == body.n_faces() {
            return Ok(Self::whole(body));
        }
        let sub = extract_faces(body, &faces)?;
        Ok(Self {
            mesh: sub.mesh,
            parent: Some(sub.vertex_parent.as_slice().iter().map(|v| v.0).collect()),
            n_body_vertices: body.n_vertices(),
        })
    }

    /// Collision triangles.
    pub fn n_faces(&self) -> usize {
        self.mesh.n_faces()
    }

    /// The collision vertices of a posed body (all its vertices, body units).
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] when `body` does not have the body's vertex count.
    pub(crate) fn gather(&self, body: &[Vec3]) -> Result<Vec<Vec3>, SimError> {
        if body.len() != self.n_body_vertices {
            return Err(SimError::LengthMismatch {
                what: "posed body vertices",
                expected: self.n_body_vertices,
                got: body.len(),
            });
        }
        Ok(match &self.parent {
            None => body.to_vec(),
            Some(parent) => parent.iter().map(|&v| body[v as usize]).collect(),
        })
    }

    /// The collision mesh at `positions` (collision vertices) and its query.
    pub(crate) fn posed(&self, positions: Vec<Vec3>) -> Result<(TriMesh, SurfaceQuery), SimError> {
        let mesh = self.mesh.with_positions(positions)?;
        let query = SurfaceQuery::new(&mesh)?;
        Ok((mesh, query))
    }
}
