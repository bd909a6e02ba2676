//! The reduced global system of one handle set, built in stages: its pattern and free numbering
//! ([`ReducedPattern`]), its values ([`AssembledSystem`]), with its symbolic analysis
//! ([`PendingSystem`]), and factored ([`System`]).

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

use super::roles::{Numbering, VertexRole};
use super::ArapError;
use crate::linalg::cholesky::{amd_order, Cholesky, CholeskyAnalysis};
use crate::linalg::CholeskyError;
use crate::math::Vec3;
use crate::mesh::{cotan_laplacian, HalfedgeMesh, TriMesh, VertexId};

pub(super) const FREE_NONE: u32 = u32::MAX;

/// The reduced global system of one handle set.
pub(super) struct System {
    /// Free index of each vertex, or [`FREE_NONE`] for handles.
    pub(super) free_of: Vec<u32>,
    pub(super) free: Vec<u32>,
    /// Entries of -L between free rows and handle columns: (free row, handle index, value).
    pub(super) coupling: Vec<(u32, u32, f64)>,
    pub(super) factor: Cholesky,
    /// The factored matrix (lower triangle), kept so soft weights can change by a numeric refactor.
    pub(super) lower: crate::linalg::SparseMatrix,
    /// Per soft vertex (in soft order): index of its diagonal entry in `lower`'s values, and that
    /// entry without the soft weight.
    pub(super) soft_diag: Vec<(usize, f64)>,
    /// Rotation-independent part of the right-hand side, per free vertex (see `prepare_constant`).
    pub(super) constant: Vec<Vec3>,
    /// Numeric refactorizations so far (the matrix changes with the soft weights).
    pub(super) generation: u64,
}

/// The AMD elimination order of the free vertices (`role` in the caller's ids),
/// computed on the reduced system's pattern numbered as the caller numbers the vertices: AMD breaks
/// ties by position, so two numberings of one mesh can give factors of quite different size, and
/// this keeps the fill of the caller's. Returns caller ids in elimination order. O(V + E) plus AMD.
fn caller_elimination_order(
    connectivity: &HalfedgeMesh,
    numbering: Numbering<'_>,
    role: &[VertexRole],
) -> Result<Vec<u32>, ArapError> {
    let reduced = ReducedPattern::new(connectivity, numbering, role);
    let fwd = amd_order(reduced.pattern.as_ref())?;
    Ok(fwd.into_iter().map(|k| reduced.free[k]).collect())
}

/// The symbolic analysis of a reduced system, with the pattern it analysed.
pub(super) struct ReducedAnalysis {
    pattern: SymbolicSparseColMat<usize>,
    analysis: CholeskyAnalysis,
}

/// The symbolic analysis of the reduced system numbered internally, for the elimination order of
/// [`caller_elimination_order`]. `caller` and `internal` give the ids of `connectivity`'s vertices
/// in the caller's and the internal numbering; `caller_role` is in the caller's. It needs only the
/// connectivity, so it runs beside the renumbering of the mesh, the assembly of the system and
/// the cells' rest data. O(V + E) plus AMD and the symbolic factorization.
pub(super) fn reduced_analysis(
    connectivity: &HalfedgeMesh,
    caller: Numbering<'_>,
    internal: Numbering<'_>,
    caller_role: &[VertexRole],
) -> Result<ReducedAnalysis, ArapError> {
    let elimination = caller_elimination_order(connectivity, caller, caller_role)?;
    let n = caller_role.len();
    let caller_of_internal = |k: usize| caller.caller_of(internal.vertex_of(k).idx());
    let role: Vec<VertexRole> = (0..n).map(|k| caller_role[caller_of_internal(k)]).collect();
    let reduced = ReducedPattern::new(connectivity, internal, &role);
    let fwd: Vec<usize> = elimination
        .iter()
        .map(|&c| {
            let k = internal.caller_of(caller.vertex_of(c as usize).idx());
            reduced.free_of[k] as usize
        })
        .collect();
    let analysis = CholeskyAnalysis::with_order(reduced.pattern.as_ref(), &fwd, 3)?;
    Ok(ReducedAnalysis {
        pattern: reduced.pattern,
        analysis,
    })
}

/// Free numbering of a handle set and the sparsity pattern of its reduced system: the lower
/// triangle of the free-free block of the Laplacian (mesh adjacency plus the diagonal, rows sorted).
/// The unknowns are the free vertices in the order of the ids of `numbering` (see [`Numbering`]),
/// and `role` and `free` use those ids.
struct ReducedPattern {
    free_of: Vec<u32>,
    free: Vec<u32>,
    pattern: SymbolicSparseColMat<usize>,
}

impl ReducedPattern {
    /// O(V + E) from the connectivity alone.
    fn new(connectivity: &HalfedgeMesh, numbering: Numbering<'_>, role: &[VertexRole]) -> Self {
        let n = role.len();
        let mut free_of = vec![FREE_NONE; n];
        let mut free = Vec::with_capacity(n);
        for (c, &r) in role.iter().enumerate() {
            if r != VertexRole::Handle {
                free_of[c] = free.len() as u32;
                free.push(c as u32);
            }
        }
        let nu = free.len();
        let mut col_ptr = Vec::with_capacity(nu + 1);
        let mut rows = Vec::with_capacity(nu * 4);
        col_ptr.push(0);
        for (jf, &c) in free.iter().enumerate() {
            let start = rows.len();
            rows.push(jf);
            for u in connectivity.one_ring(numbering.vertex_of(c as usize)) {
                let uf = free_of[numbering.caller_of(u.idx())];
                if uf != FREE_NONE && uf as usize > jf {
                    rows.push(uf as usize);
                }
            }
            rows[start..].sort_unstable();
            col_ptr.push(rows.len());
        }
        let pattern = SymbolicSparseColMat::new_checked(nu, nu, col_ptr, None, rows);
        Self {
            free_of,
            free,
            pattern,
        }
    }
}

