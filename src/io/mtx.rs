//! Matrix Market coordinate format (`scipy.io.mmread` reads it), written atomically with
//! round-trip precision.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::FileError;
use crate::linalg::{from_csc_parts, triplets, SparseMatrix};

/// Writes every stored entry of `m` as a `general` real coordinate matrix (1-based indices).
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_matrix_market(path: &Path, m: &SparseMatrix) -> Result<(), FileError> {
    write_atomic(path, |w| encode_matrix_market(w, m))
}

/// Encodes what [`write_matrix_market`] writes into `w` (for callers that stage several files).
///
/// # Errors
///
/// Any error of `w`.
pub fn encode_matrix_market(w: &mut impl Write, m: &SparseMatrix) -> std::io::Result<()> {
    writeln!(w, "%%MatrixMarket matrix coordinate real general")?;
    writeln!(w, "% written by darts {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(w, "{} {} {}", m.nrows(), m.ncols(), m.compute_nnz())?;
    for (i, j, v) in triplets(m) {
        writeln!(w, "{} {} {v:e}", i + 1, j + 1)?;
    }
    Ok(())
}

/// The largest column count [`parse_matrix_market`] accepts beyond the entry count: a column
/// pointer array is allocated per column, so a size line alone must not be able to ask for
/// gigabytes.
pub const MAX_EMPTY_COLUMNS: usize = 1 << 20;

/// Reads a Matrix Market coordinate file (see [`parse_matrix_market`]).
///
/// # Errors
/// [`FileError::Io`] when the file cannot be read, [`FileError::Parse`] as for
/// [`parse_matrix_market`].
pub fn read_matrix_market(path: &Path) -> Result<SparseMatrix, FileError> {
    let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
    parse_matrix_market(path, &bytes)
}

/// Parses a Matrix Market `coordinate` matrix (`real`, `integer` or `pattern`; `general` or
/// `symmetric`, whose lower-triangle entries are mirrored). Repeated entries are summed; `path`
/// only names the source in errors.
///
/// Every size is checked before anything is allocated: `nnz` against the lines the file still
/// holds, and the column count against `nnz + MAX_EMPTY_COLUMNS`.
///
/// # Errors
/// [`FileError::Parse`] with the 1-based line for a missing or unknown header, a bad size line,
/// a non-square symmetric matrix, an entry out of range or not a finite number, fewer or more
/// entries than `nnz`.
pub fn parse_matrix_market(path: &Path, bytes: &[u8]) -> Result<SparseMatrix, FileError> {
    let bad = |line: usize, m: String| FileError::parse(path, line, m);
    let text = std::str::from_utf8(bytes).map_err(|e| bad(1, format!("not UTF-8 text: {e}")))?;
    let last_line = text.lines().count().max(1);
    let header = text.lines().next().unwrap_or("");
    let h: Vec<String> = header
        .split_whitespace()
        .map(str::to_ascii_lowercase)
        .collect();
    let (pattern, symmetric) = match h.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["%%matrixmarket", "matrix", "coordinate", field, sym] => {
            let pattern = match field {
                "real" | "integer" | "double" => false,
                "pattern" => true,
                other => return Err(bad(1, format!("unsupported field '{other}'"))),
            };
            let symmetric = match sym {
                "general" => false,
                "symmetric" => true,
                other => return Err(bad(1, format!("unsupported symmetry '{other}'"))),
            };
            (pattern, symmetric)
        }
        _ => {
            return Err(bad(
                1,
                "expected '%%MatrixMarket matrix coordinate <field> <symmetry>'".into(),
            ))
        }
    };
    let mut lines = text
        .lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('%'));
    let (size_line, size) = lines
        .next()
        .ok_or_else(|| bad(last_line, "the file ends before the size line".into()))?;
    let dims: Vec<usize> = size
        .split_whitespace()
        .map(|t| t.parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            bad(
                size_line,
                format!("size line '{size}' is not 'rows columns entries'"),
            )
        })?;
    let [nrows, ncols, nnz] = dims[..] else {
        return Err(bad(
            size_line,
            format!("size line '{size}' is not 'rows columns entries'"),
        ));
    };
    if symmetric && nrows != ncols {
        return Err(bad(
            size_line,
            format!("a symmetric matrix must be square, not {nrows} x {ncols}"),
        ));
    }
    let remaining = text.lines().count() - size_line;
    if nnz > remaining {
        return Err(bad(
            size_line,
            format!("the size line declares {nnz} entries, but only {remaining} lines follow"),
        ));
    }
    if ncols > nnz.saturating_add(MAX_EMPTY_COLUMNS) || nrows > i64::MAX as usize {
        return Err(bad(
            size_line,
            format!("a {nrows} x {ncols} matrix with {nnz} entries is too large to allocate"),
        ));
    }
    let mut entries: Vec<(usize, usize, f64)> =
        Vec::with_capacity(if symmetric { 2 * nnz } else { nnz });
    for k in 0..nnz {
        let (line, l) = lines.next().ok_or_else(|| {
            bad(
                last_line,
                format!("the file ends after {k} of the {nnz} entries (size on line {size_line})"),
            )
        })?;
        let t: Vec<&str> = l.split_whitespace().collect();
        let index = |tok: Option<&&str>, n: usize, what: &str| {
            tok.and_then(|s| s.parse::<usize>().ok())
                .filter(|&i| (1..=n).contains(&i))
                .map(|i| i - 1)
                .ok_or_else(|| bad(line, format!("entry {k}: {what} index must be in 1..={n}")))
        };
        let i = index(t.first(), nrows, "row")?;
        let j = index(t.get(1), ncols, "column")?;
        let v = if pattern {
            1.0
        } else {
            t.get(2)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad(
                        line,
                        format!("entry {k}: the value must be a finite number"),
                    )
                })?
        };
        if t.len() != if pattern { 2 } else { 3 } {
            return Err(bad(
                line,
                format!(
                    "entry {k}: expected {} values on the line",
                    if pattern { 2 } else { 3 }
                ),
            ));
        }
        entries.push((i, j, v));
        if symmetric && i != j {
            entries.push((j, i, v));
        }
    }
    if let Some((line, l)) = lines.next() {
        return Err(bad(
            line,
            format!("extra data '{l}' after the {nnz} entries that line {size_line} declares"),
        ));
    }
    entries.sort_unstable_by_key(|&(i, j, _)| (j, i));
    let mut col_ptr = vec![0usize; ncols + 1];
    let mut rows: Vec<usize> = Vec::with_capacity(entries.len());
    let mut vals: Vec<f64> = Vec::with_capacity(entries.len());
    let mut last = None;
    for (i, j, v) in entries {
        if last == Some((i, j)) {
            if let Some(x) = vals.last_mut() {
                *x += v;
            }
            continue;
        }
        last = Some((i, j));
        rows.push(i);
        vals.push(v);
        col_ptr[j + 1] += 1;
    }
    for j in 0..ncols {
        col_ptr[j + 1] += col_ptr[j];
    }
    Ok(from_csc_parts(nrows, ncols, col_ptr, rows, vals))
}
