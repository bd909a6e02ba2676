//! Handle files of an ARAP deformation: vertex ids and their targets, as `index x y z` lines (`#`
//! starts a comment; ids 0-based) or as a `.sel` + `.def` pair ([`super::sel_def`]).

use std::path::Path;

use super::atomic::write_atomic;
use super::sel_def::read_sel_def;
use crate::io::FileError;
use crate::math::Vec3;
use crate::mesh::VertexId;

/// Reads the handle vertices and their targets for a mesh with the rest positions `rest`: from a
/// `.sel` file (with its `.def` beside it, [`read_sel_def`]) or from `index x y z` lines.
///
/// # Errors
/// A [`FileError::Io`] when a file cannot be read; a [`FileError::Parse`] with the file and line
/// when a line is not `index x y z`, an index is out of range, or the `.sel`/`.def` pair is
/// invalid.
pub fn read_handles(path: &Path, rest: &[Vec3]) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    if path.extension().is_some_and(|e| e == "sel") {
        return read_sel_def(path, rest);
    }
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let t: Vec<&str> = line.split_whitespace().collect();
        let bad = |m: &str| FileError::parse(path, i + 1, m.to_string());
        if t.len() != 4 {
            return Err(bad("expected 'index x y z'"));
        }
        let v: usize = t[0]
            .parse()
            .map_err(|_| bad("index is not a non-negative integer"))?;
        let c: Result<Vec<f64>, _> = t[1..].iter().map(|s| s.parse::<f64>()).collect();
        let c = c.map_err(|_| bad("coordinate is not a number"))?;
        if v >= rest.len() {
            return Err(bad(&format!(
                "vertex {v} is out of range: the mesh has {} vertices",
                rest.len()
            )));
        }
        ids.push(VertexId::from_idx(v));
        targets.push(Vec3::new(c[0], c[1], c[2]));
    }
    Ok((ids, targets))
}

/// Writes `index x y z` lines (full `f64` precision) after the comment line `# comment`,
/// atomically.
///
/// # Errors
/// A [`FileError::Io`] when the file cannot be written.
pub fn write_handles(
    path: &Path,
    comment: &str,
    handles: &[(VertexId, Vec3)],
) -> Result<(), FileError> {
    let mut text = format!("# {comment}\n");
    for (v, t) in handles {
        text.push_str(&format!("{} {} {} {}\n", v.0, t.x, t.y, t.z));
    }
    write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}
