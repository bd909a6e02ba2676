//! The sparse Cholesky factorization: faer's ordering and symbolic analysis, done once; the
//! numeric factorization of a supernodal factor by darts (`supernodal_llt`, two threads along the
//! elimination tree), of a simplicial one by faer; values and solve scratch owned by the factor,
//! so refactorizations and repeated solves allocate nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Conj, MatMut, Par, Side};

use super::CholeskyError;

use super::diagonal_update::DiagonalUpdater;
use super::point_solve::PointSolver;
use super::supernodal_llt::SupernodalLlt;
use super::SparseMatrix;
use crate::math::Vec3;

/// Systems at least this large solve blocks of right-hand sides on two threads.
const PARALLEL_SOLVE_MIN_DIM: usize = 20_000;

fn symbolic_solve_req(
    symbolic: &SymbolicCholesky<usize>,
    rhs_cols: usize,
) -> faer::dyn_stack::StackReq {
    symbolic.solve_in_place_scratch::<f64>(rhs_cols, Par::Seq)
}

/// A sparse `L L^T` factorization of a symmetric positive definite matrix, with its scratch.
///
/// Created with [`Cholesky::new`] from the lower triangle of the matrix, or in two steps with
/// [`CholeskyAnalysis`] (AMD ordering; faer picks simplicial or supernodal by the flop ratio).
/// A supernodal factor is computed by darts' left-looking factorization on two threads (see
/// `supernodal_llt`), a simplicial one by faer. [`Cholesky::refactor`] reuses the symbolic
/// analysis for new values on the same pattern; [`Cholesky::solve_in_place`] allocates nothing.
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// The factor's layout for [`Cholesky::solve_points`].
    points: PointSolver,
    /// darts' numeric factorization of a supernodal factor (a simplicial one uses faer's).
    numeric: Option<SupernodalLlt>,
    /// Rank-one updates of a simplicial factor whose diagonal grows.
    updater: Option<DiagonalUpdater>,
    /// Whether `values` hold the factor of the last matrix given (false after a failed
    /// refactorization, so the next change refactors rather than updates).
    valid: bool,
    scratch: MemBuffer,
    /// Second scratch, for solving a second block of columns on another thread.
    scratch2: MemBuffer,
    rhs_cols: usize,
}

/// The approximate minimum degree elimination order (Amestoy, Davis & Duff) of a symmetric
/// pattern given by its lower triangle (CSC, rows sorted within each column, no duplicates):
/// `fwd[p]` is the unknown eliminated at position `p`. AMD breaks ties by position, so the
/// numbering of the unknowns influences the fill. O(nnz) memory; roughly O(nnz) time on meshes.
/// The order of a pattern met recently is remembered (`linalg::ordering_cache`): the second call
/// with it orders nothing.
///
/// # Errors
///
/// [`CholeskyError::Pattern`] when `lower` is not square, [`CholeskyError::Symbolic`] when faer's
/// ordering fails (index overflow).
pub fn amd_order(lower: SymbolicSparseColMatRef<'_, usize>) -> Result<Vec<usize>, CholeskyError> {
    let n = lower.nrows();
    if lower.ncols() != n {
        return Err(CholeskyError::Pattern);
    }
    let order = super::ordering_cache::order_of(lower, || compute_amd(lower))?;
    Ok(order.as_ref().clone())
}

/// AMD itself (see [`amd_order`], which remembers its results).
fn compute_amd(lower: SymbolicSparseColMatRef<'_, usize>) -> Result<Vec<usize>, CholeskyError> {
    let n = lower.nrows();
    let nnz = lower.compute_nnz();
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let mut buf = MemBuffer::new(amd::order_scratch::<usize>(n, nnz));
    amd::order(
        &mut fwd,
        &mut inv,
        lower,
        amd::Control::default(),
        MemStack::new(&mut buf),
    )
    .map_err(|e| CholeskyError::Symbolic(format!("{e:?}")))?;
    Ok(fwd)
}

/// The symbolic analysis of a sparsity pattern (AMD ordering, elimination tree, supernodes), ready
/// to be factored numerically by [`CholeskyAnalysis::factor`]: the split lets the analysis, which
/// needs only the pattern, run while the values are still being computed.
pub struct CholeskyAnalysis {
    symbolic: SymbolicCholesky<usize>,
    points: PointSolver,
    numeric: Option<SupernodalLlt>,
    updater: Option<DiagonalUpdater>,
    rhs_cols: usize,
}