/// A reduced system assembled on the internal mesh, not yet analysed.
pub(super) struct AssembledSystem {
    free_of: Vec<u32>,
    free: Vec<u32>,
    coupling: Vec<(u32, u32, f64)>,
    lower: crate::linalg::SparseMatrix,
    soft_diag: Vec<(usize, f64)>,
}

impl AssembledSystem {
    /// Lower triangle of `(-L)_UU + W / kappa` and the coupling block `(-L)_UB` (`role`, handles
    /// and soft targets in `mesh`'s ids). Returns the cotangent Laplacian too. O(V + F).
    pub(super) fn new(
        mesh: &TriMesh,
        role: &[VertexRole],
        handles: &[VertexId],
        soft: &[(VertexId, f64)],
        kappa: f64,
    ) -> Result<(Self, crate::linalg::SparseMatrix), ArapError> {
        let ReducedPattern {
            free_of,
            free,
            pattern,
        } = ReducedPattern::new(&mesh.connectivity, Numbering::IDENTITY, role);
        let laplacian = cotan_laplacian(mesh);
        let (vals, coupling, soft_diag) =
            assemble(&laplacian, &pattern, &free_of, handles, soft, kappa);
        let system = Self {
            free_of,
            free,
            coupling,
            lower: SparseColMat::new(pattern, vals?),
            soft_diag,
        };
        Ok((system, laplacian))
    }

    /// Pairs the system with its symbolic analysis, which must be of its pattern (else
    /// [`CholeskyError::Pattern`]: both are built from one connectivity, so this is a check of
    /// an invariant, O(nnz)).
    pub(super) fn analysed(self, reduced: ReducedAnalysis) -> Result<PendingSystem, ArapError> {
        let (a, b) = (self.lower.symbolic(), reduced.pattern.as_ref());
        if a.nrows() != b.nrows() || a.col_ptr() != b.col_ptr() || a.row_idx() != b.row_idx() {
            return Err(ArapError::Factorization(CholeskyError::Pattern));
        }
        Ok(PendingSystem {
            assembled: self,
            analysis: reduced.analysis,
        })
    }
}

/// A reduced system assembled and analysed, not yet factored numerically.
pub(super) struct PendingSystem {
    assembled: AssembledSystem,
    analysis: CholeskyAnalysis,
}

impl PendingSystem {
    /// The numeric factorization: O(flops of the factor), on two threads when the factor is large.
    pub(super) fn factor(self) -> Result<System, ArapError> {
        let a = self.assembled;
        let factor = self.analysis.factor(&a.lower)?;
        let nu = a.free.len();
        Ok(System {
            free_of: a.free_of,
            free: a.free,
            coupling: a.coupling,
            factor,
            lower: a.lower,
            soft_diag: a.soft_diag,
            constant: vec![Vec3::zeros(); nu],
            generation: 0,
        })
    }
}

/// Values of the reduced system on `pattern` (`(-L)_UU` plus the soft weights over `kappa` on the
/// diagonal), the coupling entries `(free row, handle index, value)` of `(-L)_UB`, and per soft
/// vertex the position of its diagonal value with that value without the weight.
#[allow(clippy::type_complexity)]
fn assemble(
    laplacian: &crate::linalg::SparseMatrix,
    pattern: &SymbolicSparseColMat<usize>,
    free_of: &[u32],
    handles: &[VertexId],
    soft: &[(VertexId, f64)],
    kappa: f64,
) -> (
    Result<Vec<f64>, ArapError>,
    Vec<(u32, u32, f64)>,
    Vec<(usize, f64)>,
) {
    let n = free_of.len();
    let mut handle_of = vec![FREE_NONE; n];
    for (k, h) in handles.iter().enumerate() {
        handle_of[h.idx()] = k as u32;
    }
    let mut soft_diag = vec![0.0; n];
    for &(v, w) in soft {
        soft_diag[v.idx()] = w / kappa;
    }
    let mut diag_pos = vec![usize::MAX; n];
    let (sym, val) = laplacian.parts();
    let (cp, ri) = (sym.col_ptr(), sym.row_idx());
    let (pp, pr) = (pattern.col_ptr(), pattern.row_idx());
    let mut vals = Vec::with_capacity(pr.len());
    let mut coupling = Vec::new();
    let mut consistent = true;
    for j in 0..n {
        let jf = free_of[j];
        if jf == FREE_NONE {
            continue;
        }
        let jf = jf as usize;
        for k in cp[j]..cp[j + 1] {
            let i = ri[k];
            let q = -val[k];
            let i_f = free_of[i];
            if i_f == FREE_NONE {
                coupling.push((jf as u32, handle_of[i], q));
            } else if i_f as usize >= jf {
                consistent &= pr.get(vals.len()) == Some(&(i_f as usize));
                if i == j {
                    diag_pos[i] = vals.len();
                }
                vals.push(if i == j { q + soft_diag[i] } else { q });
            }
        }
        consistent &= vals.len() == pp[jf + 1];
    }
    let soft_diag = soft
        .iter()
        .map(|&(v, _)| {
            let k = diag_pos[v.idx()];
            (k, vals.get(k).map_or(0.0, |x| x - soft_diag[v.idx()]))
        })
        .collect();
    let vals = if consistent && vals.len() == pr.len() {
        Ok(vals)
    } else {
        // The Laplacian's pattern is the mesh adjacency plus the diagonal, so this cannot happen
        // on a validated mesh; should it, the factorization is refused rather than run wrong.
        Err(ArapError::Factorization(CholeskyError::Pattern))
    };
    (vals, coupling, soft_diag)
}
