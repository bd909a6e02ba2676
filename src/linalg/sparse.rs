//! The library's sparse matrix type (faer's compressed sparse column matrix) and conversions to the
//! `nalgebra-sparse` and `sprs` types that users may hold (behind the cargo features of those
//! names, both on by default).

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

use crate::math::Vec3;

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
///
/// Available with the `nalgebra-sparse` feature (on by default).
///
/// # Panics
/// Never: a [`SparseMatrix`] is a valid CSC structure with sorted row indices, which
/// nalgebra-sparse accepts as it is.
#[cfg(feature = "nalgebra-sparse")]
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
///
/// Available with the `sprs` feature (on by default).
#[cfg(feature = "sprs")]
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

/// `y = A x` for a symmetric `A` given by its lower triangle (CSC, diagonal included), applied to
/// points (three right-hand sides at once). O(nnz). Large matrices are split into two column
/// ranges of equal work run side by side: the second writes only its own rows, the first writes
/// its rows and collects what it adds to the second's rows in `spill` (resized as needed, so a
/// caller that keeps it allocates once), added at the end.
pub fn symmetric_lower_mul_points(
    lower: &SparseMatrix,
    x: &[Vec3],
    y: &mut [Vec3],
    spill: &mut Vec<Vec3>,
) {
    let (sym, val) = lower.parts();
    let (cp, ri) = (sym.col_ptr(), sym.row_idx());
    let n = sym.ncols();
    // Columns `cols` of the triangle; rows at or beyond `offset` go to `out[i - offset]`, rows
    // before it to `low[i]`.
    let columns =
        |cols: std::ops::Range<usize>, low: &mut [Vec3], out: &mut [Vec3], offset: usize| {
            for j in cols {
                let xj = x[j];
                let mut acc = Vec3::zeros();
                for k in cp[j]..cp[j + 1] {
                    let i = ri[k];
                    let a = val[k];
                    if i == j {
                        acc += a * xj;
                    } else {
                        acc += a * x[i];
                        if i >= offset {
                            out[i - offset] += a * xj;
                        } else {
                            low[i] += a * xj;
                        }
                    }
                }
                if j >= offset {
                    out[j - offset] += acc;
                } else {
                    low[j] += acc;
                }
            }
        };
    y.iter_mut().for_each(|v| *v = Vec3::zeros());
    if n < PARALLEL_MUL_MIN_DIM || rayon::current_num_threads() < 2 {
        columns(0..n, &mut [], y, 0);
        return;
    }
    // Split where half the entries are on each side.
    let half = cp[n] / 2;
    let h = cp.partition_point(|&c| c < half).clamp(1, n - 1);
    spill.clear();
    spill.resize(n - h, Vec3::zeros());
    let (y_low, y_high) = y.split_at_mut(h);
    rayon::join(
        || columns(0..h, y_low, spill, h),
        || columns(h..n, &mut [], y_high, h),
    );
    for (a, b) in y_high.iter_mut().zip(spill.iter()) {
        *a += b;
    }
}

/// Below this dimension [`symmetric_lower_mul_points`] runs on one thread.
const PARALLEL_MUL_MIN_DIM: usize = 1 << 15;
