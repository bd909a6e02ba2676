//! The body the cloth collides with: a fixed triangulation posed per frame and interpolated per
//! substep, and the region of it near the cloth that the substeps query.

use super::grid::CellGrid;
use super::SimError;
use crate::math::Vec3;
use crate::mesh::{FaceId, SurfacePoint, TriMesh};
use crate::query::{across_faces, SurfaceQuery};

/// Marks a body face outside the region.
const OUTSIDE: u32 = u32::MAX;

/// A collision body: the triangles the cloth is tested against, posed by the positions of its
/// vertices per frame.
pub struct CollisionBody {
    /// The collision triangles in the rest pose (body units).
    mesh: TriMesh,
    /// Each face's corners, in the mesh's face order.
    corners: Vec<[u32; 3]>,
    /// Each face's neighbours across its edges (the query's corner-pair order).
    across: Vec<[Option<u32>; 3]>,
    /// Faces around each vertex: `vertex_faces[face_ptr[v]..face_ptr[v + 1]]`.
    face_ptr: Vec<usize>,
    vertex_faces: Vec<u32>,
}

impl CollisionBody {
    /// The whole of `body`.
    pub fn whole(body: &TriMesh) -> Self {
        let corners = body.triangle_indices();
        let mut face_ptr = vec![0usize; body.n_vertices() + 1];
        for c in &corners {
            for &v in c {
                face_ptr[v as usize + 1] += 1;
            }
        }
        for v in 0..body.n_vertices() {
            face_ptr[v + 1] += face_ptr[v];
        }
        let mut fill = face_ptr.clone();
        let mut vertex_faces = vec![0u32; face_ptr[body.n_vertices()]];
        for (f, c) in corners.iter().enumerate() {
            for &v in c {
                vertex_faces[fill[v as usize]] = f as u32;
                fill[v as usize] += 1;
            }
        }
        Self {
            mesh: body.clone(),
            across: across_faces(body),
            corners,
            face_ptr,
            vertex_faces,
        }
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

    /// The position of the body point `p` (a body face and its weights) when the body's vertices
    /// are at `pose`.
    pub(crate) fn point(&self, pose: &[Vec3], p: &SurfacePoint) -> Vec3 {
        let c = self.corners[p.face.idx()];
        pose[c[0] as usize] * p.bary[0]
            + pose[c[1] as usize] * p.bary[1]
            + pose[c[2] as usize] * p.bary[2]
    }

    /// The unit normal of body face `f` when the body's vertices are at `pose` (`None` when the
    /// face has no area there).
    pub(crate) fn face_normal(&self, pose: &[Vec3], f: FaceId) -> Option<Vec3> {
        let [a, b, c] = self.corners.get(f.idx())?.map(|v| pose[v as usize]);
        (b - a).cross(&(c - a)).try_normalize(1e-300)
    }

    /// The faces of the body at `pose` (every vertex, metres) that come within `reach` of a point
    /// of `near`, and the faces around their vertices, as a [`Region`]: every body point outside it
    /// is farther than `reach` from every point of `near`, and the region's pseudonormals are the
    /// whole body's at every feature within `reach` of `near`. O(V log n + F) for `n` points.
    ///
    /// # Errors
    /// [`SimError::Query`] should the region's query fail to build.
    pub(crate) fn region(
        &self,
        pose: &[Vec3],
        near: &[Vec3],
        reach: f64,
    ) -> Result<Region, SimError> {
        let longest = self
            .corners
            .iter()
            .flat_map(|c| (0..3).map(move |k| (c[k], c[(k + 1) % 3])))
            .map(|(a, b)| (pose[a as usize] - pose[b as usize]).norm())
            .fold(0.0, f64::max);
        // A face point is within `longest` of each of its corners: a face with no corner within
        // `radius` of `near` has no point within `reach` of it.
        let radius = reach + longest;
        let mut in_face = vec![false; self.corners.len()];
        if let Some(bounds) = crate::mesh::geometry::Aabb::of_points(near) {
            let grid = CellGrid::new(near, radius);
            let (lo, hi) = (
                bounds.min.add_scalar(-radius),
                bounds.max.add_scalar(radius),
            );
            let r2 = radius * radius;
            for (v, p) in pose.iter().enumerate() {
                if (0..3).any(|a| p[a] < lo[a] || p[a] > hi[a]) {
                    continue;
                }
                if grid.any_near(p, |j| (near[j] - p).norm_squared() <= r2) {
                    for &f in &self.vertex_faces[self.face_ptr[v]..self.face_ptr[v + 1]] {
                        in_face[f as usize] = true;
                    }
                }
            }
        }
        let mut face_of = vec![OUTSIDE; self.corners.len()];
        let mut faces = Vec::new();
        for (f, _) in in_face.iter().enumerate().filter(|(_, &on)| on) {
            face_of[f] = faces.len() as u32;
            faces.push(f as u32);
        }
        let mut vertex_of = vec![OUTSIDE; pose.len()];
        let mut vertices = Vec::new();
        for &f in &faces {
            for &v in &self.corners[f as usize] {
                if vertex_of[v as usize] == OUTSIDE {
                    vertex_of[v as usize] = 0;
                }
            }
        }
        for (v, slot) in vertex_of.iter_mut().enumerate() {
            if *slot != OUTSIDE {
                *slot = vertices.len() as u32;
                vertices.push(v as u32);
            }
        }
        let corners: Vec<[u32; 3]> = faces
            .iter()
            .map(|&f| self.corners[f as usize].map(|v| vertex_of[v as usize]))
            .collect();
        let across = faces
            .iter()
            .map(|&f| {
                self.across[f as usize].map(|g| {
                    g.and_then(|g| (face_of[g as usize] != OUTSIDE).then(|| face_of[g as usize]))
                })
            })
            .collect();
        let positions: Vec<Vec3> = vertices.iter().map(|&v| pose[v as usize]).collect();
        let query = if faces.is_empty() {
            None
        } else {
            Some(SurfaceQuery::from_parts(&positions, corners, across)?)
        };
        Ok(Region {
            faces,
            vertices,
            face_of,
            query,
            reach,
            anchor: near.to_vec(),
            positions,
        })
    }
}

/// The part of a [`CollisionBody`] near the cloth (see [`CollisionBody::region`]), with its query
/// and what it was chosen for.
pub(crate) struct Region {
    /// Body face of each region face.
    faces: Vec<u32>,
    /// Body vertex of each region vertex.
    vertices: Vec<u32>,
    /// Region face of each body face ([`OUTSIDE`] for none).
    face_of: Vec<u32>,
    /// The region's query (`None`: no body face near the cloth).
    query: Option<SurfaceQuery>,
    /// The distance it covers around `anchor`, metres.
    pub reach: f64,
    /// The cloth's positions it was chosen for, metres.
    pub anchor: Vec<Vec3>,
    /// Region vertex positions of the last refit.
    positions: Vec<Vec3>,
}

impl Region {
    /// Moves the region to `pose` (every body vertex, metres).
    pub fn refit(&mut self, pose: &[Vec3]) {
        for (p, &v) in self.positions.iter_mut().zip(&self.vertices) {
            *p = pose[v as usize];
        }
        if let Some(q) = &mut self.query {
            q.refit_points(&self.positions);
        }
    }

