//! Signed distance: the closest point plus a sign from angle-weighted pseudonormals
//! (Baerentzen-Aanaes 2005) or from the winding number.

use parry3d_f64::shape::TrianglePointLocation;
use rayon::prelude::*;

use super::{check_finite, Closest, QueryError, SurfaceQuery};
use crate::math::Vec3;
use crate::mesh::geometry::{triangle_angles, triangle_area_vector};
use crate::mesh::{FaceId, TriMesh};

/// How [`SurfaceQuery::signed_distance_with`] decides inside from outside.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SignMethod {
    /// The sign of `(p - c) . n`, `n` the angle-weighted pseudonormal of the closest feature.
    /// Exact for closed, consistently oriented meshes; O(log F). The default.
    #[default]
    Pseudonormal,
    /// Inside when the generalized winding number exceeds 1/2. Degrades gracefully on open meshes
    /// (holes, missing caps); O(F) per query.
    WindingNumber,
}

/// A signed distance with its closest point and gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signed {
    /// The closest surface point.
    pub closest: Closest,
    /// `closest.distance`, negative inside, in mesh units.
    pub signed_distance: f64,
    /// Unit gradient `d(signed_distance)/dp`: the outward direction in which the signed distance
    /// grows, `±(p - c) / |p - c|`. For points on the surface (distance below 1e-12 of the
    /// bounding-box diagonal) it is the closest feature's outward pseudonormal. The gradient is
    /// discontinuous on the medial axis (points with two closest points).
    pub normal: Vec3,
}

/// Unit angle-weighted pseudonormals (Baerentzen-Aanaes 2005) of every face, edge and vertex.
pub(super) struct Pseudonormals {
    /// Unit normal of each face.
    face: Vec<Vec3>,
    /// Per face, the pseudonormals of its edges in parry's order: corners (0,1), (1,2), (0,2).
    /// An interior edge's is the normalized sum of its two faces' normals; a boundary edge's is
    /// its one face's normal.
    edge: Vec<[Vec3; 3]>,
    /// Per vertex, the normalized sum of its faces' normals weighted by the corner angle.
    vertex: Vec<Vec3>,
    /// Per face, the face across each of its edges in parry's order (`None` on a boundary).
    across: Vec<[Option<u32>; 3]>,
    /// Per face, its corner vertices.
    corners: Vec<[u32; 3]>,
}

/// For each face of `mesh`, the face across each of its edges in parry's corner-pair order
/// `(0, 1), (1, 2), (0, 2)` (`None` on a boundary). O(F).
pub(crate) fn across_faces(mesh: &TriMesh) -> Vec<[Option<u32>; 3]> {
    let c = &mesh.connectivity;
    c.faces()
        .map(|f| {
            let v = c.face_vertices(f);
            let halfedges = c.face_halfedges(f);
            [(0, 1), (1, 2), (0, 2)].map(|(i, j)| {
                let h = halfedges
                    .into_iter()
                    .find(|&h| {
                        let ends = (c.tail(h), c.head(h));
                        ends == (v[i], v[j]) || ends == (v[j], v[i])
                    })
                    .expect("the three half-edges of a face run along its three corner pairs");
                c.face(h.twin()).map(|g| g.0)
            })
        })
        .collect()
}

impl Pseudonormals {
    /// The pseudonormals of the triangles `corners` on `positions`, `across` giving the face
    /// across each edge in parry's order (`None` on a boundary). O(V + F).
    pub(super) fn from_parts(
        positions: &[Vec3],
        corners: Vec<[u32; 3]>,
        across: Vec<[Option<u32>; 3]>,
    ) -> Self {
        let n = corners.len();
        let mut this = Self {
            corners,
            face: vec![Vec3::zeros(); n],
            edge: vec![[Vec3::zeros(); 3]; n],
            vertex: vec![Vec3::zeros(); positions.len()],
            across,
        };
        this.recompute(positions);
        this
    }

