//! The one place where faer's sparse Cholesky is used: symbolic analysis once, numeric values and
//! solve scratch owned by the factor, so repeated solves allocate nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Conj, MatMut, Par, Side};

use super::SparseMatrix;
use crate::mesh::Vec3;

/// How [`Cholesky::solve_points`] walks the factor `L` of `P A P^T` (`(P b)[i] = b[fwd[i]]`).
struct Columns {
    fwd: Vec<u32>,
    /// Supernodal factors: the supernodes, read in place from faer's values.
    supernodes: Vec<Supernode>,
    /// The supernodes' off-diagonal row indices (faer's, as `u32`).
    pattern: Vec<u32>,
    /// Simplicial factors: compressed columns with the diagonal first (empty when supernodal).
    ptr: Vec<usize>,
    row: Vec<u32>,
    val: Vec<f64>,
    /// Scratch: the permuted right-hand side, and one supernode's pattern rows.
    work: Vec<Vec3>,
    gathered: Vec<Vec3>,
}

/// One supernode: columns `start..start + ncols`, a column-major `(ncols + rows) x ncols` block of
/// values at `val` (diagonal block on top), its off-diagonal rows at `pattern[pat..pat + rows]`.
#[derive(Clone, Copy)]
struct Supernode {
    start: usize,
    ncols: usize,
    rows: usize,
    pat: usize,
    val: usize,
}

impl Columns {
    /// The layout of the factor `symbolic` describes (values zero for a simplicial one).
    fn pattern(symbolic: &SymbolicCholesky<usize>) -> Self {
        let n = symbolic.nrows();
        let fwd = match symbolic.perm() {
            Some(p) => p.arrays().0.iter().map(|&f| f as u32).collect(),
            None => (0..n as u32).collect(),
        };
        let mut this = Self {
            fwd,
            supernodes: Vec::new(),
            pattern: Vec::new(),
            ptr: Vec::new(),
            row: Vec::new(),
            val: Vec::new(),
            work: vec![Vec3::zeros(); n],
            gathered: Vec::new(),
        };
        match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => {
                let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
                let (rp, vp) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val());
                let mut widest = 0;
                for s in 0..sn.n_supernodes() {
                    let ncols = end[s] - begin[s];
                    let rows = (vp[s + 1] - vp[s]) / ncols - ncols;
                    let pat = this.pattern.len();
                    this.pattern
                        .extend(sn.row_idx()[rp[s]..][..rows].iter().map(|&i| i as u32));
                    this.supernodes.push(Supernode {
                        start: begin[s],
                        ncols,
                        rows,
                        pat,
                        val: vp[s],
                    });
                    widest = widest.max(rows);
                }
                this.gathered = vec![Vec3::zeros(); widest];
            }
            SymbolicCholeskyRaw::Simplicial(sp) => {
                let (cp, ri) = (sp.col_ptr(), sp.row_idx());
                this.ptr.push(0);
                for j in 0..n {
                    // Diagonal first, then the rows below it.
                    this.row.push(j as u32);
                    this.row.extend(
                        ri[cp[j]..cp[j + 1]]
                            .iter()
                            .filter(|&&i| i != j)
                            .map(|&i| i as u32),
                    );
                    this.ptr.push(this.row.len());
                }
                this.val = vec![0.0; this.row.len()];
            }
        }
        this
    }

    /// Copies a simplicial factor's `values` (faer's layout) into the columns; nothing to do for a
    /// supernodal one, which is read in place.
    fn fill(&mut self, symbolic: &SymbolicCholesky<usize>, values: &[f64]) {
        if let SymbolicCholeskyRaw::Simplicial(sp) = symbolic.raw() {
            let (cp, ri) = (sp.col_ptr(), sp.row_idx());
            let mut k = 0;
            for j in 0..sp.nrows() {
                let range = cp[j]..cp[j + 1];
                let diag = range.clone().find(|&q| ri[q] == j);
                self.val[k] = diag.map_or(0.0, |q| values[q]);
                k += 1;
                for q in range.filter(|&q| ri[q] != j) {
                    self.val[k] = values[q];
                    k += 1;
                }
            }
        }
    }

    /// `y <- L^-T L^-1 y` for a supernodal factor with values `lv`.
    fn supernodal_solve(&mut self, lv: &[f64]) {
        let y = &mut self.work;
        let g = &mut self.gathered;
        for s in &self.supernodes {
            let nr = s.ncols + s.rows;
            let block = &lv[s.val..s.val + nr * s.ncols];
            let pat = &self.pattern[s.pat..s.pat + s.rows];
            let g = &mut g[..s.rows];
            g.iter_mut().for_each(|v| *v = Vec3::zeros());
            for c in 0..s.ncols {
                let col = &block[c * nr..(c + 1) * nr];
                let yc = y[s.start + c] / col[c];
                y[s.start + c] = yc;
                for r in c + 1..s.ncols {
                    y[s.start + r] -= yc * col[r];
                }
                for (gv, &l) in g.iter_mut().zip(&col[s.ncols..]) {
                    *gv += yc * l;
                }
            }
            for (&i, gv) in pat.iter().zip(g.iter()) {
                y[i as usize] -= gv;
            }
        }
        for s in self.supernodes.iter().rev() {
            let nr = s.ncols + s.rows;
            let block = &lv[s.val..s.val + nr * s.ncols];
            let pat = &self.pattern[s.pat..s.pat + s.rows];
            let g = &mut g[..s.rows];
            for (gv, &i) in g.iter_mut().zip(pat) {
                *gv = y[i as usize];
            }
            for c in (0..s.ncols).rev() {
                let col = &block[c * nr..(c + 1) * nr];
                let mut acc = y[s.start + c];
                for r in c + 1..s.ncols {
                    acc -= y[s.start + r] * col[r];
                }
                for (gv, &l) in g.iter().zip(&col[s.ncols..]) {
                    acc -= gv * l;
                }
                y[s.start + c] = acc / col[c];
            }
        }
    }

    /// `y <- L^-T L^-1 y` for a simplicial factor.
    fn simplicial_solve(&mut self) {
        let y = &mut self.work;
        let n = y.len();
        for j in 0..n {
            let (a, e) = (self.ptr[j], self.ptr[j + 1]);
            let yj = y[j] / self.val[a];
            y[j] = yj;
            for (&r, &v) in self.row[a + 1..e].iter().zip(&self.val[a + 1..e]) {
                y[r as usize] -= yj * v;
            }
        }
        for j in (0..n).rev() {
            let (a, e) = (self.ptr[j], self.ptr[j + 1]);
            let mut acc = y[j];
            for (&r, &v) in self.row[a + 1..e].iter().zip(&self.val[a + 1..e]) {
                acc -= y[r as usize] * v;
            }
            y[j] = acc / self.val[a];
        }
    }
}

