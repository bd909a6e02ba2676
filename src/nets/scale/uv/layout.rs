//! The UV layout of a body: the texture coordinates of each corner of each body triangle, in the
//! body [`TriMesh`]'s face order and corner order.
//!
//! [`UvLayout::from_obj`] reads them from an OBJ of the same body written with `f v/vt` corners
//! (`data/makehuman/body_apose_uv.obj` for the bundled body). Its polygons are split by darts' rule
//! ([`triangulate_polygon`], the one the body reader applies, on the body's positions) and each
//! triangle is matched to the body face with the same vertices in the same cyclic order, so the
//! file may list its polygons in any order and start them at any corner.

use std::collections::HashMap;
use std::path::Path;

use crate::io::{read_mesh_file, MeshFile};
use crate::mesh::topology::union_labels;
use crate::mesh::{triangulate_polygon, FaceId, TriMesh, VertexId};
use crate::nets::NetsError;

/// Relative tolerance on the file's vertex positions: `|p_file - p_body| <= POSITION_TOLERANCE * d`
/// with `d` the diagonal of the body's bounding box.
pub const POSITION_TOLERANCE: f64 = 1e-9;

/// Per body triangle, the UV coordinates `[u, v]` of its three corners (in the face's stored corner
/// order), with the body's face vertices and vertex count.
#[derive(Clone, Debug, PartialEq)]
pub struct UvLayout {
    corner_uv: Vec<[[f64; 2]; 3]>,
    triangles: Vec<[VertexId; 3]>,
    n_vertices: usize,
}

