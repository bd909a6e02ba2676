//! What a mesh file holds and what is wrong with it (`darts info`): counts, boundary loops,
//! components, genus, bounds, edge lengths and every validation problem with its file line.

use std::path::Path;

use serde::Serialize;

use super::read_mesh_file;
use crate::io::FileError;
use crate::mesh::geometry::{bounding_box, edge_lengths};
use crate::mesh::topology::{boundary_loops, connected_components, euler_characteristic, genus};
use crate::mesh::{diagnose, BuildOptions};

/// The report on a mesh file. Serialized, `stats`' fields sit beside the others.
#[derive(Clone, Debug, Serialize)]
pub struct MeshReport {
    /// The file, as given.
    pub file: String,
    /// Vertices as read.
    pub input_vertices: usize,
    /// Polygon faces as read.
    pub faces: usize,
    /// No problem found.
    pub valid: bool,
    /// Every problem found, in the order of the checks.
    pub problems: Vec<Problem>,
    /// Statistics of the mesh with unreferenced vertices and zero-area triangles dropped
    /// ([`BuildOptions::lenient`]); `None` when even that mesh cannot be built.
    #[serde(flatten)]
    pub stats: Option<MeshStats>,
}

/// A validation problem.
#[derive(Clone, Debug, Serialize)]
pub struct Problem {
    /// Its kind ([`crate::mesh::MeshError::kind`]).
    pub kind: &'static str,
    /// The 1-based file line of the face or vertex it names.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// Statistics of a built mesh.
#[derive(Clone, Debug, Serialize)]
pub struct MeshStats {
    /// Vertices.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
    /// Edges of the triangle mesh.
    pub edges: usize,
    /// Edges of the polygon mesh (without the diagonals triangulation added).
    pub polygon_edges: usize,
    /// Connected components.
    pub components: usize,
    /// `V - E + F`.
    pub euler_characteristic: i64,
    /// Genus.
    pub genus: i64,
    /// Boundary loops.
    pub boundary_loops: Vec<BoundaryLoop>,
    /// Axis-aligned bounds.
    pub bounding_box: Bounds,
    /// Edge lengths.
    pub edge_length: EdgeLengths,
    /// Vertices and triangles dropped to build the mesh.
    pub dropped: usize,
}

/// A boundary loop.
#[derive(Clone, Debug, Serialize)]
pub struct BoundaryLoop {
    /// Edges.
    pub edges: usize,
    /// Length.
    pub length: f64,
    /// Index of its first vertex.
    pub first_vertex: u32,
}

/// Axis-aligned bounds.
#[derive(Clone, Debug, Serialize)]
pub struct Bounds {
    /// Smallest coordinates.
    pub min: [f64; 3],
    /// Largest coordinates.
    pub max: [f64; 3],
    /// Length of the diagonal.
    pub diagonal: f64,
}

/// Smallest, largest and mean edge length.
#[derive(Clone, Debug, Serialize)]
pub struct EdgeLengths {
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl MeshReport {
    /// Reads the mesh file `path` and reports on it. Invalid meshes are reported, not refused.
    ///
    /// # Errors
    /// A [`FileError`] when the file cannot be read or does not follow its format.
    pub fn of_file(path: &Path) -> Result<Self, FileError> {
        let file = read_mesh_file(path)?;
        let problems: Vec<Problem> = diagnose(&file.positions, &file.faces)
            .into_iter()
            .map(|e| {
                let kind = e.kind();
                match file.locate(path, e) {
                    FileError::Mesh { line, source, .. } => Problem {
                        kind,
                        line,
                        message: source.to_string(),
                    },
                    other => Problem {
                        kind,
                        line: None,
                        message: other.to_string(),
                    },
                }
            })
            .collect();
        let stats = file
            .to_mesh(path, BuildOptions::lenient())
            .ok()
            .map(|built| {
                let m = &built.mesh;
                let c = &m.connectivity;
                let loops = boundary_loops(c)
                    .iter()
                    .map(|l| BoundaryLoop {
                        edges: l.len(),
                        length: (0..l.len())
                            .map(|i| (m.positions[l[i]] - m.positions[l[(i + 1) % l.len()]]).norm())
                            .sum(),
                        first_vertex: l[0].0,
                    })
                    .collect();
                let bb = bounding_box(m);
                let lengths = edge_lengths(m);
                let ls = lengths.as_slice();
                let (lmin, lmax) = ls
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
                MeshStats {
                    vertices: m.n_vertices(),
                    triangles: m.n_faces(),
                    edges: m.n_edges(),
                    polygon_edges: m.n_edges() - (m.n_faces() - file.faces.len().min(m.n_faces())),
                    components: connected_components(c).count,
                    euler_characteristic: euler_characteristic(c),
                    genus: genus(c),
                    boundary_loops: loops,
                    bounding_box: Bounds {
                        min: [bb.min.x, bb.min.y, bb.min.z],
                        max: [bb.max.x, bb.max.y, bb.max.z],
                        diagonal: bb.diagonal(),
                    },
                    edge_length: EdgeLengths {
                        min: lmin,
                        max: lmax,
                        mean: ls.iter().sum::<f64>() / ls.len() as f64,
                    },
                    dropped: built.dropped.len(),
                }
            });
        Ok(Self {
            file: path.display().to_string(),
            input_vertices: file.positions.len(),
            faces: file.faces.len(),
            valid: problems.is_empty(),
            problems,
            stats,
        })
    }
}
