//! [`Template`]: a garment template with its feature lines, seams, springs and body map, and its
//! files (`<category>.obj` + `<category>.json`).

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Category, TemplateError};
use crate::io::atomic::Transaction;
use crate::io::FileError;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::topology::{boundary_loops, connected_components};
use crate::mesh::{Polygons, SurfacePoint, TriMesh, VertexId};

/// A seam: a vertex path on the template (open, e.g. a side seam, or closed, e.g. an armhole).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Seam {
    /// The seam's name (e.g. `"side_L"`).
    pub name: String,
    /// Template vertices along the seam; consecutive vertices share a mesh edge.
    pub vertices: Vec<VertexId>,
    /// Whether the last vertex connects back to the first.
    pub closed: bool,
}

/// What a spring constraint holds together.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpringKind {
    /// Consecutive vertices along a seam (keeps the seam from stretching).
    AlongSeam,
    /// The two vertices facing each other across a seam edge (keeps the panels joined flat).
    AcrossSeam,
    /// Consecutive vertices along a feature line (keeps hems and cuffs from stretching).
    AlongLine,
}

/// A spring constraint for cloth simulation: two template vertices and their rest length (in the
/// template's units, measured on the template as built).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spring {
    /// One end.
    pub a: VertexId,
    /// The other end.
    pub b: VertexId,
    /// Rest length.
    pub rest_length: f64,
    /// What the spring is for.
    pub kind: SpringKind,
}

/// A garment template (DARTs `T_g`): a manifold, single-component open surface whose boundary loops
/// are exactly its feature lines `F_g`.
#[derive(Clone, Debug)]
pub struct Template {
    /// The category.
    pub category: Category,
    /// The polygon faces as built (quads, and triangles where a skirt is bridged on).
    pub polygons: Polygons,
    /// The triangulated mesh (quads split by the crate's rule).
    pub mesh: TriMesh,
    /// The feature lines `F_g`, each one boundary loop, in boundary (face) direction, with
    /// `vertices` set.
    pub lines: Vec<FeatureLine>,
    /// Seams.
    pub seams: Vec<Seam>,
    /// Spring constraints.
    pub springs: Vec<Spring>,
    /// For each template vertex, the body surface point it was made from (faces of the body
    /// triangulated by the crate's rule).
    pub body_map: Vec<SurfacePoint>,
    /// The outward offset from the skin used when building, in body units.
    pub offset: f64,
}

/// The JSON side file of a template (everything except the mesh).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TemplateFile {
    category: Category,
    vertices: usize,
    offset: f64,
    lines: Vec<FeatureLine>,
    seams: Vec<Seam>,
    springs: Vec<Spring>,
    body_map: Vec<SurfacePoint>,
}

impl Template {
    /// The line named `name`.
    pub fn line(&self, name: &str) -> Option<&FeatureLine> {
        self.lines.iter().find(|l| l.name == name)
    }

    /// The names of the feature lines, in order.
    pub fn line_names(&self) -> Vec<&str> {
        self.lines.iter().map(|l| l.name.as_str()).collect()
    }