    /// The query, `None` when no body face is near.
    pub fn query(&self) -> Option<&SurfaceQuery> {
        self.query.as_ref()
    }

    /// The body face of region face `f`.
    pub fn body_face(&self, f: FaceId) -> FaceId {
        FaceId(self.faces[f.idx()])
    }

    /// The region face of body face `f`, if it is in the region.
    pub fn region_face(&self, f: FaceId) -> Option<FaceId> {
        let r = *self.face_of.get(f.idx())?;
        (r != OUTSIDE).then_some(FaceId(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// For points within the reach of a region, the region's signed distances are the whole
    /// body's: the same distance and the same sign.
    #[test]
    fn a_region_answers_as_the_whole_body_within_its_reach() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/makehuman/body_apose.obj");
        let body = crate::io::read_trimesh(&path).expect("the bundled body reads");
        let collision = CollisionBody::whole(&body);
        let pose: Vec<Vec3> = body.positions.as_slice().iter().map(|p| p * 0.1).collect();
        let whole = SurfaceQuery::from_parts(&pose, body.triangle_indices(), across_faces(&body))
            .expect("the whole body's query");
        let mut rng = SplitMix64::new(4);
        // "Cloth" points around the hips and thighs, up to 8 cm off the surface either way.
        let mut near = Vec::new();
        while near.len() < 400 {
            let v = rng.below(pose.len() as u64) as usize;
            let p = pose[v];
            if (0.75..1.05).contains(&p.y) {
                near.push(p + rng.unit_vector() * rng.range(0.0, 0.08));
            }
        }
        let reach = 0.06;
        let region = collision.region(&pose, &near, reach).expect("a region");
        let query = region.query().expect("faces near the hips");
        assert!(
            region.faces.len() < body.n_faces() / 2,
            "the region is a part"
        );
        let mut checked = 0;
        for p in &near {
            for _ in 0..5 {
                let q = p + rng.unit_vector() * rng.range(0.0, reach);
                let a = whole.signed_distance(q).expect("finite");
                let b = query.signed_distance(q).expect("finite");
                if a.closest.distance > reach - (q - p).norm() {
                    continue;
                }
                checked += 1;
                assert!(
                    (a.signed_distance - b.signed_distance).abs() < 1e-12,
                    "{a:?} {b:?}"
                );
            }
        }
        assert!(checked > 500, "{checked} points checked");
    }
}
