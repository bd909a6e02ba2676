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
/// A [`FileError::Io`] when a file cannot be read; a [`FileError::Parse`] with the file and
/// 1-based line when a line is not `index x y z`, a field is not a number (quoted), a coordinate
/// is NaN or infinite, an index is out of range or repeated (naming the line of its first use),
/// or the `.sel`/`.def` pair is invalid.
pub fn read_handles(path: &Path, rest: &[Vec3]) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    if path.extension().is_some_and(|e| e == "sel") {
        return read_sel_def(path, rest);
    }
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    parse_handles(path, &text, rest)
}

/// Parses the `index x y z` lines of `text` (read from `path`, named in errors) for a mesh with
/// the rest positions `rest`.
///
/// # Errors
/// As [`read_handles`] for its `index x y z` form.
pub fn parse_handles(
    path: &Path,
    text: &str,
    rest: &[Vec3],
) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    // The 1-based line of each vertex's handle, 0 where it has none.
    let mut first_line = vec![0usize; rest.len()];
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let n = ids.len();
        let bad = |m: String| FileError::parse(path, i + 1, format!("handle {n}: {m}"));
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() != 4 {
            return Err(bad(format!(
                "expected 'index x y z', found {} fields",
                t.len()
            )));
        }
        let v: usize = t[0]
            .parse()
            .map_err(|_| bad(format!("index '{}' is not a non-negative integer", t[0])))?;
        if v >= rest.len() {
            return Err(bad(format!(
                "vertex {v} is out of range: the mesh has {} vertices",
                rest.len()
            )));
        }
        let mut c = [0.0; 3];
        for ((x, s), axis) in c.iter_mut().zip(&t[1..]).zip(["x", "y", "z"]) {
            *x = s
                .parse::<f64>()
                .map_err(|_| bad(format!("{axis} coordinate '{s}' is not a number")))?;
            if !x.is_finite() {
                return Err(bad(format!(
                    "{axis} coordinate '{s}' of vertex {v} is not finite"
                )));
            }
        }
        if first_line[v] != 0 {
            return Err(bad(format!(
                "vertex {v} is repeated (its first handle is on line {})",
                first_line[v]
            )));
        }
        first_line[v] = i + 1;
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
    let text = encode_handles(comment, handles);
    write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}

/// The text [`write_handles`] writes.
pub fn encode_handles(comment: &str, handles: &[(VertexId, Vec3)]) -> String {
    let mut text = format!("# {comment}\n");
    for (v, t) in handles {
        text.push_str(&format!("{} {} {} {}\n", v.0, t.x, t.y, t.z));
    }
    text
}
