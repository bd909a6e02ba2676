//! The library's sparse matrix type (faer's compressed sparse column matrix) and conversions to the
//! `nalgebra-sparse` and `sprs` types that users may hold.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// Compressed sparse column matrix of `f64` with `usize` indices, sorted row indices in every column.
pub type SparseMatrix = SparseColMat<usize, f64>;

/// Builds a CSC matrix from raw parts that the caller guarantees sorted and in range.
///
/// Panics (in faer) if the invariants do not hold: used only with structures the library built.
pub fn from_csc_parts(
    nrows: usize,
    ncols: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
) -> SparseMatrix {
    SparseColMat::new(
        SymbolicSparseColMat::new_checked(nrows, ncols, col_ptr, None, row_idx),
        values,
    )
}

/// A diagonal matrix.
pub fn diagonal(values: &[f64]) -> SparseMatrix {
    let n = values.len();
    from_csc_parts(n, n, (0..=n).collect(), (0..n).collect(), values.to_vec())
}

/// Copies to a `nalgebra_sparse::CscMatrix`.
pub fn to_nalgebra(m: &SparseMatrix) -> nalgebra_sparse::CscMatrix<f64> {
    let (sym, val) = m.parts();
    nalgebra_sparse::CscMatrix::try_from_csc_data(
        sym.nrows(),
        sym.ncols(),
        sym.col_ptr().to_vec(),
        sym.row_idx().to_vec(),
        val.to_vec(),
    )
    .expect("a faer CSC matrix with sorted indices is a valid nalgebra-sparse CSC matrix")
}

/// Copies to a `sprs::CsMat` in CSC storage.
pub fn to_sprs(m: &SparseMatrix) -> sprs::CsMat<f64> {
    let (sym, val) = m.parts();
    sprs::CsMat::new_csc(
        (sym.nrows(), sym.ncols()),
        sym.col_ptr().to_vec(),
        sym.row_idx().to_vec(),
        val.to_vec(),
    )
}

/// Iterates over the stored entries as `(row, col, value)`, column by column.
pub fn triplets(m: &SparseMatrix) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
    let (sym, val) = m.parts();
    let cp = sym.col_ptr();
    let ri = sym.row_idx();
    (0..sym.ncols()).flat_map(move |j| (cp[j]..cp[j + 1]).map(move |k| (ri[k], j, val[k])))
}

/// `y = A x` for a square or rectangular CSC matrix.
pub fn mul_vec(m: &SparseMatrix, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; m.nrows()];
    for (i, j, v) in triplets(m) {
        y[i] += v * x[j];
    }
    y
}
