//! Midpoint 1-to-4 subdivision (libigl `upsample`).

use super::ids::FaceId;
use super::polygons::Polygons;
use super::{build, BuildOptions, MeshError, TriMesh};

/// Splits every triangle into four at its edge midpoints, `levels` times. Original vertices keep their
/// ids and positions; the vertex of edge `e` gets id `V + e`. Each triangle `(a, b, c)` with midpoints
/// `ab, bc, ca` becomes `(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)` in that order.
///
/// One level maps `(V, E, F)` to `(V + E, 2E + 3F, 4F)`. The error case is unreachable for a valid
/// input (kept so no panic can come from here).
///
/// # Errors
///
/// A [`MeshError`] of rebuilding a subdivided level; unreachable for a valid input (kept so no
/// panic can come from here).
pub fn upsample(mesh: &TriMesh, levels: usize) -> Result<TriMesh, MeshError> {
    let mut current = mesh.clone();
    for _ in 0..levels {
        current = upsample_once(&current)?;
    }
    Ok(current)
}

fn upsample_once(mesh: &TriMesh) -> Result<TriMesh, MeshError> {
    let c = &mesh.connectivity;
    let n = c.n_vertices() as u32;
    let mut positions = Vec::with_capacity(c.n_vertices() + c.n_edges());
    positions.extend_from_slice(mesh.positions.as_slice());
    for e in c.edges() {
        let [a, b] = c.edge_vertices(e);
        positions.push(0.5 * (mesh.positions[a] + mesh.positions[b]));
    }
    let mut polys = Polygons::with_capacity(4 * c.n_faces(), 12 * c.n_faces());
    for f in 0..c.n_faces() {
        let f = FaceId::from_idx(f);
        let [a, b, cc] = c.face_vertices(f).map(|v| v.0);
        let [hab, hbc, hca] = c.face_halfedges(f);
        let ab = n + hab.edge().0;
        let bc = n + hbc.edge().0;
        let ca = n + hca.edge().0;
        polys.push(&[a, ab, ca]);
        polys.push(&[ab, b, bc]);
        polys.push(&[ca, bc, cc]);
        polys.push(&[ab, bc, ca]);
    }
    Ok(build(positions, &polys, BuildOptions::default())?.mesh)
}