impl CholeskyAnalysis {
    /// Analyses the pattern of the lower triangle of an SPD matrix (sorted CSC), for solves with up
    /// to `rhs_cols` right-hand sides at once, in [`amd_order`]'s order (remembered for a pattern
    /// met recently).
    ///
    /// # Errors
    ///
    /// [`CholeskyError::Symbolic`] when the symbolic analysis fails (out of memory or index
    /// overflow, including more entries than darts' supernodal plan addresses with 32-bit offsets),
    /// [`CholeskyError::Pattern`] when `lower` has an entry outside the lower triangle's analysed
    /// structure.
    pub fn new(
        lower: SymbolicSparseColMatRef<'_, usize>,
        rhs_cols: usize,
    ) -> Result<Self, CholeskyError> {
        let fwd = amd_order(lower)?;
        Self::with_order(lower, &fwd, rhs_cols)
    }

    /// [`CholeskyAnalysis::new`] with a given elimination order: `fwd[p]` is the unknown
    /// eliminated at position `p` (a permutation, else [`CholeskyError::Pattern`]).
    ///
    /// # Errors
    ///
    /// [`CholeskyError::Pattern`] when `fwd` is not a permutation of `0..n`, otherwise the errors
    /// of [`CholeskyAnalysis::new`].
    pub fn with_order(
        lower: SymbolicSparseColMatRef<'_, usize>,
        fwd: &[usize],
        rhs_cols: usize,
    ) -> Result<Self, CholeskyError> {
        let n = lower.nrows();
        let mut inv = vec![usize::MAX; n];
        if fwd.len() != n {
            return Err(CholeskyError::Pattern);
        }
        for (p, &k) in fwd.iter().enumerate() {
            if k >= n || inv[k] != usize::MAX {
                return Err(CholeskyError::Pattern);
            }
            inv[k] = p;
        }
        let perm = PermRef::new_checked(fwd, &inv, n);
        let symbolic = factorize_symbolic_cholesky(
            lower,
            Side::Lower,
            SymmetricOrdering::Custom(perm),
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| CholeskyError::Symbolic(format!("{e:?}")))?;
        Self::planned(symbolic, lower, rhs_cols)
    }

    /// Adds what else depends only on the pattern: the layout of the point solves and, for a
    /// supernodal factor, the plan of the numeric factorization.
    fn planned(
        symbolic: SymbolicCholesky<usize>,
        lower: SymbolicSparseColMatRef<'_, usize>,
        rhs_cols: usize,
    ) -> Result<Self, CholeskyError> {
        let points = PointSolver::new(&symbolic);
        let perm = symbolic.perm();
        let inv = perm.as_ref().map(|p| p.arrays().1);
        let (numeric, updater) = match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(_) => {
                (Some(SupernodalLlt::new(points.layout(), lower, inv)?), None)
            }
            SymbolicCholeskyRaw::Simplicial(sp) => (None, DiagonalUpdater::new(sp, inv)),
        };
        Ok(Self {
            symbolic,
            points,
            numeric,
            updater,
            rhs_cols,
        })
    }

    /// Factors `lower`, which must have the analysed pattern (else [`CholeskyError::Pattern`]).
    ///
    /// # Errors
    ///
    /// [`CholeskyError::Pattern`] when `lower` does not have the analysed size or pattern,
    /// [`CholeskyError::NotPositiveDefinite`] when a pivot is not positive.
    pub fn factor(self, lower: &SparseMatrix) -> Result<Cholesky, CholeskyError> {
        let symbolic = self.symbolic;
        if lower.nrows() != symbolic.nrows() || lower.ncols() != symbolic.ncols() {
            return Err(CholeskyError::Pattern);
        }
        let solve_req = symbolic_solve_req(&symbolic, self.rhs_cols);
        let req = match self.numeric {
            Some(_) => solve_req,
            None => symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                .or(solve_req),
        };
        let mut this = Cholesky {
            values: vec![0.0; symbolic.len_val()],
            points: self.points,
            numeric: self.numeric,
            updater: self.updater,
            valid: false,
            symbolic,
            scratch: MemBuffer::new(req),
            scratch2: MemBuffer::new(solve_req),
            rhs_cols: self.rhs_cols,
        };
        this.refactor(lower)?;
        Ok(this)
    }
}

impl Cholesky {
    /// Analyses and factors `lower` (lower triangle of an SPD matrix, sorted CSC), preparing scratch
    /// for solves with up to `rhs_cols` right-hand sides at once.
    ///
    /// # Errors
    ///
    /// The errors of [`CholeskyAnalysis::new`] and of [`CholeskyAnalysis::factor`].
    pub fn new(lower: &SparseMatrix, rhs_cols: usize) -> Result<Self, CholeskyError> {
        CholeskyAnalysis::new(lower.symbolic(), rhs_cols)?.factor(lower)
    }

