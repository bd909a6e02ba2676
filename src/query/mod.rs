//! Closest points, signed distances and winding numbers on a triangle mesh: the "prior" surface a
//! garment is fitted to.
//!
//! [`SurfaceQuery`] copies what it needs from a [`TriMesh`] once (O(F log F)), then answers
//! - [`SurfaceQuery::closest_point`]: the nearest surface point as a [`SurfacePoint`] (face id in the
//!   mesh's [`FaceId`] numbering and barycentric weights in
//!   [`crate::mesh::HalfedgeMesh::face_vertices`] order), its position and distance. The bounding
//!   volume hierarchy is `parry3d-f64`'s (a maintained crate: binary AABB tree, best-first
//!   traversal, O(log F) expected per query); parry uses glam vectors, converted at this boundary.
//! - [`SurfaceQuery::signed_distance`]: distance with a sign, negative inside, and its gradient.
//!   The sign is Baerentzen-Aanaes (2005): the sign of `(p - c) . n` with `n` the angle-weighted
//!   pseudonormal of the feature (vertex, edge or face) that holds the closest point `c`.
//! - [`SurfaceQuery::winding_number`]: the generalized winding number (Jacobson et al. 2013), an
//!   exact O(F) sum of solid angles, for meshes with holes ([`SignMethod::WindingNumber`]).
//!
//! ## When the sign is reliable
//! The pseudonormal sign is exact (up to rounding) for a **closed, consistently oriented** mesh
//! (counter-clockwise seen from outside, as every darts [`TriMesh`] is oriented) without
//! self-intersections: every query point gets the sign of the side of the surface it lies on. On an
//! **open** mesh it tells which side of the *nearest sheet* the point is on (front = along the face
//! normals = positive); far from a hole that is usually what "outside" means, but near a hole the
//! sign flips across the hole's "lid" at no particular place. The winding number degrades more
//! gracefully on open meshes: it is 1 deep inside, 0 far outside and varies smoothly across holes,
//! so `w > 1/2` is a sensible inside test there, at O(F) per query.
//!
//! Positions and distances are in the mesh's units (the bundled body: decimetres).

mod closest;
mod error;
mod ray;
mod signed;
mod winding;

pub use closest::Closest;
pub use error::QueryError;
pub use ray::RayHit;
pub(crate) use signed::across_faces;
pub use signed::{SignMethod, Signed};

use parry3d_f64::shape::TriMesh as ParryTriMesh;

use crate::math::{first_non_finite, Vec3};
use crate::mesh::{geometry, FaceId, SurfacePoint, TriMesh};

/// A closest-point and signed-distance oracle for one triangle mesh (one pose).
///
/// Built once by [`SurfaceQuery::new`]; it owns copies of the positions and triangles, so the mesh
/// can be dropped or changed afterwards (build a new query for a new pose). `Sync`: queries may run
/// from many threads; the batch methods use rayon.
pub struct SurfaceQuery {
    /// parry's mesh with its AABB tree; triangle `i` is face `i` of the source mesh, with the same
    /// corner order.
    bvh: ParryTriMesh,
    /// Corner positions per face, in face order (for the winding number).
    triangles: Vec<[Vec3; 3]>,
    /// Corner vertex indices per face, in face order.
    corners: Vec<[u32; 3]>,
    /// Angle-weighted pseudonormals of faces, edges and vertices.
    pseudonormals: signed::Pseudonormals,
    /// Below this distance a point counts as on the surface and its gradient is the feature's
    /// pseudonormal: 1e-12 times the bounding-box diagonal.
    on_surface: f64,
}

impl SurfaceQuery {
    /// Builds the query structure for `mesh`: copies positions and triangles, builds parry's AABB
    /// tree and the pseudonormals. O(F log F) time, O(V + F) memory.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::EmptyMesh`] when the mesh has no face.
    pub fn new(mesh: &TriMesh) -> Result<Self, QueryError> {
        if mesh.n_faces() == 0 {
            return Err(QueryError::EmptyMesh);
        }
        Self::from_parts(
            mesh.positions.as_slice(),
            mesh.triangle_indices(),
            signed::across_faces(mesh),
        )
    }