/// Systems at least this large solve blocks of right-hand sides on two threads.
const PARALLEL_SOLVE_MIN_DIM: usize = 20_000;

fn symbolic_solve_req(
    symbolic: &SymbolicCholesky<usize>,
    rhs_cols: usize,
) -> faer::dyn_stack::StackReq {
    symbolic.solve_in_place_scratch::<f64>(rhs_cols, Par::Seq)
}

/// Why a factorization failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CholeskyError {
    /// The matrix is not symmetric positive definite (numerically).
    #[error("the system matrix is not positive definite (is a component free of handles?)")]
    NotPositiveDefinite,
    /// The symbolic analysis failed (out of memory or index overflow).
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// The matrix given to a numeric factorization does not have the analysed size.
    #[error("the matrix does not have the analysed sparsity pattern")]
    Pattern,
}

/// A sparse `L L^T` factorization of a symmetric positive definite matrix, with its scratch.
///
/// Created with [`Cholesky::new`] from the lower triangle of the matrix, or in two steps with
/// [`CholeskyAnalysis`] (AMD ordering; faer picks simplicial or supernodal by the flop ratio). [`Cholesky::refactor`] reuses the symbolic analysis
/// for new values on the same pattern; [`Cholesky::solve_in_place`] allocates nothing.
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// The factor's layout for [`Cholesky::solve_points`].
    columns: Columns,
    scratch: MemBuffer,
    /// Second scratch, for solving a second block of columns on another thread.
    scratch2: MemBuffer,
    rhs_cols: usize,
}

/// The symbolic analysis of a sparsity pattern (AMD ordering, elimination tree, supernodes), ready
/// to be factored numerically by [`CholeskyAnalysis::factor`]: the split lets the analysis, which
/// needs only the pattern, run while the values are still being computed.
pub struct CholeskyAnalysis {
    symbolic: SymbolicCholesky<usize>,
    rhs_cols: usize,
}

impl CholeskyAnalysis {
    /// Analyses the pattern of the lower triangle of an SPD matrix (sorted CSC), for solves with up
    /// to `rhs_cols` right-hand sides at once.
    pub fn new(
        lower: SymbolicSparseColMatRef<'_, usize>,
        rhs_cols: usize,
    ) -> Result<Self, CholeskyError> {
        let symbolic = factorize_symbolic_cholesky(
            lower,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| CholeskyError::Symbolic(format!("{e:?}")))?;
        Ok(Self { symbolic, rhs_cols })
    }

