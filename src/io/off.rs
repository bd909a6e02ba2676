//! Object File Format: `OFF` (also `COFF`, `NOFF`, `CNOFF` headers, whose extra per-vertex values
//! are ignored), `#` comments, polygon faces with optional trailing colour values.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::text::{write_point_line, write_triangle_lines};
use super::FileError;
use super::MeshFile;
use crate::math::Vec3;

/// Parses OFF text.
///
/// # Errors
///
/// [`FileError::Parse`] with the 1-based line (0 when the file ended early) of a missing header or
/// count, a bad number or index, or text that is not UTF-8.
pub fn parse_off(path: &Path, bytes: &[u8]) -> Result<MeshFile, FileError> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| FileError::parse(path, 1, format!("not UTF-8 text: {e}")))?;
    // Tokens with their 1-based line, comments removed.
    let content: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let l = l.split('#').next().unwrap_or("").trim();
            (!l.is_empty()).then_some((i + 1, l))
        })
        .collect();
    // Where an early end is reported: the last line of the file (1 for an empty file).
    let last_line = text.lines().count().max(1);
    let mut lines = content.iter().copied();
    let (hline, header) = lines
        .next()
        .ok_or_else(|| FileError::parse(path, last_line, "empty file: no OFF header"))?;
    let mut head_toks = header.split_whitespace();
    let magic = head_toks.next().unwrap_or("");
    if !matches!(magic, "OFF" | "COFF" | "NOFF" | "CNOFF" | "NCOFF") {
        return Err(FileError::parse(
            path,
            hline,
            format!("expected an OFF header, found '{magic}'"),
        ));
    }
    // Counts may follow the header on the same line.
    let rest: Vec<&str> = head_toks.collect();
    let (cline, counts): (usize, Vec<&str>) = if rest.is_empty() {
        let (l, t) = lines.next().ok_or_else(|| {
            FileError::parse(
                path,
                last_line,
                "file ends before the vertex and face counts",
            )
        })?;
        (l, t.split_whitespace().collect())
    } else {
        (hline, rest)
    };
    let count = |k: usize, what: &str| -> Result<usize, FileError> {
        counts
            .get(k)
            .and_then(|t| t.parse::<usize>().ok())
            .ok_or_else(|| {
                FileError::parse(path, cline, format!("missing or invalid {what} count"))
            })
    };
    let nv = count(0, "vertex")?;
    let nf = count(1, "face")?;
    let mut out = MeshFile::default();
    out.groups.push("default".into());
    // The header may lie: reserve no more than the file can hold (one vertex per line).
    out.positions.reserve(nv.min(content.len()));
    out.vertex_line.reserve(nv.min(content.len()));
    for k in 0..nv {
        let (line, l) = lines.next().ok_or_else(|| {
            FileError::parse(
                path,
                last_line,
                format!("file ends after {k} of {nv} vertices (counts on line {cline})"),
            )
        })?;
        let mut t = l.split_whitespace();
        let mut coord = |axis: &str| -> Result<f64, FileError> {
            let tok = t.next().ok_or_else(|| {
                FileError::parse(path, line, format!("missing {axis} coordinate"))
            })?;
            tok.parse::<f64>().map_err(|_| {
                FileError::parse(
                    path,
                    line,
                    format!("{axis} coordinate: '{tok}' is not a number"),
                )
            })
        };
        let p = Vec3::new(coord("x")?, coord("y")?, coord("z")?);
        out.positions.push(p);
        out.vertex_line.push(line as u32);
    }
    let mut corners = Vec::with_capacity(8);
    for k in 0..nf {
        let (line, l) = lines.next().ok_or_else(|| {
            FileError::parse(
                path,
                last_line,
                format!("file ends after {k} of {nf} faces (counts on line {cline})"),
            )
        })?;
        let mut t = l.split_whitespace();
        let n: usize = t
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| FileError::parse(path, line, "face must start with its corner count"))?;
        corners.clear();
        for c in 0..n {
            let tok = t.next().ok_or_else(|| {
                FileError::parse(
                    path,
                    line,
                    format!("face announces {n} corners but has {c}"),
                )
            })?;
            let i: u32 = tok.parse().map_err(|_| {
                FileError::parse(
                    path,
                    line,
                    format!("vertex index '{tok}' is not a non-negative integer"),
                )
            })?;
            corners.push(i);
        }
        out.faces.push(&corners);
        out.face_line.push(line as u32);
        out.face_group.push(0);
    }
    if let Some((line, l)) = lines.next() {
        return Err(FileError::parse(
            path,
            line,
            format!(
                "extra data '{l}' after the {nf} faces that line {cline} declares: does the count match the file?"
            ),
        ));
    }
    Ok(out)
}

/// Writes vertices and triangles as OFF, atomically, with round-trip precision.
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_off(path: &Path, positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<(), FileError> {
    write_atomic(path, |w| encode_off(w, positions, triangles))
}

/// Encodes what [`write_off`] writes into `w` (for callers that stage several files).
///
/// # Errors
///
/// Any error of `w`.
pub fn encode_off(
    w: &mut impl Write,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> std::io::Result<()> {
    writeln!(w, "OFF\n{} {} 0", positions.len(), triangles.len())?;
    for p in positions {
        write_point_line(w, p)?;
    }
    write_triangle_lines(w, triangles)
}