    /// The query of the triangles `corners` (indices into `positions`, counter-clockwise seen from
    /// outside) with `across` the face across each edge in the corner-pair order `(0, 1), (1, 2),
    /// (0, 2)` (`None` on a boundary): a part of a mesh, whose pseudonormals are those of the part
    /// (exact at a vertex all of whose faces are in it, and at an edge whose two faces are). Every
    /// vertex must be a corner of some triangle.
    ///
    /// # Errors
    ///
    /// [`QueryError::EmptyMesh`] when there is no triangle.
    pub(crate) fn from_parts(
        positions: &[Vec3],
        corners: Vec<[u32; 3]>,
        across: Vec<[Option<u32>; 3]>,
    ) -> Result<Self, QueryError> {
        if corners.is_empty() {
            return Err(QueryError::EmptyMesh);
        }
        let vertices = positions.iter().map(|p| to_parry(*p)).collect();
        // With no flags, parry's only failure is an empty index list, excluded above.
        let bvh =
            ParryTriMesh::new(vertices, corners.clone()).map_err(|_| QueryError::EmptyMesh)?;
        let triangles = corners
            .iter()
            .map(|c| c.map(|v| positions[v as usize]))
            .collect();
        Ok(Self {
            bvh,
            triangles,
            pseudonormals: signed::Pseudonormals::from_parts(positions, corners.clone(), across),
            corners,
            on_surface: 1e-12 * diagonal(positions),
        })
    }

    /// Moves the surface to `mesh`'s positions, `mesh` having the connectivity this query was
    /// built for (the same mesh in another pose): parry's tree is refitted in place (its structure
    /// kept), the pseudonormals recomputed. O(V + F), against O(F log F) for [`SurfaceQuery::new`];
    /// queries stay exact, and slow down only as far as the pose loosens the tree's boxes.
    ///
    /// # Errors
    ///
    /// [`QueryError::RefitMismatch`] when `mesh` does not have the vertex and face counts of the
    /// query's mesh (the query is then unchanged).
    pub fn refit(&mut self, mesh: &TriMesh) -> Result<(), QueryError> {
        let (vertices, faces) = (self.bvh.vertices().len(), self.triangles.len());
        if mesh.n_faces() != faces || mesh.n_vertices() != vertices {
            return Err(QueryError::RefitMismatch {
                vertices,
                faces,
                got_vertices: mesh.n_vertices(),
                got_faces: mesh.n_faces(),
            });
        }
        self.refit_points(mesh.positions.as_slice());
        Ok(())
    }

    /// [`SurfaceQuery::refit`] to new positions of the vertices it was made of (as many as
    /// before; checked by the caller).
    pub(crate) fn refit_points(&mut self, positions: &[Vec3]) {
        let vertices: Vec<parry3d_f64::math::Vector> =
            positions.iter().map(|p| to_parry(*p)).collect();
        self.bvh.set_vertices(&vertices);
        for (t, c) in self.triangles.iter_mut().zip(&self.corners) {
            *t = c.map(|v| positions[v as usize]);
        }
        self.pseudonormals.recompute(positions);
        self.on_surface = 1e-12 * diagonal(positions);
    }

    /// Number of triangles.
    pub fn n_faces(&self) -> usize {
        self.triangles.len()
    }

    /// Unit normal of face `f` (right-handed in its corner order), `None` if out of range or
    /// degenerate.
    pub fn face_normal(&self, f: FaceId) -> Option<Vec3> {
        let [a, b, c] = *self.triangles.get(f.idx())?;
        (b - a).cross(&(c - a)).try_normalize(1e-300)
    }
}

/// The diagonal of the bounding box of `points` (0 for none).
fn diagonal(points: &[Vec3]) -> f64 {
    geometry::Aabb::of_points(points).map_or(0.0, |b| b.diagonal())
}

/// Fails with [`QueryError::NonFinitePoint`] naming the first point of `points` with a NaN or
/// infinite coordinate (by its index in `points`). O(n).
fn check_finite(points: &[Vec3]) -> Result<(), QueryError> {
    match first_non_finite(points) {
        None => Ok(()),
        Some((index, _)) => {
            let p = points[index];
            Err(QueryError::NonFinitePoint {
                index,
                point: [p.x, p.y, p.z],
            })
        }
    }
}

#[inline(always)]
fn to_parry(p: Vec3) -> parry3d_f64::math::Vector {
    parry3d_f64::math::Vector::new(p.x, p.y, p.z)
}

#[inline(always)]
fn from_parry(p: parry3d_f64::math::Vector) -> Vec3 {
    Vec3::new(p.x, p.y, p.z)
}

/// A surface point on face `face` with barycentric weights `bary` (made exactly non-negative and
/// summing to 1).
fn surface_point(face: u32, bary: [f64; 3]) -> SurfacePoint {
    let clamped = bary.map(|b| b.clamp(0.0, 1.0));
    let sum: f64 = clamped.iter().sum();
    SurfacePoint {
        face: FaceId(face),
        // A projection lies in its triangle, so at least one weight is >= 1/3 and the sum is > 0.
        bary: clamped.map(|b| b / sum),
    }
}
