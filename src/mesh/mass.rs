//! Lumped (diagonal) mass matrices, in libigl's `massmatrix` conventions.

use rayon::prelude::*;

use super::ids::{FaceId, VertexData};
use super::TriMesh;
use crate::linalg::{diagonal, SparseMatrix};

/// Which lumped mass matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MassKind {
    /// Each triangle gives a third of its area to each corner.
    Barycentric,
    /// Mixed Voronoi areas (Meyer et al. 2003), libigl's default for triangles: a non-obtuse triangle
    /// gives each corner its Voronoi region; an obtuse one gives half its area to the obtuse corner and a
    /// quarter to each other corner.
    #[default]
    Voronoi,
}

crate::names::named! {
    MassKind, "mass matrix type" {
        Voronoi = "voronoi": "Mixed Voronoi (libigl's default)",
        Barycentric = "barycentric": "A third of each triangle per corner",
    }
}

/// Per-corner masses of one triangle with corner points `p` (on a power-of-two rescaling where the
/// squares of its coordinates would overflow or underflow, so the masses are finite wherever the
/// area is).
fn triangle_masses(p: &[nalgebra::Vector3<f64>; 3], kind: MassKind) -> [f64; 3] {
    match super::geometry::rescaled_triangle(p) {
        None => plain_triangle_masses(p, kind),
        Some((q, k)) => plain_triangle_masses(&q, kind).map(|m| super::geometry::times_pow4(m, k)),
    }
}

fn plain_triangle_masses(p: &[nalgebra::Vector3<f64>; 3], kind: MassKind) -> [f64; 3] {
    let double_area = super::geometry::triangle_area_vector(p).norm();
    match kind {
        MassKind::Barycentric => [double_area / 6.0; 3],
        MassKind::Voronoi => {
            // l[i] is the length of the edge opposite corner i.
            let l = [
                (p[1] - p[2]).norm(),
                (p[2] - p[0]).norm(),
                (p[0] - p[1]).norm(),
            ];
            let cos = |i: usize| {
                let (j, k) = ((i + 1) % 3, (i + 2) % 3);
                (l[j] * l[j] + l[k] * l[k] - l[i] * l[i]) / (2.0 * l[j] * l[k])
            };
            let c = [cos(0), cos(1), cos(2)];
            if let Some(obtuse) = (0..3).find(|&i| c[i] < 0.0) {
                let mut m = [0.125 * double_area; 3];
                m[obtuse] = 0.25 * double_area;
                return m;
            }
            // Barycentric coordinates of the circumcentre, then the area of each corner's region.
            let b = [c[0] * l[0], c[1] * l[1], c[2] * l[2]];
            let sum = b[0] + b[1] + b[2];
            let partial = b.map(|x| x / sum * double_area * 0.5);
            [
                0.5 * (partial[1] + partial[2]),
                0.5 * (partial[2] + partial[0]),
                0.5 * (partial[0] + partial[1]),
            ]
        }
    }
}

/// The lumped mass of each vertex (the diagonal of [`mass_matrix`]). O(V + F).
pub fn vertex_masses(mesh: &TriMesh, kind: MassKind) -> VertexData<f64> {
    let c = &mesh.connectivity;
    let per_face: Vec<[f64; 3]> = (0..mesh.n_faces() as u32)
        .into_par_iter()
        .map(|f| triangle_masses(&mesh.face_points(FaceId(f)), kind))
        .collect();
    let mut m = vec![0.0; mesh.n_vertices()];
    for f in c.faces() {
        for (k, v) in c.face_vertices(f).iter().enumerate() {
            m[v.idx()] += per_face[f.idx()][k];
        }
    }
    VertexData::new(m)
}

/// The `V x V` diagonal mass matrix, as libigl's `massmatrix(V, F, type)`.
pub fn mass_matrix(mesh: &TriMesh, kind: MassKind) -> SparseMatrix {
    diagonal(vertex_masses(mesh, kind).as_slice())
}