    /// Recomputes the numeric factor for new values on the same sparsity pattern.
    ///
    /// # Errors
    ///
    /// [`CholeskyError::NotPositiveDefinite`] when a pivot is not positive (the factor's values are
    /// then invalid until a successful refactorization), [`CholeskyError::Pattern`] when `lower`
    /// does not have the analysed pattern.
    pub fn refactor(&mut self, lower: &SparseMatrix) -> Result<(), CholeskyError> {
        self.valid = false;
        if let Some(numeric) = &mut self.numeric {
            numeric.factor(self.points.layout(), lower.val(), &mut self.values)?;
            self.valid = true;
            return Ok(());
        }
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
        self.points.fill(&self.symbolic, &self.values);
        if let Some(u) = &mut self.updater {
            u.refactored();
        }
        self.valid = true;
        Ok(())
    }

    /// Adds `d` to the diagonal entry of unknown `i` for each `(i, d)` of `changes`, with `lower`
    /// already holding the new values. A valid simplicial factor whose diagonal only grows (every `d >=
    /// 0`) is updated by one rank-one update per change, along the elimination-tree path of its
    /// column (`linalg::diagonal_update`), when that is less work than a refactorization; otherwise
    /// (and always for a supernodal factor) `lower` is refactored. No allocation.
    ///
    /// # Errors
    ///
    /// As [`Cholesky::refactor`] when it refactors; updates do not fail.
    pub fn add_to_diagonal<I>(
        &mut self,
        lower: &SparseMatrix,
        changes: I,
    ) -> Result<(), CholeskyError>
    where
        I: Iterator<Item = (usize, f64)> + Clone,
    {
        let (Some(updater), SymbolicCholeskyRaw::Simplicial(sp), true) =
            (&mut self.updater, self.symbolic.raw(), self.valid)
        else {
            return self.refactor(lower);
        };
        if !updater.worth_updating(changes.clone()) {
            return self.refactor(lower);
        }
        let mirror = self.points.simplicial_values_mut();
        debug_assert_eq!(mirror.len(), self.values.len());
        for (i, d) in changes {
            updater.add(sp, &mut self.values, mirror, i, d);
        }
        Ok(())
    }

    /// Solves `A X = B` in place for a right-hand side of 3D points (row `i` of `B` is `b[i]`),
    /// the three coordinates together: each supernode's block is read once per sweep, its
    /// off-diagonal rows gathered or scattered once; a large supernodal factor is split over two
    /// threads along its elimination tree (a postordered subtree beside the rest, then the path to
    /// the root alone), so no two threads write the same row. No allocation.
    pub fn solve_points(&mut self, b: &mut [Vec3]) {
        self.points.solve(&self.values, b);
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

    /// Heap bytes of what [`Cholesky::solve_points`] and darts' numeric factorization keep
    /// besides the factor's values and faer's symbolic structure.
    pub fn point_solve_bytes(&self) -> usize {
        self.points.heap_bytes()
            + self.numeric.as_ref().map_or(0, SupernodalLlt::heap_bytes)
            + self.updater.as_ref().map_or(0, DiagonalUpdater::heap_bytes)
    }

    /// Whether the numeric factorization is darts' supernodal one split over two threads (large
    /// supernodal factors whose elimination tree balances; used when rayon has two threads or
    /// more). Simplicial factors are computed by faer.
    #[cfg(test)]
    fn factorization_is_split(&self) -> bool {
        self.numeric.as_ref().is_some_and(SupernodalLlt::is_split)
    }

    /// Whether [`Cholesky::solve_points`] splits the factor over two threads (large supernodal
    /// factors whose elimination tree balances; used when rayon has two threads or more).
    #[cfg(test)]
    fn point_solve_is_split(&self) -> bool {
        self.points.is_split()
    }

    /// Rank-one updates since the last refactorization (`None` for a factor that is not updated).
    #[cfg(test)]
    fn updates_since_refactor(&self) -> Option<usize> {
        self.updater.as_ref().map(DiagonalUpdater::since_refactor)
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use faer::sparse::{SparseColMat, Triplet};

    use super::Cholesky;
    use crate::linalg::triplets;
    use crate::math::Vec3;
    use crate::mesh::cotan_laplacian;
    use crate::mesh::subdivide::upsample;

    /// The lower triangle of `-L + 0.1 I` for `mesh`'s cotangent Laplacian `L`.
    fn shifted_lower(mesh: &crate::mesh::TriMesh) -> SparseColMat<usize, f64> {
        let l = cotan_laplacian(mesh);
        let n = l.nrows();
        let entries: Vec<_> = triplets(&l)
            .filter(|&(i, j, _)| i >= j)
            .map(|(i, j, v)| Triplet::new(i, j, if i == j { 0.1 - v } else { -v }))
            .collect();
        SparseColMat::try_new_from_triplets(n, n, &entries).expect("in range")
    }

    /// The factor of the twice-upsampled body (`-L + 0.1 I`, the system of the integration test
    /// comparing darts' supernodal factorization with faer's) is supernodal, and both its numeric
    /// factorization and its point solve are split over two threads, so that test covers the
    /// two-thread paths.
    #[test]
    fn a_large_body_factor_is_split_over_two_threads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/makehuman/body_apose.obj");
        let body = crate::io::read_trimesh(&path).expect("the bundled body is a valid mesh");
        let mesh = upsample(&body, 2).expect("the body upsamples");
        let lower = shifted_lower(&mesh);
        let chol = Cholesky::new(&lower, 3).expect("-L + 0.1 I is positive definite");
        assert!(chol.is_supernodal());
        assert!(chol.factorization_is_split());
        assert!(chol.point_solve_is_split());
    }

    /// `-L + 0.1 I` of a garment template (lower triangle) and the positions of its diagonal
    /// entries in the values.
    fn garment_system() -> (SparseColMat<usize, f64>, Vec<usize>) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/templates/short-pants.obj");
        let mesh = crate::io::read_trimesh(&path).expect("the bundled template is a valid mesh");
        let lower = shifted_lower(&mesh);
        let n = lower.nrows();
        let (cp, ri) = (lower.symbolic().col_ptr(), lower.symbolic().row_idx());
        let diag = (0..n)
            .map(|j| {
                (cp[j]..cp[j + 1])
                    .find(|&q| ri[q] == j)
                    .expect("a diagonal entry")
            })
            .collect();
        (lower, diag)
    }

