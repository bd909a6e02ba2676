//! Sub-meshes cut from a face subset.

use super::error::MeshError;
use super::ids::{FaceId, VertexData, VertexId};
use super::polygons::Polygons;
use super::{build, BuildOptions, TriMesh};

/// A mesh cut from a parent, with the maps back to the parent's elements.
#[derive(Clone, Debug)]
pub struct SubMesh {
    /// The extracted mesh, vertices numbered in increasing parent id order.
    pub mesh: TriMesh,
    /// For each sub-mesh vertex, the parent vertex.
    pub vertex_parent: VertexData<VertexId>,
    /// For each sub-mesh face, the parent face.
    pub face_parent: Vec<FaceId>,
}

/// Extracts the faces `faces` of `mesh` (duplicates ignored, order kept) as a new mesh. O(V + F).
///
/// # Errors
///
/// Fails with the [`MeshError`] of the result when it is not a valid mesh on its own (e.g. two
/// regions touching at a single vertex form a bow-tie), with ids naming the sub-mesh's elements, or
/// with [`MeshError::IndexOutOfRange`] when a face id is out of range.
pub fn extract_faces(mesh: &TriMesh, faces: &[FaceId]) -> Result<SubMesh, MeshError> {
    let c = &mesh.connectivity;
    let mut taken = vec![false; c.n_faces()];
    let mut face_parent = Vec::with_capacity(faces.len());
    for (i, &f) in faces.iter().enumerate() {
        if f.idx() >= c.n_faces() {
            return Err(MeshError::IndexOutOfRange {
                face: FaceId::from_idx(i),
                corner: 0,
                index: i64::from(f.0),
                vertex_count: c.n_faces(),
                one_based: false,
            });
        }
        if !std::mem::replace(&mut taken[f.idx()], true) {
            face_parent.push(f);
        }
    }
    let mut new_id = vec![u32::MAX; c.n_vertices()];
    for &f in &face_parent {
        for v in c.face_vertices(f) {
            new_id[v.idx()] = 0;
        }
    }
    let mut vertex_parent = Vec::new();
    for (v, id) in new_id.iter_mut().enumerate() {
        if *id == 0 {
            *id = vertex_parent.len() as u32;
            vertex_parent.push(VertexId::from_idx(v));
        }
    }
    let positions = vertex_parent.iter().map(|&v| mesh.positions[v]).collect();
    let mut polys = Polygons::with_capacity(face_parent.len(), 3 * face_parent.len());
    for &f in &face_parent {
        polys.push(&c.face_vertices(f).map(|v| new_id[v.idx()]));
    }
    let built = build(positions, &polys, BuildOptions::default())?;
    Ok(SubMesh {
        mesh: built.mesh,
        vertex_parent: VertexData::new(vertex_parent),
        face_parent,
    })
}
