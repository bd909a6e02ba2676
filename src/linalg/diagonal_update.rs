//! Rank-one updates of a simplicial Cholesky factor for a matrix whose diagonal grows: `A + d e_i
//! e_i^T` with `d > 0` keeps `A`'s pattern, so `L`'s pattern holds the new factor too, and the
//! update walks only the elimination-tree path from `i`'s column to the root (Davis & Hager,
//! "Modifying a sparse Cholesky factorization", 1999) instead of refactoring every column.
//!
//! Each update applies the plane rotations of the dense method (Gill, Golub, Murray & Saunders
//! 1974) to the columns of the path: for column `j` with pivot `l = L[j, j]` and the update
//! vector's entry `w_j`, `r = hypot(l, w_j)`, `c = r / l`, `s = w_j / l`, then `L[j, j] = r` and
//! for each row `i` below it `L[i, j] <- (L[i, j] + s w_i) / c`, `w_i <- c w_i - s L[i, j]`. An
//! update never fails (`r >= l > 0`) and is backward stable; the factor is still refactored from
//! scratch when updating would cost more, when the matrix shrinks anywhere, and after as many
//! updates as the matrix has rows, so rounding cannot build up.

use faer::sparse::linalg::cholesky::simplicial::SymbolicSimplicialCholesky;

/// Flops of one entry of a rank-one update (two multiply-adds, a division, a multiplication)
/// against one multiply-add of the left-looking factorization.
const FLOPS_PER_UPDATED_ENTRY: usize = 4;

/// What the updates of one simplicial factor need besides its values.
pub(crate) struct DiagonalUpdater {
    /// Elimination-tree parent of each column (`usize::MAX` at a root).
    parent: Vec<usize>,
    /// Entries of the columns on the path from each column to its root (its update's work).
    path_entries: Vec<usize>,
    /// `inv[i]`: the column of the matrix's unknown `i` in the factor (its elimination position).
    inv: Vec<usize>,
    /// Scratch: the update vector (zero between updates).
    w: Vec<f64>,
    /// Multiply-adds of a numeric refactorization, `sum_j nnz(L[:, j])^2`.
    refactor_work: usize,
    /// Rank-one updates since the last refactorization.
    since_refactor: usize,
}

impl DiagonalUpdater {
    /// The elimination tree and work estimates of `symbolic`, with `inv` its permutation's inverse
    /// (`None` for the identity). `None` unless every column stores its diagonal first (faer's
    /// layout, which the point solves' copy of the values then shares entry for entry; otherwise
    /// nothing is updated and every change refactors).
    pub fn new(
        symbolic: &SymbolicSimplicialCholesky<usize>,
        inv: Option<&[usize]>,
    ) -> Option<Self> {
        let n = symbolic.nrows();
        let (cp, ri) = (symbolic.col_ptr(), symbolic.row_idx());
        let mut parent = vec![usize::MAX; n];
        let mut refactor_work = 0usize;
        for j in 0..n {
            let range = cp[j]..cp[j + 1];
            if ri.get(cp[j]) != Some(&j) || range.is_empty() {
                return None;
            }
            parent[j] = ri[range.clone()]
                .iter()
                .copied()
                .filter(|&i| i > j)
                .min()
                .unwrap_or(usize::MAX);
            refactor_work = refactor_work.saturating_add(range.len().saturating_mul(range.len()));
        }
        // A parent comes after its child, so the path costs fill from the root down.
        let mut path_entries = vec![0usize; n];
        for j in (0..n).rev() {
            let own = cp[j + 1] - cp[j];
            path_entries[j] = match parent[j] {
                usize::MAX => own,
                p => own.saturating_add(path_entries[p]),
            };
        }
        Some(Self {
            parent,
            path_entries,
            inv: inv.map_or_else(|| (0..n).collect(), <[usize]>::to_vec),
            w: vec![0.0; n],
            refactor_work,
            since_refactor: 0,
        })
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        (self.parent.len() + self.path_entries.len() + self.inv.len()) * size_of::<usize>()
            + self.w.len() * size_of::<f64>()
    }

    /// Rank-one updates since the last refactorization.
    #[cfg(test)]
    pub fn since_refactor(&self) -> usize {
        self.since_refactor
    }

    /// Notes that the factor was just refactored from scratch.
    pub fn refactored(&mut self) {
        self.since_refactor = 0;
    }

    /// Whether adding `changes` (`(unknown, d)`) to the diagonal is done better by updates than by a
    /// refactorization: every `d` finite and `>= 0` (the matrix only grows), the updates' work
    /// below a refactorization's, and the count since the last refactorization under the size.
    pub fn worth_updating(&self, changes: impl Iterator<Item = (usize, f64)>) -> bool {
        let (mut work, mut count) = (0usize, 0usize);
        for (i, d) in changes {
            let Some(&j) = self.inv.get(i) else {
                return false;
            };
            if !(d.is_finite() && d >= 0.0) {
                return false;
            }
            if d > 0.0 {
                work = work.saturating_add(self.path_entries[j]);
                count += 1;
            }
        }
        work.saturating_mul(FLOPS_PER_UPDATED_ENTRY) < self.refactor_work
            && self.since_refactor + count <= self.inv.len()
    }

    /// Updates the factor's `values` (faer's simplicial layout, `symbolic`'s, the diagonal first
    /// in each column) from `L L^T = A` to `L L^T = A + d e_i e_i^T` for unknown `i` and `d > 0`
    /// (`d <= 0` does nothing), writing each new entry into `mirror` too (the point solves' copy,
    /// the same layout). O(entries on the path from `i`'s column to its root); no allocation.
    pub fn add(
        &mut self,
        symbolic: &SymbolicSimplicialCholesky<usize>,
        values: &mut [f64],
        mirror: &mut [f64],
        i: usize,
        d: f64,
    ) {
        if d.is_nan() || d <= 0.0 {
            return;
        }
        let (cp, ri) = (symbolic.col_ptr(), symbolic.row_idx());
        let w = &mut self.w;
        let mut j = self.inv[i];
        w[j] = d.sqrt();
        while j != usize::MAX {
            let wj = std::mem::take(&mut w[j]);
            if wj != 0.0 {
                let q = cp[j];
                let l = values[q];
                let r = l.hypot(wj);
                let (c, s) = (r / l, wj / l);
                (values[q], mirror[q]) = (r, r);
                for q in cp[j] + 1..cp[j + 1] {
                    let row = ri[q];
                    let lij = (values[q] + s * w[row]) / c;
                    w[row] = c * w[row] - s * lij;
                    (values[q], mirror[q]) = (lij, lij);
                }
            }
            j = self.parent[j];
        }
        self.since_refactor += 1;
    }
}