    /// The largest coordinate difference of two solves of `b` relative to the largest coordinate.
    fn solve_difference(a: &mut Cholesky, b: &mut Cholesky, rhs: &[Vec3]) -> f64 {
        let (mut x, mut y) = (rhs.to_vec(), rhs.to_vec());
        a.solve_points(&mut x);
        b.solve_points(&mut y);
        let scale = y.iter().map(|p| p.amax()).fold(0.0, f64::max);
        x.iter()
            .zip(&y)
            .map(|(p, q)| (p - q).amax())
            .fold(0.0, f64::max)
            / scale
    }

    /// Growing diagonal entries are folded into a simplicial factor by rank-one updates, and the
    /// updated factor solves as a fresh factorization of the grown matrix does (1e-12 relative,
    /// over rounds of growth); a shrinking entry refactors, also correctly.
    #[test]
    fn a_factor_updated_for_a_growing_diagonal_solves_as_a_fresh_one() {
        let (mut lower, diag) = garment_system();
        let n = lower.nrows();
        let mut chol = Cholesky::new(&lower, 3).expect("-L + 0.1 I is positive definite");
        assert!(
            !chol.is_supernodal(),
            "a garment template's factor is simplicial"
        );
        let rhs: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i as f64).sin(), (0.3 * i as f64).cos(), 1.0))
            .collect();
        let mut updates = 0;
        for round in 0..6 {
            // A few vertices spread over the mesh gain weights of very different sizes.
            let changes: Vec<(usize, f64)> = (0..5)
                .map(|k| ((round * 131 + k * 97) % n, 10f64.powi(k as i32 - 2)))
                .collect();
            for &(i, d) in &changes {
                lower.val_mut()[diag[i]] += d;
            }
            chol.add_to_diagonal(&lower, changes.iter().copied())
                .expect("updates do not fail");
            updates += changes.len();
            assert_eq!(chol.updates_since_refactor(), Some(updates));
            let mut fresh = Cholesky::new(&lower, 3).expect("still positive definite");
            let diff = solve_difference(&mut chol, &mut fresh, &rhs);
            assert!(diff < 1e-12, "round {round}: relative difference {diff:e}");
        }
        let shrink = [(diag.len() / 2, -0.05)];
        lower.val_mut()[diag[shrink[0].0]] += shrink[0].1;
        chol.add_to_diagonal(&lower, shrink.iter().copied())
            .expect("still positive definite");
        assert_eq!(
            chol.updates_since_refactor(),
            Some(0),
            "a shrinking entry refactors"
        );
        let mut fresh = Cholesky::new(&lower, 3).expect("still positive definite");
        assert!(solve_difference(&mut chol, &mut fresh, &rhs) < 1e-12);
    }
}