/// A triangle's vertices rotated to start at the lowest one, keeping the cyclic order.
fn cyclic_key(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

fn mismatch(path: &Path, line: Option<u32>, message: String) -> NetsError {
    NetsError::UvLayout {
        path: path.to_path_buf(),
        line: line.map(|l| l as usize),
        message,
    }
}

impl UvLayout {
    /// The layout from corner UVs given in memory, one entry per face of `body` in face order.
    ///
    /// # Errors
    ///
    /// [`NetsError::Shape`] when `corner_uv` does not have one entry per body face;
    /// [`NetsError::UvLayout`] naming the first face with a NaN or infinite coordinate.
    pub fn from_corner_uvs(
        corner_uv: Vec<[[f64; 2]; 3]>,
        body: &TriMesh,
    ) -> Result<Self, NetsError> {
        if corner_uv.len() != body.n_faces() {
            return Err(NetsError::Shape {
                what: "corner UVs (one [[u, v]; 3] per body face)".into(),
                expected: vec![body.n_faces(), 3, 2],
                got: vec![corner_uv.len(), 3, 2],
            });
        }
        if let Some(f) = corner_uv
            .iter()
            .position(|c| c.iter().flatten().any(|x| !x.is_finite()))
        {
            return Err(mismatch(
                Path::new(""),
                None,
                format!(
                    "face {} has a non-finite UV coordinate",
                    FaceId::from_idx(f)
                ),
            ));
        }
        Ok(Self {
            corner_uv,
            triangles: body.connectivity.triangles(),
            n_vertices: body.n_vertices(),
        })
    }

    /// Reads the layout of `body` from an OBJ of the same body with texture coordinates.
    ///
    /// The file must have the body's vertex count, its positions within [`POSITION_TOLERANCE`]
    /// (relative to the body's bounding-box diagonal), a `vt` on every corner, and its polygons must
    /// split into exactly the body's triangles.
    ///
    /// # Errors
    ///
    /// [`NetsError::File`] when the file cannot be read or parsed (a `vt` index out of range is a
    /// parse error with its line); [`NetsError::UvLayout`] naming the file, the line and the
    /// element when the vertex count or a position differs, a face index is out of range or
    /// repeated, a face has no `vt` or a non-finite one, a triangle is no body face or repeats one,
    /// or a body face has no triangle in the file.
    pub fn from_obj(path: &Path, body: &TriMesh) -> Result<Self, NetsError> {
        let file = read_mesh_file(path)?;
        check_positions(path, &file, body)?;
        let corner_uv = match_triangles(path, &file, body)?;
        Ok(Self {
            corner_uv,
            triangles: body.connectivity.triangles(),
            n_vertices: body.n_vertices(),
        })
    }

    /// Number of body faces.
    pub fn n_faces(&self) -> usize {
        self.corner_uv.len()
    }

    /// Number of body vertices.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// The UVs of the three corners of `face`, in its stored corner order.
    ///
    /// # Panics
    ///
    /// When `face` is not a face of the layout's body.
    pub fn face_uv(&self, face: FaceId) -> [[f64; 2]; 3] {
        self.corner_uv[face.idx()]
    }

    /// The UVs of every face's corners, in face order.
    pub fn corner_uvs(&self) -> &[[[f64; 2]; 3]] {
        &self.corner_uv
    }

    /// The body's triangles (vertex triples), in face order.
    pub fn triangles(&self) -> &[[VertexId; 3]] {
        &self.triangles
    }

    /// The chart (UV island) of every face, in face order: two faces are in one chart when a
    /// chain of faces joins them, each sharing a body edge with the next whose two ends have the
    /// same UVs on both sides. Charts are numbered by their lowest face, from 0. Across a chart's
    /// border the UV square of a patch maps to distant places of the body. O(F log F).
    pub fn charts(&self) -> Vec<u32> {
        // Each undirected edge's first face and the UVs of its two ends there.
        type EdgeSide = (u32, [[f64; 2]; 2]);
        let mut first: HashMap<(u32, u32), EdgeSide> = HashMap::new();
        let mut joins = Vec::new();
        for (f, t) in self.triangles.iter().enumerate() {
            for c in 0..3 {
                let (a, b) = (c, (c + 1) % 3);
                let (va, vb) = (t[a].0, t[b].0);
                // The edge's ends in a fixed order, so both sides compare like with like.
                let (key, uv) = if va < vb {
                    ((va, vb), [self.corner_uv[f][a], self.corner_uv[f][b]])
                } else {
                    ((vb, va), [self.corner_uv[f][b], self.corner_uv[f][a]])
                };
                match first.get(&key) {
                    Some(&(g, other)) if other == uv => joins.push((f as u32, g)),
                    Some(_) => {}
                    None => {
                        first.insert(key, (f as u32, uv));
                    }
                }
            }
        }
        union_labels(self.triangles.len(), joins).0
    }
}

/// The file's vertices are the body's: same count, positions within the tolerance.
fn check_positions(path: &Path, file: &MeshFile, body: &TriMesh) -> Result<(), NetsError> {
    let (n_file, n_body) = (file.positions.len(), body.n_vertices());
    if n_file != n_body {
        return Err(mismatch(
            path,
            None,
            format!("{n_file} vertices, the body has {n_body}"),
        ));
    }
    let body_pos = body.positions.as_slice();
    let (lo, hi) = body_pos
        .iter()
        .fold((body_pos[0], body_pos[0]), |(lo, hi), p| {
            (lo.inf(p), hi.sup(p))
        });
    let tolerance = POSITION_TOLERANCE * (hi - lo).norm();
    for (i, (p, q)) in file.positions.iter().zip(body_pos).enumerate() {
        let distance = (p - q).norm();
        if distance.is_nan() || distance > tolerance {
            return Err(mismatch(
                path,
                file.vertex_line.get(i).copied(),
                format!(
                    "vertex {} at ({}, {}, {}) is not the body's ({}, {}, {})",
                    VertexId::from_idx(i),
                    p.x,
                    p.y,
                    p.z,
                    q.x,
                    q.y,
                    q.z
                ),
            ));
        }
    }
    Ok(())
}

/// Splits the file's polygons and gives each body face the UVs of its triangle.
fn match_triangles(
    path: &Path,
    file: &MeshFile,
    body: &TriMesh,
) -> Result<Vec<[[f64; 2]; 3]>, NetsError> {
    let line = |f: usize| file.face_line.get(f).copied();
    if file.face_uvs.is_empty() && !file.faces.is_empty() {
        return Err(mismatch(
            path,
            line(0),
            "no face has texture coordinates".into(),
        ));
    }
    let body_faces: HashMap<[u32; 3], u32> = body
        .connectivity
        .triangles()
        .iter()
        .enumerate()
        .map(|(f, t)| (cyclic_key(t.map(|v| v.0)), f as u32))
        .collect();
    let n_vertices = body.n_vertices();
    let positions = body.positions.as_slice();
    let mut corner_uv: Vec<Option<[[f64; 2]; 3]>> = vec![None; body.n_faces()];
    let (mut tris, mut source) = (Vec::new(), Vec::new());
    let mut corner_of: HashMap<u32, usize> = HashMap::new();
    for (f, face) in file.faces.iter().enumerate() {
        let uv_index = file.face_uvs.face(f);
        if uv_index.len() != face.len() {
            return Err(mismatch(
                path,
                line(f),
                "face has no texture coordinates".into(),
            ));
        }
        corner_of.clear();
        for (c, &v) in face.iter().enumerate() {
            if v as usize >= n_vertices {
                return Err(mismatch(
                    path,
                    line(f),
                    format!(
                        "vertex index {} is out of range (1..={n_vertices})",
                        v as u64 + 1
                    ),
                ));
            }
            if corner_of.insert(v, c).is_some() {
                return Err(mismatch(
                    path,
                    line(f),
                    format!("vertex {} repeats in the face", VertexId(v)),
                ));
            }
            let uv = file.uvs[uv_index[c] as usize];
            if !(uv[0].is_finite() && uv[1].is_finite()) {
                return Err(mismatch(
                    path,
                    line(f),
                    format!(
                        "texture coordinate {} ({}, {}) is not finite",
                        uv_index[c] as u64 + 1,
                        uv[0],
                        uv[1]
                    ),
                ));
            }
        }
        tris.clear();
        triangulate_polygon(face, FaceId::from_idx(f), positions, &mut tris, &mut source);
        for t in &tris {
            let key = cyclic_key(t.map(|v| v.0));
            let Some(&bf) = body_faces.get(&key) else {
                return Err(mismatch(
                    path,
                    line(f),
                    format!(
                        "triangle ({}, {}, {}) of this face is no body face",
                        t[0], t[1], t[2]
                    ),
                ));
            };
            let slot = &mut corner_uv[bf as usize];
            if slot.is_some() {
                return Err(mismatch(
                    path,
                    line(f),
                    format!("triangle of this face repeats body face {}", FaceId(bf)),
                ));
            }
            // The body face has the triangle's vertices, all corners of this polygon.
            let stored = body.connectivity.face_vertices(FaceId(bf));
            *slot = Some(stored.map(|v| file.uvs[uv_index[corner_of[&v.0]] as usize]));
        }
    }
    corner_uv
        .into_iter()
        .enumerate()
        .map(|(f, uv)| {
            uv.ok_or_else(|| {
                mismatch(
                    path,
                    None,
                    format!(
                        "body face {} has no triangle in the file",
                        FaceId::from_idx(f)
                    ),
                )
            })
        })
        .collect()
}
