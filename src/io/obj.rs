//! Wavefront OBJ: a strict reader keeping file vertex order, and an atomic writer.
//!
//! Read: `v x y z [w]` (w ignored), `vt u [v [w]]`, `f` with `i`, `i/t`, `i//n`, `i/t/n` corners and
//! negative (relative) indices, `g`/`o` groups. `vn`, `s`, `usemtl`, `mtllib`, `l`, `p` and comments are
//! skipped. Anything else, or a malformed number, is a [`FileError::Parse`] with its line.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::text::write_point_line;
use super::FileError;
use super::MeshFile;
use crate::math::Vec3;
use crate::mesh::{FaceId, MeshError, Polygons};

fn parse_f64(path: &Path, line: usize, tok: Option<&[u8]>, what: &str) -> Result<f64, FileError> {
    let tok = tok.ok_or_else(|| FileError::parse(path, line, format!("missing {what}")))?;
    std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .ok_or_else(|| {
            FileError::parse(
                path,
                line,
                format!("{what}: '{}' is not a number", String::from_utf8_lossy(tok)),
            )
        })
}

/// Parses an OBJ index token into a 0-based index: positive indices are 1-based, negative ones count
/// back from the `count` elements defined before this line. Range checks against the final count
/// happen when the mesh is built; a relative index before the first element is reported here.
fn resolve(
    path: &Path,
    line: usize,
    tok: &[u8],
    count: usize,
    what: &str,
) -> Result<i64, FileError> {
    let i: i64 = std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| {
            FileError::parse(
                path,
                line,
                format!(
                    "{what} index '{}' is not an integer",
                    String::from_utf8_lossy(tok)
                ),
            )
        })?;
    match i {
        0 => Err(FileError::parse(
            path,
            line,
            format!("{what} index 0 is invalid (OBJ indices start at 1)"),
        )),
        i if i > 0 => Ok(i - 1),
        i => Ok(count as i64 + i),
    }
}

/// Converts a resolved index to `u32`, or reports it as out of range for face `face`.
fn checked(
    path: &Path,
    line: usize,
    face: usize,
    corner: usize,
    index: i64,
    count: usize,
) -> Result<u32, FileError> {
    u32::try_from(index)
        .ok()
        .filter(|&i| i != u32::MAX)
        .ok_or_else(|| FileError::Mesh {
            path: path.to_path_buf(),
            line: Some(line),
            source: MeshError::IndexOutOfRange {
                face: FaceId::from_idx(face),
                corner,
                index,
                vertex_count: count,
                one_based: true,
            },
        })
}

