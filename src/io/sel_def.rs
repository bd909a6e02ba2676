//! CGAL's (Botsch-Sorkine benchmark) handle format: a `.sel` file with one status per vertex (0
//! fixed, 1 free, 2 handle) and the `.def` beside it, a 4x4 transform applied to the handles.

use std::path::Path;

use crate::io::FileError;
use crate::math::Vec3;
use crate::mesh::VertexId;

/// Reads the `.sel` file `path` and the `.def` file of the same stem for a mesh with the rest
/// positions `rest`. Returns the constrained vertices (fixed and handles, in vertex order) and
/// their targets: fixed vertices stay at their rest positions, handles move by the transform.
///
/// # Errors
/// A [`FileError::Io`] when a file cannot be read; a [`FileError::Parse`] when the `.sel` has a
/// status count other than the vertex count (line 0) or a status other than 0, 1, 2 (its line),
/// or the `.def` is not 16 finite numbers.
pub fn read_sel_def(path: &Path, rest: &[Vec3]) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let status: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty())
        .collect();
    if status.len() != rest.len() {
        return Err(FileError::parse(
            path,
            0,
            format!("{} statuses for {} vertices", status.len(), rest.len()),
        ));
    }
    let def = path.with_extension("def");
    let dtext = std::fs::read_to_string(&def).map_err(|e| FileError::io(&def, e))?;
    let nums: Vec<f64> = dtext
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.split_whitespace())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| FileError::parse(&def, 0, format!("'{s}' is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if nums.len() != 16 || nums.iter().any(|x| !x.is_finite()) {
        return Err(FileError::parse(&def, 0, "expected a finite 4x4 matrix"));
    }
    let m = nalgebra::Matrix4::from_row_slice(&nums);
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (v, (line, s)) in status.iter().enumerate() {
        let p = rest[v];
        match *s {
            "0" => {
                ids.push(VertexId::from_idx(v));
                targets.push(p);
            }
            "2" => {
                let q = m * nalgebra::Vector4::new(p.x, p.y, p.z, 1.0);
                ids.push(VertexId::from_idx(v));
                targets.push(Vec3::new(q.x, q.y, q.z) / q.w);
            }
            "1" => {}
            other => {
                return Err(FileError::parse(
                    path,
                    *line,
                    format!("status '{other}' is not 0, 1 or 2"),
                ))
            }
        }
    }
    Ok((ids, targets))
}