    /// Recomputes every pseudonormal for new `positions` of the vertices they were made for.
    /// O(V + F).
    pub(super) fn recompute(&mut self, positions: &[Vec3]) {
        let p = positions;
        let corners = &self.corners;
        // Per face in parallel (each writes its own slot): the unit normal (a face posed flat
        // keeps its last one rather than becoming NaN) and the corner angles.
        let angles: Vec<[f64; 3]> = self
            .face
            .par_iter_mut()
            .zip(corners.par_iter())
            .map(|(n, c)| {
                let t = c.map(|v| p[v as usize]);
                if let Some(u) = triangle_area_vector(&t).try_normalize(1e-300) {
                    *n = u;
                }
                triangle_angles(&t)
            })
            .collect();
        let face = &self.face;
        self.edge
            .par_iter_mut()
            .zip(self.across.par_iter())
            .zip(face.par_iter())
            .for_each(|((e, across), n)| {
                for k in 0..3 {
                    let other = across[k].map_or(*n, |g| face[g as usize]);
                    // Two faces folded flat onto each other have opposite normals; keep this one's.
                    e[k] = (n + other).try_normalize(1e-12).unwrap_or(*n);
                }
            });
        let mut any = vec![Vec3::zeros(); self.vertex.len()];
        self.vertex.iter_mut().for_each(|v| *v = Vec3::zeros());
        for ((c, a), n) in corners.iter().zip(&angles).zip(face) {
            for k in 0..3 {
                self.vertex[c[k] as usize] += n * a[k];
                any[c[k] as usize] = *n;
            }
        }
        // Every vertex of a TriMesh has a face; a cancelling sum (a pinched cone) falls back to
        // one of its face normals.
        for (v, a) in self.vertex.iter_mut().zip(&any) {
            *v = v.try_normalize(1e-12).unwrap_or(*a);
        }
    }
}

impl SurfaceQuery {
    /// The signed distance from `p` to the surface, negative inside, with the pseudonormal sign
    /// ([`SignMethod::Pseudonormal`]; see the module docs for when it is reliable). O(log F).
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] (index 0) when `p` is not finite.
    pub fn signed_distance(&self, p: Vec3) -> Result<Signed, QueryError> {
        self.signed_distance_with(p, SignMethod::Pseudonormal)
    }

    /// [`Self::signed_distance`] with a chosen [`SignMethod`].
    ///
    /// # Errors
    ///
    /// [`QueryError::NonFinitePoint`] (index 0) when `p` is not finite.
    pub fn signed_distance_with(&self, p: Vec3, method: SignMethod) -> Result<Signed, QueryError> {
        check_finite(&[p])?;
        self.signed_unchecked(p, method, None)
    }

    /// [`Self::signed_distance`] for many points, in parallel (rayon), in input order.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] naming the first bad point's index.
    pub fn signed_distances(&self, ps: &[Vec3]) -> Result<Vec<Signed>, QueryError> {
        self.signed_distances_with(ps, SignMethod::Pseudonormal)
    }

    /// [`Self::signed_distances`] with a chosen [`SignMethod`].
    ///
    /// # Errors
    ///
    /// [`QueryError::NonFinitePoint`] naming the first bad point's index.
    pub fn signed_distances_with(
        &self,
        ps: &[Vec3],
        method: SignMethod,
    ) -> Result<Vec<Signed>, QueryError> {
        check_finite(ps)?;
        ps.par_iter()
            .map(|&p| self.signed_unchecked(p, method, None))
            .collect()
    }

    /// [`Self::signed_distances`] with a hinted nearby face per point (see
    /// [`Self::closest_points_hinted`]: same answers, faster when the hints are good).
    ///
    /// # Errors
    ///
    /// [`QueryError::NonFinitePoint`] naming the first bad point's index, [`QueryError::HintCount`]
    /// when `hints` and `ps` differ in length.
    pub fn signed_distances_hinted(
        &self,
        ps: &[Vec3],
        hints: &[Option<FaceId>],
    ) -> Result<Vec<Signed>, QueryError> {
        check_finite(ps)?;
        super::closest::check_hints(ps, hints)?;
        ps.par_iter()
            .zip(hints)
            .map(|(&p, h)| self.signed_unchecked(p, SignMethod::Pseudonormal, *h))
            .collect()
    }

    /// The outward pseudonormal of the feature of triangle `triangle` at `location`.
    fn feature_pseudonormal(&self, triangle: u32, location: TrianglePointLocation) -> Vec3 {
        let t = triangle as usize;
        let n = &self.pseudonormals;
        match location {
            TrianglePointLocation::OnVertex(i) => n.vertex[self.corners[t][i as usize] as usize],
            TrianglePointLocation::OnEdge(i, _) => n.edge[t][i as usize],
            TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => n.face[t],
        }
    }

    /// The signed distance of a finite point.
    fn signed_unchecked(
        &self,
        p: Vec3,
        method: SignMethod,
        hint: Option<FaceId>,
    ) -> Result<Signed, QueryError> {
        let (closest, triangle, location) = self.closest_located(p, hint);
        let pseudonormal = self.feature_pseudonormal(triangle, location);
        let offset = p - closest.position;
        let inside = match method {
            SignMethod::Pseudonormal => offset.dot(&pseudonormal) < 0.0,
            SignMethod::WindingNumber => self.winding_number(p)? > 0.5,
        };
        let sign = if inside { -1.0 } else { 1.0 };
        let normal = if closest.distance > self.on_surface {
            offset * (sign / closest.distance)
        } else {
            pseudonormal
        };
        Ok(Signed {
            closest,
            signed_distance: sign * closest.distance,
            normal,
        })
    }
}