/// Parses OBJ text. Faces may only refer to vertices defined before them (as in the format).
///
/// # Errors
///
/// [`FileError::Parse`] with the 1-based line of a malformed or unknown statement, a bad number or
/// an index to a vertex not yet defined; [`FileError::Mesh`] ([`MeshError::IndexOutOfRange`]) for
/// an index that no 32-bit id can hold.
pub fn parse_obj(path: &Path, bytes: &[u8]) -> Result<MeshFile, FileError> {
    let mut out = MeshFile {
        one_based: true,
        ..MeshFile::default()
    };
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    let mut uv_corners: Vec<u32> = Vec::with_capacity(8);
    let mut group = 0u32;
    out.groups.push("default".into());
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = i + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        // A '#' starts a comment anywhere on the line.
        let raw = raw.split(|&b| b == b'#').next().unwrap_or_default();
        let mut toks = raw
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        let Some(key) = toks.next() else { continue };
        match key {
            b"v" => {
                let x = parse_f64(path, line, toks.next(), "x coordinate")?;
                let y = parse_f64(path, line, toks.next(), "y coordinate")?;
                let z = parse_f64(path, line, toks.next(), "z coordinate")?;
                out.positions.push(Vec3::new(x, y, z));
                out.vertex_line.push(line as u32);
            }
            b"vt" => {
                let u = parse_f64(path, line, toks.next(), "u coordinate")?;
                let v = match toks.next() {
                    Some(t) => parse_f64(path, line, Some(t), "v coordinate")?,
                    None => 0.0,
                };
                out.uvs.push([u, v]);
            }
            b"f" => {
                corners.clear();
                uv_corners.clear();
                for tok in toks {
                    let mut parts = tok.split(|&b| b == b'/');
                    let vi = parts.next().unwrap_or_default();
                    let index = resolve(path, line, vi, out.positions.len(), "vertex")?;
                    let (face, corner) = (out.faces.len(), corners.len());
                    corners.push(checked(
                        path,
                        line,
                        face,
                        corner,
                        index,
                        out.positions.len(),
                    )?);
                    if let Some(ti) = parts.next().filter(|t| !t.is_empty()) {
                        let index = resolve(path, line, ti, out.uvs.len(), "texture")?;
                        if index < 0 || index as usize >= out.uvs.len() {
                            return Err(FileError::parse(
                                path,
                                line,
                                format!(
                                    "texture index {} is out of range: {} defined before this line",
                                    index + 1,
                                    out.uvs.len()
                                ),
                            ));
                        }
                        uv_corners.push(index as u32);
                    }
                }
                if corners.len() < 3 {
                    return Err(FileError::parse(
                        path,
                        line,
                        format!("face has {} corners, at least 3 are needed", corners.len()),
                    ));
                }
                if !uv_corners.is_empty() && uv_corners.len() != corners.len() {
                    return Err(FileError::parse(
                        path,
                        line,
                        "some corners of this face have texture indices and some do not",
                    ));
                }
                if !uv_corners.is_empty() {
                    // Keep face_uvs aligned with faces: faces before without uvs get none.
                    while out.face_uvs.len() < out.faces.len() {
                        out.face_uvs.push(&[]);
                    }
                    out.face_uvs.push(&uv_corners);
                }
                out.faces.push(&corners);
                out.face_line.push(line as u32);
                out.face_group.push(group);
            }
            b"g" | b"o" => {
                let name: Vec<String> = toks
                    .map(|t| String::from_utf8_lossy(t).into_owned())
                    .collect();
                let name = if name.is_empty() {
                    "default".to_string()
                } else {
                    name.join(" ")
                };
                group = match out.groups.iter().position(|g| *g == name) {
                    Some(k) => k as u32,
                    None => {
                        out.groups.push(name);
                        (out.groups.len() - 1) as u32
                    }
                };
            }
            b"vn" | b"vp" | b"s" | b"usemtl" | b"mtllib" | b"l" | b"p" => {}
            k if k.starts_with(b"#") => {}
            other => {
                return Err(FileError::parse(
                    path,
                    line,
                    format!("unknown OBJ statement '{}'", String::from_utf8_lossy(other)),
                ))
            }
        }
    }
    if !out.face_uvs.is_empty() {
        while out.face_uvs.len() < out.faces.len() {
            out.face_uvs.push(&[]);
        }
    }
    Ok(out)
}

/// Writes vertices and triangles (or any polygons) as OBJ, atomically, with round-trip precision.
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_obj(path: &Path, positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<(), FileError> {
    write_obj_polygons(path, positions, &Polygons::from_triangles(triangles))
}

/// Writes vertices and polygons as OBJ, atomically, with round-trip precision.
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_obj_polygons(
    path: &Path,
    positions: &[Vec3],
    faces: &Polygons,
) -> Result<(), FileError> {
    write_atomic(path, |w| encode_obj_polygons(w, positions, faces))
}

/// Encodes what [`write_obj_polygons`] writes into `w` (for callers that stage several files).
///
/// # Errors
///
/// Any error of `w`.
pub fn encode_obj_polygons(
    w: &mut impl Write,
    positions: &[Vec3],
    faces: &Polygons,
) -> std::io::Result<()> {
    writeln!(w, "# written by darts {}", env!("CARGO_PKG_VERSION"))?;
    for p in positions {
        w.write_all(b"v ")?;
        write_point_line(w, p)?;
    }
    for f in faces.iter() {
        w.write_all(b"f")?;
        for &i in f {
            write!(w, " {}", i + 1)?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}