    /// Checks the invariants: one component, the boundary loops are exactly the lines (as vertex
    /// cycles in boundary direction), line points equal the vertex positions, seams, springs and the
    /// body map name existing vertices. O(V + F).
    ///
    /// # Errors
    ///
    /// A description of the first invariant that does not hold.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.mesh.n_vertices();
        let comps = connected_components(&self.mesh.connectivity);
        if comps.count != 1 {
            return Err(format!("{} connected components, expected 1", comps.count));
        }
        let loops = boundary_loops(&self.mesh.connectivity);
        if loops.len() != self.lines.len() {
            return Err(format!(
                "{} boundary loops but {} feature lines",
                loops.len(),
                self.lines.len()
            ));
        }
        let mut matched = HashSet::new();
        for line in &self.lines {
            let ids = line
                .vertices
                .as_ref()
                .ok_or_else(|| format!("line {:?} has no vertex ids", line.name))?;
            let found = loops
                .iter()
                .position(|l| cyclic_equal(l, ids))
                .ok_or_else(|| format!("line {:?} is not a boundary loop", line.name))?;
            if !matched.insert(found) {
                return Err(format!("line {:?} repeats a boundary loop", line.name));
            }
            for (k, (&v, p)) in ids.iter().zip(&line.points).enumerate() {
                if (self.mesh.position(v) - p).norm() > 1e-12 * (1.0 + p.norm()) {
                    return Err(format!(
                        "line {:?} point {k} is not at vertex {v}",
                        line.name
                    ));
                }
            }
        }
        let in_range = |v: VertexId| v.idx() < n;
        for s in &self.seams {
            if s.vertices.len() < 2 || !s.vertices.iter().all(|&v| in_range(v)) {
                return Err(format!(
                    "seam {:?} is empty or names a missing vertex",
                    s.name
                ));
            }
        }
        if let Some(s) = self.springs.iter().find(|s| {
            !in_range(s.a) || !in_range(s.b) || s.rest_length.is_nan() || s.rest_length < 0.0
        }) {
            return Err(format!("bad spring {s:?}"));
        }
        if self.body_map.len() != n {
            return Err(format!(
                "body map has {} entries for {n} vertices",
                self.body_map.len()
            ));
        }
        Ok(())
    }

    /// Writes `<dir>/<category>.obj` (the polygons, round-trip precision) and
    /// `<dir>/<category>.json` (lines, seams, springs, body map), both or neither. The output is a
    /// pure function of the template, so rebuilding an unchanged library is byte-identical.
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when `dir` cannot be created or a file cannot be written.
    pub fn save(&self, dir: &Path) -> Result<(), TemplateError> {
        let mut tx = Transaction::new();
        self.stage(&mut tx, dir)?;
        Ok(tx.commit()?)
    }

    /// Stages what [`save`](Self::save) writes in `tx` (creating `dir` through it).
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when `dir` cannot be created or a file cannot be staged.
    pub fn stage(&self, tx: &mut Transaction, dir: &Path) -> Result<(), TemplateError> {
        tx.create_dir_all(dir)?;
        let (obj, json) = Self::paths(dir, self.category);
        let positions = self.mesh.positions.as_slice();
        tx.write(&obj, |w| {
            crate::io::obj::encode_obj_polygons(w, positions, &self.polygons)
        })?;
        let file = TemplateFile {
            category: self.category,
            vertices: self.mesh.n_vertices(),
            offset: self.offset,
            lines: self.lines.clone(),
            seams: self.seams.clone(),
            springs: self.springs.clone(),
            body_map: self.body_map.clone(),
        };
        stage_json(tx, &json, &file)
    }

    /// Reads all nine templates from `dir`, in [`Category::ALL`]'s order.
    ///
    /// # Errors
    ///
    /// As [`Template::load`], for the first template that fails.
    pub fn load_all(dir: &Path) -> Result<Vec<Self>, TemplateError> {
        Category::ALL.iter().map(|&c| Self::load(dir, c)).collect()
    }

    /// Reads the template of `category` from `dir` and validates it.
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when a file cannot be read or parsed or the OBJ's mesh is invalid,
    /// [`TemplateError::Inconsistent`] when the JSON holds another category or vertex count, or
    /// the template fails [`Template::validate`].
    pub fn load(dir: &Path, category: Category) -> Result<Self, TemplateError> {
        let (obj, json) = Self::paths(dir, category);
        let raw = crate::io::read_mesh_file(&obj)?;
        let built = raw.to_mesh(&obj, crate::mesh::BuildOptions::default())?;
        let text = std::fs::read_to_string(&json).map_err(|e| FileError::io(&json, e))?;
        let file: TemplateFile = serde_json::from_str(&text)
            .map_err(|e| FileError::parse(&json, e.line(), e.to_string()))?;
        let inconsistent = |detail: String| TemplateError::Inconsistent {
            path: json.display().to_string(),
            detail,
        };
        if file.category != category {
            return Err(inconsistent(format!(
                "holds category {}, expected {category}",
                file.category
            )));
        }
        if file.vertices != built.mesh.n_vertices() {
            return Err(inconsistent(format!(
                "says {} vertices, {} has {}",
                file.vertices,
                obj.display(),
                built.mesh.n_vertices()
            )));
        }
        let t = Template {
            category,
            polygons: raw.faces,
            mesh: built.mesh,
            lines: file.lines,
            seams: file.seams,
            springs: file.springs,
            body_map: file.body_map,
            offset: file.offset,
        };
        t.validate().map_err(inconsistent)?;
        Ok(t)
    }

    /// The OBJ and JSON paths of a category in `dir`.
    pub fn paths(dir: &Path, category: Category) -> (PathBuf, PathBuf) {
        let stem = category.name();
        (
            dir.join(format!("{stem}.obj")),
            dir.join(format!("{stem}.json")),
        )
    }

    /// The same template with new vertex positions (e.g. after fitting): lines' points follow their
    /// vertices; seams, springs (rest lengths of the template as built) and the body map are kept.
    ///
    /// # Errors
    ///
    /// [`TemplateError::Mesh`] when `positions` does not have one entry per vertex or has a
    /// non-finite coordinate.
    pub fn with_positions(&self, positions: Vec<Vec3>) -> Result<Self, TemplateError> {
        let mesh = self.mesh.with_positions(positions)?;
        let mut t = self.clone();
        for line in &mut t.lines {
            if let Some(ids) = &line.vertices {
                line.points = ids.iter().map(|&v| mesh.position(v)).collect();
            }
        }
        t.mesh = mesh;
        Ok(t)
    }
}

/// Writes a value as pretty JSON (two-space indent, trailing newline), atomically.
///
/// # Errors
///
/// [`TemplateError::File`] when the file cannot be written or the value cannot be serialized.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), TemplateError> {
    let mut tx = Transaction::new();
    stage_json(&mut tx, path, value)?;
    Ok(tx.commit()?)
}

/// Stages what [`write_json`] writes in `tx`.
///
/// # Errors
///
/// [`TemplateError::File`] when the file cannot be staged or the value cannot be serialized.
pub fn stage_json<T: Serialize>(
    tx: &mut Transaction,
    path: &Path,
    value: &T,
) -> Result<(), TemplateError> {
    tx.write(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Whether two vertex cycles are equal up to rotation (same direction).
pub fn cyclic_equal(a: &[VertexId], b: &[VertexId]) -> bool {
    if a.len() != b.len() || a.is_empty() {
        return a.len() == b.len();
    }
    let Some(k) = b.iter().position(|&v| v == a[0]) else {
        return false;
    };
    a.iter()
        .enumerate()
        .all(|(i, &v)| b[(i + k) % b.len()] == v)
}
