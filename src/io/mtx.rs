//! Matrix Market coordinate format (`scipy.io.mmread` reads it), written atomically with
//! round-trip precision.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::FileError;
use crate::linalg::{triplets, SparseMatrix};

/// Writes every stored entry of `m` as a `general` real coordinate matrix (1-based indices).
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_matrix_market(path: &Path, m: &SparseMatrix) -> Result<(), FileError> {
    write_atomic(path, |w| {
        writeln!(w, "%%MatrixMarket matrix coordinate real general")?;
        writeln!(w, "% written by darts {}", env!("CARGO_PKG_VERSION"))?;
        writeln!(w, "{} {} {}", m.nrows(), m.ncols(), m.compute_nnz())?;
        for (i, j, v) in triplets(m) {
            writeln!(w, "{} {} {v:e}", i + 1, j + 1)?;
        }
        Ok(())
    })
}
