//! CGAL's (Botsch-Sorkine benchmark) handle format: a `.sel` file with one status per vertex (0
//! fixed, 1 free, 2 handle) and the `.def` beside it, a 4x4 transform applied to the handles.

use std::path::Path;

use nalgebra::{Matrix4, Vector4};

use crate::io::FileError;
use crate::math::Vec3;
use crate::mesh::VertexId;

/// Reads the `.sel` file `path` and the `.def` file of the same stem for a mesh with the rest
/// positions `rest`. Returns the constrained vertices (fixed and handles, in vertex order) and
/// their targets: fixed vertices stay at their rest positions, handles move by the transform.
///
/// # Errors
/// A [`FileError::Io`] when a file cannot be read; otherwise the errors of [`parse_sel_def`].
pub fn read_sel_def(path: &Path, rest: &[Vec3]) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let def = path.with_extension("def");
    let dtext = std::fs::read_to_string(&def).map_err(|e| FileError::io(&def, e))?;
    parse_sel_def(path, &text, &def, &dtext, rest)
}

/// Parses a `.sel` text (read from `sel_path`) and a `.def` text (read from `def_path`; both
/// paths are only named in errors) for a mesh with the rest positions `rest`, as
/// [`read_sel_def`].
///
/// # Errors
/// A [`FileError::Parse`] with the file and its 1-based line when the `.sel` holds more statuses
/// than vertices (the first extra one's line) or fewer (its last line), a status other than 0,
/// 1, 2 (its line), when the `.def` has a token that is not a number (quoted, with its line and
/// matrix element), a non-finite element, more or fewer than 16 numbers, or when the transform
/// sends a handle to a non-finite point (the handle's `.sel` line).
pub fn parse_sel_def(
    sel_path: &Path,
    sel_text: &str,
    def_path: &Path,
    def_text: &str,
    rest: &[Vec3],
) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let status = parse_sel(sel_path, sel_text, rest.len())?;
    let m = parse_def(def_path, def_text)?;
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (v, &(line, s)) in status.iter().enumerate() {
        let p = rest[v];
        match s {
            "0" => {
                ids.push(VertexId::from_idx(v));
                targets.push(p);
            }
            "2" => {
                let q = m * Vector4::new(p.x, p.y, p.z, 1.0);
                let t = Vec3::new(q.x, q.y, q.z) / q.w;
                if !t.iter().all(|x| x.is_finite()) {
                    return Err(FileError::parse(
                        sel_path,
                        line,
                        format!(
                            "handle vertex {v}: the transform of {} moves it to a non-finite \
                             point ({}, {}, {})",
                            def_path.display(),
                            t.x,
                            t.y,
                            t.z
                        ),
                    ));
                }
                ids.push(VertexId::from_idx(v));
                targets.push(t);
            }
            "1" => {}
            other => {
                return Err(FileError::parse(
                    sel_path,
                    line,
                    format!("vertex {v}: status '{other}' is not 0, 1 or 2"),
                ))
            }
        }
    }
    Ok((ids, targets))
}

/// The non-empty lines of `text` (comments after `#` removed, trimmed) with their 1-based
/// numbers.
fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty())
}

/// The last line's 1-based number (1 for an empty text).
fn last_line(text: &str) -> usize {
    text.lines().count().max(1)
}

/// The statuses of a `.sel` text with their lines; exactly `n` of them.
fn parse_sel<'a>(path: &Path, text: &'a str, n: usize) -> Result<Vec<(usize, &'a str)>, FileError> {
    let mut status = Vec::with_capacity(n.min(text.len()));
    for (line, s) in content_lines(text) {
        if status.len() == n {
            return Err(FileError::parse(
                path,
                line,
                format!(
                    "status {} '{s}' is one too many: the mesh has {n} vertices",
                    n + 1
                ),
            ));
        }
        status.push((line, s));
    }
    if status.len() < n {
        return Err(FileError::parse(
            path,
            last_line(text),
            format!(
                "the file ends after {} statuses for {n} vertices",
                status.len()
            ),
        ));
    }
    Ok(status)
}

/// The 4x4 matrix of a `.def` text: 16 finite numbers, row by row.
fn parse_def(path: &Path, text: &str) -> Result<Matrix4<f64>, FileError> {
    let mut nums = Vec::with_capacity(16);
    for (line, l) in content_lines(text) {
        for s in l.split_whitespace() {
            let k = nums.len();
            if k == 16 {
                return Err(FileError::parse(
                    path,
                    line,
                    format!("extra value '{s}' after the 16 numbers of a 4x4 matrix"),
                ));
            }
            let (r, c) = (k / 4, k % 4);
            let x = s.parse::<f64>().map_err(|_| {
                FileError::parse(
                    path,
                    line,
                    format!("matrix element ({r}, {c}): '{s}' is not a number"),
                )
            })?;
            if !x.is_finite() {
                return Err(FileError::parse(
                    path,
                    line,
                    format!("matrix element ({r}, {c}): '{s}' is not finite"),
                ));
            }
            nums.push(x);
        }
    }
    if nums.len() < 16 {
        return Err(FileError::parse(
            path,
            last_line(text),
            format!(
                "the file ends after {} of the 16 numbers of a 4x4 matrix",
                nums.len()
            ),
        ));
    }
    Ok(Matrix4::from_row_slice(&nums))
}
