//! Mesh files: OBJ and OFF read/write, PLY write (ASCII and binary), Matrix Market for sparse
//! matrices, ARAP handle files ([`read_handles`], [`read_sel_def`]) and a report on a mesh file
//! ([`MeshReport`]). Every write is atomic ([`atomic::write_atomic`]) and keeps full `f64`
//! precision.
//!
//! The OBJ reader is darts' own rather than `tobj`'s: `tobj` renumbers vertices per group in order of
//! first use and drops unreferenced ones, which would break vertex ids that other files (rigs, skin
//! weights, handle lists) refer to. darts keeps the file's vertex order and count; the tests check
//! it against `tobj` on the bundled files.

pub mod atomic;
pub mod bundled;
mod error;
mod handles;
mod mesh_report;
pub mod mtx;
pub mod obj;
pub mod off;
pub mod pc2;
pub mod ply;
mod sel_def;
pub mod text;

pub use error::FileError;
pub use handles::{encode_handles, parse_handles, read_handles, write_handles};
pub use mesh_report::MeshReport;
pub use mesh_report::{BoundaryLoop, Bounds, EdgeLengths, MeshStats, Problem};
pub use sel_def::{parse_sel_def, read_sel_def};

use std::path::Path;

use crate::math::Vec3;
use crate::mesh::{build, BuildOptions, Built, MeshError, Polygons, TriMesh};

/// The raw content of a mesh file: positions and polygons as written, before validation, with the
/// line of every vertex and face for error messages.
#[derive(Clone, Debug, Default)]
pub struct MeshFile {
    /// Vertex positions in file order.
    pub positions: Vec<Vec3>,
    /// Polygon faces in file order (0-based indices).
    pub faces: Polygons,
    /// Texture coordinates (OBJ `vt`), in file order.
    pub uvs: Vec<[f64; 2]>,
    /// Per face corner, the index into `uvs` (OBJ only; empty when the file has none).
    pub face_uvs: Polygons,
    /// Group name of each face (OBJ `g`/`o`; index into `groups`).
    pub face_group: Vec<u32>,
    /// Group names; `"default"` for faces before any `g`.
    pub groups: Vec<String>,
    /// 1-based line of each vertex.
    pub vertex_line: Vec<u32>,
    /// 1-based line of each face.
    pub face_line: Vec<u32>,
    /// Whether the file counts vertices from 1 (OBJ), so that messages give its indices.
    pub one_based: bool,
}

impl MeshFile {
    /// Validates and triangulates the content, mapping mesh errors to the file line they come from.
    ///
    /// # Errors
    ///
    /// [`FileError::Mesh`] with the [`MeshError`] of [`build()`], and the 1-based line of the face
    /// or vertex it names.
    pub fn to_mesh(&self, path: &Path, options: BuildOptions) -> Result<Built, FileError> {
        build(self.positions.clone(), &self.faces, options).map_err(|e| self.locate(path, e))
    }

    /// Wraps a mesh error with the file line of the face or vertex it names.
    pub fn locate(&self, path: &Path, mut source: MeshError) -> FileError {
        if let MeshError::IndexOutOfRange { one_based, .. } = &mut source {
            *one_based = self.one_based;
        }
        let line = source
            .face()
            .and_then(|f| self.face_line.get(f.idx()))
            .or_else(|| source.vertex().and_then(|v| self.vertex_line.get(v.idx())))
            .map(|&l| l as usize);
        FileError::Mesh {
            path: path.to_path_buf(),
            line,
            source,
        }
    }
}

/// Mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// Object File Format.
    Off,
    /// Stanford PLY.
    Ply,
}

impl Format {
    /// The format named by the extension of `path` (case-insensitive).
    ///
    /// # Errors
    ///
    /// [`FileError::UnknownFormat`] for an extension other than `obj`, `off` or `ply`.
    pub fn of(path: &Path) -> Result<Self, FileError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("obj") => Ok(Self::Obj),
            Some("off") => Ok(Self::Off),
            Some("ply") => Ok(Self::Ply),
            _ => Err(FileError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// Reads the raw content of an OBJ, OFF or PLY file.
///
/// # Errors
///
/// [`FileError::UnknownFormat`] for an unknown extension, [`FileError::Io`] when the file cannot be
/// read, [`FileError::Parse`] (with its line) when the text does not follow the format, and
/// [`FileError::Mesh`] for an OBJ face index that no 32-bit id can hold.
pub fn read_mesh_file(path: &Path) -> Result<MeshFile, FileError> {
    let format = Format::of(path)?;
    let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
    match format {
        Format::Obj => obj::parse_obj(path, &bytes),
        Format::Off => off::parse_off(path, &bytes),
        Format::Ply => ply::parse_ply(path, &bytes),
    }
}

/// Reads an OBJ, OFF or PLY file and builds the validated triangle mesh.
///
/// # Errors
///
/// The errors of [`read_mesh_file`], and [`FileError::Mesh`] when the content is not a valid mesh
/// under `options` (see [`MeshFile::to_mesh`]).
pub fn read_mesh(path: &Path, options: BuildOptions) -> Result<Built, FileError> {
    read_mesh_file(path)?.to_mesh(path, options)
}

/// Reads a mesh with the default (strict) options and returns just the mesh.
///
/// # Errors
///
/// As [`read_mesh`] with [`BuildOptions::default`].
pub fn read_trimesh(path: &Path) -> Result<TriMesh, FileError> {
    Ok(read_mesh(path, BuildOptions::default())?.mesh)
}

/// Writes a triangle mesh in the format of the extension (PLY as binary little-endian).
///
/// # Errors
///
/// [`FileError::UnknownFormat`] for an unknown extension, [`FileError::Io`] when the file cannot be
/// written (the target is then left as it was).
pub fn write_trimesh(path: &Path, mesh: &TriMesh) -> Result<(), FileError> {
    atomic::write_atomic(path, trimesh_fill(path, mesh)?)
}

/// The filler that writes `mesh` in the format of `path`'s extension (as [`write_trimesh`]), for
/// staging it with other files in [`atomic::write_atomic_all`].
///
/// # Errors
///
/// [`FileError::UnknownFormat`] for an unknown extension.
pub fn trimesh_fill<'a>(path: &Path, mesh: &'a TriMesh) -> Result<atomic::Fill<'a>, FileError> {
    let format = Format::of(path)?;
    let positions = mesh.positions.as_slice();
    Ok(Box::new(move |w| {
        let tris = mesh.triangle_indices();
        match format {
            Format::Obj => obj::encode_obj_polygons(w, positions, &Polygons::from_triangles(&tris)),
            Format::Off => off::encode_off(w, positions, &tris),
            Format::Ply => {
                ply::encode_ply(w, positions, &tris, ply::PlyEncoding::BinaryLittleEndian)
            }
        }
    }))
}