    /// Factors `lower`, which must have the analysed pattern (else [`CholeskyError::Pattern`]).
    pub fn factor(self, lower: &SparseMatrix) -> Result<Cholesky, CholeskyError> {
        let symbolic = self.symbolic;
        if lower.nrows() != symbolic.nrows() || lower.ncols() != symbolic.ncols() {
            return Err(CholeskyError::Pattern);
        }
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(self.rhs_cols, Par::Seq));
        let req2 = symbolic_solve_req(&symbolic, self.rhs_cols);
        let columns = Columns::pattern(&symbolic);
        let mut this = Cholesky {
            values: vec![0.0; symbolic.len_val()],
            columns,
            symbolic,
            scratch: MemBuffer::new(req),
            scratch2: MemBuffer::new(req2),
            rhs_cols: self.rhs_cols,
        };
        this.refactor(lower)?;
        Ok(this)
    }
}

impl Cholesky {
    /// Analyses and factors `lower` (lower triangle of an SPD matrix, sorted CSC), preparing scratch
    /// for solves with up to `rhs_cols` right-hand sides at once.
    pub fn new(lower: &SparseMatrix, rhs_cols: usize) -> Result<Self, CholeskyError> {
        CholeskyAnalysis::new(lower.symbolic(), rhs_cols)?.factor(lower)
    }

    /// Recomputes the numeric factor for new values on the same sparsity pattern.
    pub fn refactor(&mut self, lower: &SparseMatrix) -> Result<(), CholeskyError> {
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.values,
                lower.as_ref(),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.scratch),
                Default::default(),
            )
            .map_err(|_| CholeskyError::NotPositiveDefinite)?;
        self.columns.fill(&self.symbolic, &self.values);
        Ok(())
    }

    /// Solves `A X = B` in place for a right-hand side of 3D points (row `i` of `B` is `b[i]`), on
    /// one thread, the three coordinates together: each supernode's block is read once per sweep
    /// and its off-diagonal rows are gathered or scattered once (a simplicial factor is walked
    /// column by column). No allocation.
    pub fn solve_points(&mut self, b: &mut [Vec3]) {
        let c = &mut self.columns;
        debug_assert_eq!(b.len(), c.work.len());
        for (y, &f) in c.work.iter_mut().zip(&c.fwd) {
            *y = b[f as usize];
        }
        if c.supernodes.is_empty() {
            c.simplicial_solve();
        } else {
            c.supernodal_solve(&self.values);
        }
        for (y, &f) in c.work.iter().zip(&c.fwd) {
            b[f as usize] = *y;
        }
    }

    /// Solves `A X = B` in place for the columns of `rhs` (at most the `rhs_cols` given at creation).
    ///
    /// With two or more columns on a large system, the columns are split into two blocks solved on
    /// two threads (each triangular solve is sequential and latency-bound, so two run side by side).
    pub fn solve_in_place(&mut self, rhs: MatMut<'_, f64>) {
        debug_assert!(rhs.ncols() <= self.rhs_cols);
        let llt = LltRef::new(&self.symbolic, &self.values);
        let k = rhs.ncols();
        if k >= 2 && self.dim() >= PARALLEL_SOLVE_MIN_DIM && rayon::current_num_threads() > 1 {
            let (left, right) = rhs.split_at_col_mut(k.div_ceil(2));
            let (s1, s2) = (&mut self.scratch, &mut self.scratch2);
            rayon::join(
                || llt.solve_in_place_with_conj(Conj::No, left, Par::Seq, MemStack::new(s1)),
                || llt.solve_in_place_with_conj(Conj::No, right, Par::Seq, MemStack::new(s2)),
            );
        } else {
            llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut self.scratch));
        }
    }

    /// Heap bytes of what [`Cholesky::solve_points`] keeps besides faer's factor.
    pub fn point_solve_bytes(&self) -> usize {
        let c = &self.columns;
        c.ptr.capacity() * 8
            + (c.row.capacity() + c.pattern.capacity() + c.fwd.capacity()) * 4
            + c.val.capacity() * 8
            + c.supernodes.capacity() * std::mem::size_of::<Supernode>()
            + (c.work.capacity() + c.gathered.capacity()) * 24
    }

    /// Whether faer chose the supernodal factorization (else simplicial).
    pub fn is_supernodal(&self) -> bool {
        matches!(self.symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_))
    }

    /// Number of stored values of the factor.
    pub fn factor_len(&self) -> usize {
        self.values.len()
    }

    /// Dimension of the matrix.
    pub fn dim(&self) -> usize {
        self.symbolic.nrows()
    }
}
