//! Triangle meshes: typed ids, half-edge connectivity, validated construction, geometry queries,
//! the cotangent Laplacian and mass matrices, sub-meshes and subdivision.
//!
//! Conventions: faces are counter-clockwise seen from outside; ids are 0-based; positions are `f64`
//! in the caller's units (the bundled body is in decimetres, Y up).

mod build;
mod error;
pub mod geometry;
mod halfedge;
mod ids;
mod laplacian;
mod mass;
mod polygons;
mod sample;
pub mod subdivide;
pub mod submesh;
mod surface_point;
pub mod topology;

use crate::math::first_non_finite;

pub use build::ZERO_AREA_RATIO;
pub use build::{build, diagnose, BuildOptions, Built, Policy};
pub use error::MeshError;
pub use halfedge::HalfedgeMesh;
pub use halfedge::Outgoing;
pub use ids::{EdgeData, EdgeId, FaceData, FaceId, HalfedgeId, VertexData, VertexId};
pub use laplacian::cotan_laplacian;
pub use laplacian::{half_cotan_at, halfedge_cotan_weight, halfedge_half_cotan};
pub use mass::vertex_masses;
pub use mass::{mass_matrix, MassKind};
pub use polygons::triangulate_polygon;
pub use polygons::Polygons;
pub use sample::{sample_surface, AreaSampler, SurfaceSample};
pub use surface_point::SurfacePoint;

use crate::math::Vec3;

/// A triangle mesh: connectivity and vertex positions, kept as two separate parts.
///
/// Built only through [`build()`] (or the file readers), so it is always manifold, consistently
/// oriented, with finite coordinates, no zero-area triangle and no unreferenced vertex.
#[derive(Clone, Debug)]
pub struct TriMesh {
    /// The half-edge connectivity.
    pub connectivity: HalfedgeMesh,
    /// Vertex positions, one per vertex.
    pub positions: VertexData<Vec3>,
}

impl TriMesh {
    /// Builds a mesh from triangles given as index triples (see [`build()`] for the checks).
    ///
    /// # Errors
    ///
    /// The [`MeshError`] of [`build()`] with the default (strict) options.
    pub fn from_triangles(positions: Vec<Vec3>, triangles: &[[u32; 3]]) -> Result<Self, MeshError> {
        Ok(build(
            positions,
            &Polygons::from_triangles(triangles),
            BuildOptions::default(),
        )?
        .mesh)
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.connectivity.n_vertices()
    }
    /// Number of triangles.
    pub fn n_faces(&self) -> usize {
        self.connectivity.n_faces()
    }
    /// Number of edges.
    pub fn n_edges(&self) -> usize {
        self.connectivity.n_edges()
    }
    /// The position of `v`.
    #[inline(always)]
    pub fn position(&self, v: VertexId) -> Vec3 {
        self.positions[v]
    }
    /// The three corner positions of `f`.
    #[inline]
    pub fn face_points(&self, f: FaceId) -> [Vec3; 3] {
        self.connectivity
            .face_vertices(f)
            .map(|v| self.positions[v])
    }
    /// Triangles as `u32` index triples, in face order.
    pub fn triangle_indices(&self) -> Vec<[u32; 3]> {
        self.connectivity
            .faces()
            .map(|f| self.connectivity.face_vertices(f).map(|v| v.0))
            .collect()
    }
    /// The same connectivity with new positions (e.g. a deformed pose).
    ///
    /// # Errors
    ///
    /// [`MeshError::LengthMismatch`] when `positions` does not have one entry per vertex,
    /// [`MeshError::NonFiniteCoordinate`] naming the first vertex with a NaN or infinite
    /// coordinate.
    pub fn with_positions(&self, positions: Vec<Vec3>) -> Result<Self, MeshError> {
        if positions.len() != self.n_vertices() {
            return Err(MeshError::LengthMismatch {
                what: "positions",
                got: positions.len(),
                expected: self.n_vertices(),
            });
        }
        if let Some((i, axis)) = first_non_finite(&positions) {
            return Err(MeshError::NonFiniteCoordinate {
                vertex: VertexId::from_idx(i),
                axis,
                value: positions[i][axis],
            });
        }
        Ok(Self {
            connectivity: self.connectivity.clone(),
            positions: VertexData::new(positions),
        })
    }
    /// Heap memory held by the mesh (connectivity and positions), in bytes.
    pub fn heap_bytes(&self) -> usize {
        self.connectivity.heap_bytes() + self.positions.0.capacity() * std::mem::size_of::<Vec3>()
    }
}
