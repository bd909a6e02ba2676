//! Geometry computed on demand from a [`TriMesh`]: lengths, areas, angles, normals, bounds.
//!
//! All functions are plain, allocate their output, and run in parallel over elements with rayon.

use rayon::prelude::*;

use super::ids::{EdgeData, FaceData, FaceId, VertexData};
use super::TriMesh;
use crate::math::Vec3;

/// Length of each edge. O(E).
pub fn edge_lengths(mesh: &TriMesh) -> EdgeData<f64> {
    let c = &mesh.connectivity;
    EdgeData::new(
        (0..c.n_edges() as u32)
            .into_par_iter()
            .map(|e| {
                let [a, b] = c.edge_vertices(super::EdgeId(e));
                (mesh.positions[a] - mesh.positions[b]).norm()
            })
            .collect(),
    )
}

/// Unnormalized normal of a triangle `(b - a) x (c - a)`: its length is twice the area.
#[inline(always)]
pub fn triangle_area_vector(p: &[Vec3; 3]) -> Vec3 {
    (p[1] - p[0]).cross(&(p[2] - p[0]))
}

/// Area of each face. O(F).
pub fn face_areas(mesh: &TriMesh) -> FaceData<f64> {
    FaceData::new(
        (0..mesh.n_faces() as u32)
            .into_par_iter()
            .map(|f| 0.5 * triangle_area_vector(&mesh.face_points(FaceId(f))).norm())
            .collect(),
    )
}

/// Unit normal of each face (right-hand rule on its counter-clockwise corners). O(F).
pub fn face_normals(mesh: &TriMesh) -> FaceData<Vec3> {
    FaceData::new(
        (0..mesh.n_faces() as u32)
            .into_par_iter()
            .map(|f| triangle_area_vector(&mesh.face_points(FaceId(f))).normalize())
            .collect(),
    )
}

/// Interior angle of each corner, in radians: entry `[k]` of face `f` is the angle at its corner `k`.
pub fn corner_angles(mesh: &TriMesh) -> FaceData<[f64; 3]> {
    FaceData::new(
        (0..mesh.n_faces() as u32)
            .into_par_iter()
            .map(|f| triangle_angles(&mesh.face_points(FaceId(f))))
            .collect(),
    )
}

/// The three interior angles of a triangle, computed with `atan2(|u x v|, u . v)` (accurate for
/// needle triangles, unlike `acos`).
#[inline]
pub fn triangle_angles(p: &[Vec3; 3]) -> [f64; 3] {
    let angle = |a: Vec3, b: Vec3, c: Vec3| {
        let u = b - a;
        let v = c - a;
        u.cross(&v).norm().atan2(u.dot(&v))
    };
    [
        angle(p[0], p[1], p[2]),
        angle(p[1], p[2], p[0]),
        angle(p[2], p[0], p[1]),
    ]
}

/// How face normals are weighted in a vertex normal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NormalWeighting {
    /// By the face's interior angle at the vertex (Thürmer-Wüthrich; libigl's `ANGLE`). The default.
    #[default]
    Angle,
    /// By face area (libigl's `AREA`, also its `DEFAULT`).
    Area,
    /// Every face counts the same (libigl's `UNIFORM`).
    Uniform,
}

/// Unit vertex normals: the weighted sum of the unit normals of the faces around each vertex,
/// normalized. O(V + F).
pub fn vertex_normals(mesh: &TriMesh, weighting: NormalWeighting) -> VertexData<Vec3> {
    let c = &mesh.connectivity;
    let face_terms: Vec<[Vec3; 3]> = (0..mesh.n_faces() as u32)
        .into_par_iter()
        .map(|f| {
            let p = mesh.face_points(FaceId(f));
            let area_vec = triangle_area_vector(&p);
            let unit = area_vec.normalize();
            match weighting {
                NormalWeighting::Angle => triangle_angles(&p).map(|a| unit * a),
                NormalWeighting::Area => [area_vec * 0.5; 3],
                NormalWeighting::Uniform => [unit; 3],
            }
        })
        .collect();
    VertexData::new(
        (0..mesh.n_vertices() as u32)
            .into_par_iter()
            .map(|v| {
                let v = super::VertexId(v);
                let mut n = Vec3::zeros();
                for h in c.outgoing(v) {
                    if let Some(f) = c.face(h) {
                        // The corner of `f` at `v`: `h` leaves `v`, and face_halfedge(f) leaves corner 0.
                        let corner = c
                            .face_halfedges(f)
                            .iter()
                            .position(|&g| g == h)
                            .unwrap_or(0);
                        n += face_terms[f.idx()][corner];
                    }
                }
                n.normalize()
            })
            .collect(),
    )
}

/// An axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest coordinates.
    pub min: Vec3,
    /// Largest coordinates.
    pub max: Vec3,
}

impl Aabb {
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).norm()
    }
    /// Size along each axis.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
    /// Centre point.
    pub fn center(&self) -> Vec3 {
        0.5 * (self.max + self.min)
    }
    /// The box of a set of points; `None` when empty.
    pub fn of_points(points: &[Vec3]) -> Option<Self> {
        let first = *points.first()?;
        Some(points.iter().fold(
            Self {
                min: first,
                max: first,
            },
            |b, p| Self {
                min: b.min.inf(p),
                max: b.max.sup(p),
            },
        ))
    }
}

/// The bounding box of the vertex positions.
pub fn bounding_box(mesh: &TriMesh) -> Aabb {
    // A built mesh has at least one vertex.
    Aabb::of_points(mesh.positions.as_slice()).unwrap_or(Aabb {
        min: Vec3::zeros(),
        max: Vec3::zeros(),
    })
}
