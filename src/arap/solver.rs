//! The ARAP problem: set-up (weights, reduced system, Cholesky factor) and local/global iterations.

use std::time::{Duration, Instant};

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use nalgebra::Matrix3;
use rayon::prelude::*;

use super::anderson::Anderson;
use super::cells::Cells;
use super::quasi_newton::{axpy, combine, dot, Lbfgs};
use super::rotation::{fit_rotations_warm, LANES};
use super::{ArapEnergy, ArapError};
use crate::linalg::cholesky::{amd_order, Cholesky, CholeskyAnalysis, CholeskyError};
use crate::linalg::sparse::symmetric_lower_mul_points;
use crate::mesh::topology::connected_components;
use crate::mesh::{cotan_laplacian, HalfedgeMesh, TriMesh, Vec3, VertexId};

const FREE_NONE: u32 = u32::MAX;
/// Points per parallel task in the gathers and scatters of free vertices.
const POINT_TASK: usize = 4096;

/// L-BFGS: Armijo's sufficient-decrease constant.
const LBFGS_ARMIJO: f64 = 1e-4;
/// L-BFGS: a clipped step whose decrease is at least this fraction of the linear prediction
/// doubles the trust radius (a quadratic model's exact minimiser gives 1/2).
const LBFGS_GROW: f64 = 0.35;
/// L-BFGS: bound on the initial inverse-Hessian scale `s^T A s / s^T y` (the energy is softer
/// than `A` along slow modes, never stiffer by much; larger bounds overshoot stiff directions).
const LBFGS_MAX_GAMMA: f64 = 4.0;
/// L-BFGS: energy changes below this times [`Arap`]'s `energy_scale` are taken as round-off.
const LBFGS_NOISE: f64 = 1e-13;
/// L-BFGS: iterations between exact products `A x` (in between, updated by linearity).
const LBFGS_EXACT_PRODUCT: usize = 10;

/// How the local/global iterations are accelerated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum Acceleration {
    /// Plain local/global iterations, as libigl's `arap_solve`.
    #[default]
    None,
    /// Anderson acceleration (Peng et al. 2018) with a window of the last `window` iterates; an
    /// extrapolation that raises the energy is replaced by the plain iterate. The extrapolation is
    /// a Galerkin projection in the global matrix's norm that turns round modes of negative
    /// curvature (saddle-free) and stays within a trust region (`src/arap/anderson.rs` describes
    /// it). Each iteration costs a plain one plus a sparse product and `O(window V)`; a rejection
    /// costs one more local step.
    Anderson {
        /// History length `m >= 1` (5 is Peng et al.'s choice).
        window: usize,
    },
    /// L-BFGS on the energy with the prefactored global matrix as initial inverse Hessian (Liu,
    /// Bouaziz & Kavan 2017), in a trust region measured in that matrix's norm; a step that does
    /// not decrease the energy enough is shortened once, then replaced by the plain iterate. Each
    /// iteration costs one local step, one solve and `O(memory V)`, like a plain iteration plus a
    /// sparse product. Where a soft mode (a long twist, a large bend) makes plain iterations crawl it
    /// needs about as many iterations as Anderson, and fewer on short, wide twists.
    Lbfgs {
        /// Curvature pairs kept, `>= 1`: 3 to 8 need about as many iterations here, and each pair
        /// costs four passes over the free positions per iteration, so 3 is a good choice.
        memory: usize,
    },
}

/// Options of [`Arap::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveOptions {
    /// Maximum number of local/global iterations (libigl's `max_iter`).
    pub max_iterations: usize,
    /// Stop when the relative energy change `|E_k - E_{k+1}| / max(|E_k|, |E_{k+1}|)` falls to this
    /// value or below;
    /// `0` disables the early stop, so exactly `max_iterations` iterations run.
    pub tolerance: f64,
    /// Plain, Anderson-accelerated or L-BFGS iterations.
    pub acceleration: Acceleration,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-8,
            acceleration: Acceleration::None,
        }
    }
}

/// Wall-clock time spent in each phase of [`Arap::solve`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Covariances, rotation fits and energies.
    pub local: Duration,
    /// Right-hand sides and triangular solves.
    pub global: Duration,
    /// The triangular solves alone (part of `global`).
    pub solve: Duration,
    /// Acceleration bookkeeping: Anderson's extrapolation, L-BFGS's vector updates and its
    /// trust-region product (its solve is counted in `solve` and `global`).
    pub acceleration: Duration,
}

/// What a solve did.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveReport {
    /// Local/global iterations run.
    pub iterations: usize,
    /// True when the relative energy change reached the tolerance.
    pub converged: bool,
    /// Energy of the initial guess (handles written) and after each iteration; the last entry is the
    /// energy of the returned positions. Includes the soft-target term.
    pub energies: Vec<f64>,
    /// Iterations where the accelerated step was not kept and the plain iterate was taken instead
    /// (Anderson: the extrapolation raised the energy; L-BFGS: no sufficient decrease even after
    /// shortening the step).
    pub rejections: usize,
    /// Time per phase.
    pub times: PhaseTimes,
}

impl SolveReport {
    /// The energy of the returned positions.
    pub fn final_energy(&self) -> f64 {
        self.energies.last().copied().unwrap_or(0.0)
    }

    /// Counts an iteration that ended at energy `e`; returns whether the stopping rule is met.
    fn record(&mut self, e: f64, tolerance: f64) -> bool {
        self.converged = relative_change_small(self.final_energy(), e, tolerance);
        self.iterations += 1;
        self.energies.push(e);
        self.converged
    }
}

/// Re-chooses soft targets (and optionally soft weights) from the current positions; see
/// [`Arap::solve_with`].
pub type SoftUpdate<'a> = &'a mut dyn FnMut(&[Vec3], &mut [Vec3], &mut [f64]) -> f64;

/// The hook and its buffers during one solve.
struct Hook<'a> {
    update: SoftUpdate<'a>,
    /// Positions in the caller's order.
    caller: Vec<Vec3>,
    /// Soft targets handed to the update.
    targets: Vec<Vec3>,
    /// Soft weights handed to the update.
    weights: Vec<f64>,
}

/// A prefactored ARAP deformation problem.
///
/// **Energy** (Eq. 6 of the DARTs seed, with cotangent weights): `E(x) = min_R sum_i sum_{(j,k) in
/// cell i} w_jk |(x_j - x_k) - R_i (p_j - p_k)|^2 + sum_s w_s |x_s - t_s|^2`. For
/// [`ArapEnergy::Spokes`] cell `i` holds the edges at vertex `i` with `w_ij = 1/2 (cot a + cot b)`;
/// for [`ArapEnergy::SpokesAndRims`] it holds every edge of every face around `i`, each with the half
/// cotangent of the angle opposite it in that face (libigl's default). Handles are fixed exactly; the
/// soft targets add the second sum.
///
/// **Set-up** (once): cotangent weights, the system `-L` restricted to the free vertices plus the soft
/// diagonal (symmetric positive definite when every component has a handle or soft target), and its
/// sparse Cholesky factor. Moving handles or soft targets never refactors.
///
/// **Iterations** (libigl's order): handle targets written into the guess, local step (fit `R_i` by
/// SVD), global step (one solve with three right-hand sides).
pub struct Arap {
    /// The rest mesh renumbered for memory locality (see `locality_order`); all state below uses its
    /// ids, and `solve` maps positions in and out.
    mesh: TriMesh,
    /// `order[k]`: caller's id of internal vertex `k`; `rank` is the inverse.
    order: Vec<u32>,
    rank: Vec<u32>,
    cells: Cells,
    /// Handles as the caller gave them, and in internal ids; soft targets in internal ids.
    handles: Vec<VertexId>,
    internal_handles: Vec<VertexId>,
    soft: Vec<(VertexId, f64)>,
    /// Positions in internal order during a solve.
    work: Vec<Vec3>,
    system: System,
    soft_targets: Vec<Vec3>,
    // Scratch.
    rotations: Vec<Matrix3<f64>>,
    b: Vec<Vec3>,
    /// As-similar-as-possible: the allowed range of per-cell scales (None: rigid, scale 1).
    scale_range: Option<(f64, f64)>,
    /// Per-cell scales (all 1 unless `scale_range` is set).
    scales: Vec<f64>,
    /// Size of the terms the last energy was summed from (`kappa (D(x) + D(p))`): the energy is
    /// a difference of such terms, so its round-off is a small multiple of `1e-16` times this.
    energy_scale: f64,
    setup_time: Duration,
}

/// The reduced global system of one handle set.
struct System {
    /// Free index of each vertex, or FREE_NONE for handles.
    free_of: Vec<u32>,
    free: Vec<u32>,
    /// Entries of -L between free rows and handle columns: (free row, handle index, value).
    coupling: Vec<(u32, u32, f64)>,
    factor: Cholesky,
    /// The factored matrix (lower triangle), kept so soft weights can change by a numeric refactor.
    lower: crate::linalg::SparseMatrix,
    /// Per soft vertex (in soft order): index of its diagonal entry in `lower`'s values, and that
    /// entry without the soft weight.
    soft_diag: Vec<(usize, f64)>,
    /// Rotation-independent part of the right-hand side, per free vertex (see `prepare_constant`).
    constant: Vec<Vec3>,
    /// Numeric refactorizations so far (the matrix changes with the soft weights).
    generation: u64,
}

/// Checks handles and soft targets (the caller's vertex ids) on a mesh of `n` vertices. Returns
/// each vertex's role in the caller's numbering: 0 free, 1 handle, 2 soft target.
fn roles(n: usize, handles: &[VertexId], soft: &[(VertexId, f64)]) -> Result<Vec<u8>, ArapError> {
    let mut role = vec![0u8; n];
    for (position, &vertex) in handles.iter().enumerate() {
        if vertex.idx() >= n {
            return Err(ArapError::VertexOutOfRange {
                role: "handle",
                position,
                vertex,
                vertex_count: n,
            });
        }
        if role[vertex.idx()] != 0 {
            return Err(ArapError::RepeatedVertex {
                role: "handle",
                vertex,
            });
        }
        role[vertex.idx()] = 1;
    }
    for (position, &(vertex, weight)) in soft.iter().enumerate() {
        if vertex.idx() >= n {
            return Err(ArapError::VertexOutOfRange {
                role: "soft target",
                position,
                vertex,
                vertex_count: n,
            });
        }
        match role[vertex.idx()] {
            1 => return Err(ArapError::SoftTargetOnHandle { vertex }),
            2 => {
                return Err(ArapError::RepeatedVertex {
                    role: "soft target",
                    vertex,
                })
            }
            _ => {}
        }
        if !(weight.is_finite() && weight > 0.0) {
            return Err(ArapError::BadWeight { vertex, weight });
        }
        role[vertex.idx()] = 2;
    }
    Ok(role)
}

/// How a mesh's vertex ids relate to the caller's: `order[k]` is the caller's id of vertex `k` and
/// `rank` the inverse (`None`: the mesh is the caller's).
type Numbering<'a> = Option<(&'a [u32], &'a [u32])>;

/// The caller's id of `mesh` vertex `v`, and `mesh`'s vertex of caller id `c`.
fn caller_of(numbering: Numbering<'_>, v: usize) -> usize {
    numbering.map_or(v, |(order, _)| order[v] as usize)
}
fn vertex_of(numbering: Numbering<'_>, c: usize) -> VertexId {
    VertexId(numbering.map_or(c as u32, |(_, rank)| rank[c]))
}

/// Every connected component must hold a handle or a soft target (`role` in the caller's ids),
/// else the system is singular: [`ArapError::FreeComponent`], with components numbered as
/// [`connected_components`] numbers them on the caller's mesh (by smallest vertex id).
fn check_anchored(
    connectivity: &HalfedgeMesh,
    numbering: Numbering<'_>,
    role: &[u8],
) -> Result<(), ArapError> {
    let comps = connected_components(connectivity);
    let mut anchored = vec![false; comps.count];
    let mut size = vec![0usize; comps.count];
    let mut first = vec![usize::MAX; comps.count];
    for (v, &c) in comps.vertex_component.iter() {
        let (c, caller) = (c as usize, caller_of(numbering, v.idx()));
        anchored[c] |= role[caller] != 0;
        size[c] += 1;
        first[c] = first[c].min(caller);
    }
    let mut by_first: Vec<usize> = (0..comps.count).collect();
    by_first.sort_by_key(|&c| first[c]);
    match by_first.iter().enumerate().find(|(_, &c)| !anchored[c]) {
        Some((number, &c)) => Err(ArapError::FreeComponent {
            component: number,
            vertex: VertexId::from_idx(first[c]),
            vertices: size[c],
        }),
        None => Ok(()),
    }
}

/// The AMD elimination order of the free vertices (`role` in the caller's ids, 1 = handle),
/// computed on the reduced system's pattern numbered as the caller numbers the vertices: AMD breaks
/// ties by position, so two numberings of one mesh can give factors of quite different size, and
/// this keeps the fill of the caller's. Returns caller ids in elimination order. O(V + E) plus AMD.
fn caller_elimination_order(
    connectivity: &HalfedgeMesh,
    numbering: Numbering<'_>,
    role: &[u8],
) -> Result<Vec<u32>, ArapError> {
    let reduced = ReducedPattern::new(connectivity, numbering, role);
    let fwd = amd_order(reduced.pattern.as_ref())?;
    Ok(fwd.into_iter().map(|k| reduced.free[k]).collect())
}

/// The symbolic analysis of a reduced system, with the pattern it analysed.
struct ReducedAnalysis {
    pattern: SymbolicSparseColMat<usize>,
    analysis: CholeskyAnalysis,
}

/// The symbolic analysis of the reduced system numbered internally, for the elimination order of
/// [`caller_elimination_order`]. `caller` and `internal` give the ids of `connectivity`'s vertices
/// in the caller's and the internal numbering; `caller_role` is in the caller's. It needs only the
/// connectivity, so it runs beside the renumbering of the mesh, the assembly of the system and
/// the cells' rest data. O(V + E) plus AMD and the symbolic factorization.
fn reduced_analysis(
    connectivity: &HalfedgeMesh,
    caller: Numbering<'_>,
    internal: Numbering<'_>,
    caller_role: &[u8],
) -> Result<ReducedAnalysis, ArapError> {
    let elimination = caller_elimination_order(connectivity, caller, caller_role)?;
    let n = caller_role.len();
    let caller_of_internal = |k: usize| caller_of(caller, vertex_of(internal, k).idx());
    let role: Vec<u8> = (0..n).map(|k| caller_role[caller_of_internal(k)]).collect();
    let reduced = ReducedPattern::new(connectivity, internal, &role);
    let fwd: Vec<usize> = elimination
        .iter()
        .map(|&c| {
            let k = caller_of(internal, vertex_of(caller, c as usize).idx());
            reduced.free_of[k] as usize
        })
        .collect();
    let analysis = CholeskyAnalysis::with_order(reduced.pattern.as_ref(), &fwd, 3)?;
    Ok(ReducedAnalysis {
        pattern: reduced.pattern,
        analysis,
    })
}

/// Handles and soft targets in internal ids.
fn internal_ids(
    rank: &[u32],
    handles: &[VertexId],
    soft: &[(VertexId, f64)],
) -> (Vec<VertexId>, Vec<(VertexId, f64)>) {
    (
        handles.iter().map(|h| VertexId(rank[h.idx()])).collect(),
        soft.iter()
            .map(|&(v, w)| (VertexId(rank[v.idx()]), w))
            .collect(),
    )
}

/// A vertex order with locality: breadth-first from the smallest unvisited vertex, neighbours in
/// one-ring order (Cuthill-McKee without the degree sort). Returns `order[k]` = original id of
/// internal vertex `k`. O(V + E).
fn locality_order(mesh: &TriMesh) -> Vec<u32> {
    let c = &mesh.connectivity;
    let n = c.n_vertices();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut head = 0;
    for s in 0..n {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        order.push(s as u32);
        while head < order.len() {
            let v = VertexId(order[head]);
            head += 1;
            for u in c.one_ring(v) {
                if !std::mem::replace(&mut seen[u.idx()], true) {
                    order.push(u.0);
                }
            }
        }
    }
    order
}

/// The mesh renumbered by `order` (vertex `k` is `mesh`'s `order[k]`), faces ordered by their
/// smallest new vertex id (a stable counting sort), each keeping its corner order and orientation.
fn reordered(mesh: &TriMesh, order: &[u32], rank: &[u32]) -> Result<TriMesh, ArapError> {
    let c = &mesh.connectivity;
    let n = c.n_vertices();
    let key: Vec<u32> = c
        .faces()
        .map(|f| {
            c.face_vertices(f)
                .iter()
                .map(|v| rank[v.idx()])
                .min()
                .unwrap_or(0)
        })
        .collect();
    let mut start = vec![0u32; n + 1];
    for &k in &key {
        start[k as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let face_rank: Vec<u32> = key
        .iter()
        .map(|&k| {
            let r = start[k as usize];
            start[k as usize] += 1;
            r
        })
        .collect();
    let connectivity = c
        .renumbered(rank, &face_rank)
        .ok_or(ArapError::InvalidOption(
            "internal renumbering is not a permutation".into(),
        ))?;
    let positions = order
        .iter()
        .map(|&o| mesh.positions.as_slice()[o as usize])
        .collect();
    Ok(TriMesh {
        connectivity,
        positions: crate::mesh::VertexData::new(positions),
    })
}

/// Free numbering of a handle set and the sparsity pattern of its reduced system: the lower
/// triangle of the free-free block of the Laplacian (mesh adjacency plus the diagonal, rows sorted).
/// The unknowns are the free vertices in the order of the ids of `numbering` (see [`Numbering`]),
/// and `role` (1 = handle) and `free` use those ids.
struct ReducedPattern {
    free_of: Vec<u32>,
    free: Vec<u32>,
    pattern: SymbolicSparseColMat<usize>,
}

impl ReducedPattern {
    /// O(V + E) from the connectivity alone.
    fn new(connectivity: &HalfedgeMesh, numbering: Numbering<'_>, role: &[u8]) -> Self {
        let n = role.len();
        let mut free_of = vec![FREE_NONE; n];
        let mut free = Vec::with_capacity(n);
        for (c, &r) in role.iter().enumerate() {
            if r != 1 {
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
            for u in connectivity.one_ring(vertex_of(numbering, c as usize)) {
                let uf = free_of[caller_of(numbering, u.idx())];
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
struct AssembledSystem {
    free_of: Vec<u32>,
    free: Vec<u32>,
    coupling: Vec<(u32, u32, f64)>,
    lower: crate::linalg::SparseMatrix,
    soft_diag: Vec<(usize, f64)>,
}

impl AssembledSystem {
    /// Lower triangle of `(-L)_UU + W / kappa` and the coupling block `(-L)_UB` (`role`, handles
    /// and soft targets in `mesh`'s ids). Returns the cotangent Laplacian too. O(V + F).
    fn new(
        mesh: &TriMesh,
        role: &[u8],
        handles: &[VertexId],
        soft: &[(VertexId, f64)],
        kappa: f64,
    ) -> Result<(Self, crate::linalg::SparseMatrix), ArapError> {
        let ReducedPattern {
            free_of,
            free,
            pattern,
        } = ReducedPattern::new(&mesh.connectivity, None, role);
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
    fn analysed(self, reduced: ReducedAnalysis) -> Result<PendingSystem, ArapError> {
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
struct PendingSystem {
    assembled: AssembledSystem,
    analysis: CholeskyAnalysis,
}

impl PendingSystem {
    /// The numeric factorization: O(flops of the factor), on two threads when the factor is large.
    fn factor(self) -> Result<System, ArapError> {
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

impl Arap {
    /// Sets up the problem: `handles` are fixed vertices; `soft` are `(vertex, weight)` pairs pulled
    /// toward targets given later with [`Arap::set_soft_targets`] (initially their rest positions).
    pub fn new(
        mesh: &TriMesh,
        energy: ArapEnergy,
        handles: &[VertexId],
        soft: &[(VertexId, f64)],
    ) -> Result<Self, ArapError> {
        let start = Instant::now();
        let caller_role = roles(mesh.n_vertices(), handles, soft)?;
        let kappa = Cells::kappa_of(energy);
        let order = locality_order(mesh);
        let mut rank = vec![0u32; order.len()];
        for (k, &o) in order.iter().enumerate() {
            rank[o as usize] = k as u32;
        }
        // The ordering and the symbolic analysis need only the connectivity: they run on one
        // thread while the other renumbers the mesh, assembles the Laplacian and the reduced
        // system, and computes the cells' rest data.
        let internal_numbering = Some((rank.as_slice(), order.as_slice()));
        let (analysis, prepared) = rayon::join(
            || reduced_analysis(&mesh.connectivity, None, internal_numbering, &caller_role),
            || -> Result<_, ArapError> {
                check_anchored(&mesh.connectivity, None, &caller_role)?;
                let internal = reordered(mesh, &order, &rank)?;
                let role: Vec<u8> = order.iter().map(|&o| caller_role[o as usize]).collect();
                let (h_in, s_in) = internal_ids(&rank, handles, soft);
                let (assembled, laplacian) =
                    AssembledSystem::new(&internal, &role, &h_in, &s_in, kappa)?;
                let cells = Cells::new(&internal, &laplacian, energy);
                Ok((internal, h_in, s_in, assembled, cells))
            },
        );
        let (internal, h_in, s_in, assembled, cells) = prepared?;
        let system = assembled.analysed(analysis?)?.factor()?;
        let nv = internal.n_vertices();
        let rotations = vec![Matrix3::identity(); nv];
        Ok(Self {
            soft_targets: s_in.iter().map(|&(v, _)| internal.positions[v]).collect(),
            handles: handles.to_vec(),
            internal_handles: h_in,
            soft: s_in,
            work: vec![Vec3::zeros(); nv],
            order,
            rank,
            mesh: internal,
            rotations,
            scale_range: None,
            scales: vec![1.0; nv],
            energy_scale: 0.0,
            b: vec![Vec3::zeros(); system.free.len()],
            system,
            cells,
            setup_time: start.elapsed(),
        })
    }

    /// Replaces the handle set and soft-target set, keeping the precomputed weights, adjacency and
    /// scratch; only the reduced system is rebuilt and factored (its sparsity changes with the set).
    /// Soft targets restart at their rest positions.
    pub fn set_handles(
        &mut self,
        handles: &[VertexId],
        soft: &[(VertexId, f64)],
    ) -> Result<(), ArapError> {
        let start = Instant::now();
        let caller_role = roles(self.mesh.n_vertices(), handles, soft)?;
        let kappa = self.cells.kappa();
        let (mesh, order, rank) = (&self.mesh, &self.order, &self.rank);
        let numbering = Some((order.as_slice(), rank.as_slice()));
        let (h_in, s_in) = internal_ids(rank, handles, soft);
        let (analysis, assembled) = rayon::join(
            || reduced_analysis(&mesh.connectivity, numbering, None, &caller_role),
            || {
                check_anchored(&mesh.connectivity, numbering, &caller_role)?;
                let role: Vec<u8> = order.iter().map(|&o| caller_role[o as usize]).collect();
                AssembledSystem::new(mesh, &role, &h_in, &s_in, kappa)
            },
        );
        self.system = assembled?.0.analysed(analysis?)?.factor()?;
        self.b = vec![Vec3::zeros(); self.system.free.len()];
        self.handles = handles.to_vec();
        self.internal_handles = h_in;
        self.soft = s_in;
        self.soft_targets = self
            .soft
            .iter()
            .map(|&(v, _)| self.mesh.positions[v])
            .collect();
        self.setup_time = start.elapsed();
        Ok(())
    }

    /// Number of vertices of the mesh.
    pub fn n_vertices(&self) -> usize {
        self.mesh.n_vertices()
    }
    /// The handle vertices, in the order their targets are given.
    pub fn handles(&self) -> &[VertexId] {
        &self.handles
    }
    /// The energy kind.
    pub fn energy_kind(&self) -> ArapEnergy {
        self.cells.energy
    }
    /// Time spent in [`Arap::new`].
    pub fn setup_time(&self) -> Duration {
        self.setup_time
    }
    /// The rotation fitted to vertex `v`'s cell by the last local step (`None` when out of range).
    pub fn rotation(&self, v: VertexId) -> Option<Matrix3<f64>> {
        let k = *self.rank.get(v.idx())?;
        Some(self.rotations[k as usize])
    }
    /// Heap bytes held by the solver (factor, weights, scratch), excluding its renumbered copy of the
    /// mesh.
    pub fn heap_bytes(&self) -> usize {
        self.system.factor.factor_len() * 8
            + self.cells.heap_bytes()
            + self.system.coupling.capacity() * 16
            + (self.system.free_of.capacity() + self.system.free.capacity()) * 4
            + self.rotations.capacity() * 72
            + self.system.factor.point_solve_bytes()
            + self.b.capacity() * 24
            + self.work.capacity() * 24
            + (self.order.capacity() + self.rank.capacity()) * 4
    }

    /// Moves the soft targets (one per soft vertex, in the order given to [`Arap::new`]). Only
    /// right-hand sides change: nothing is refactored.
    pub fn set_soft_targets(&mut self, targets: &[Vec3]) -> Result<(), ArapError> {
        check_points("soft target", targets, self.soft.len())?;
        self.soft_targets.copy_from_slice(targets);
        Ok(())
    }

    /// Changes the soft weights (one per soft vertex, in the order given to [`Arap::new`], each
    /// finite and > 0). Only the diagonal changes, so this is a numeric refactorization with the
    /// symbolic analysis reused: O(nnz(L factor)), no allocation.
    pub fn set_soft_weights(&mut self, weights: &[f64]) -> Result<(), ArapError> {
        if weights.len() != self.soft.len() {
            return Err(ArapError::InvalidOption(format!(
                "{} soft weights for {} soft vertices",
                weights.len(),
                self.soft.len()
            )));
        }
        if let Some((k, w)) = weights
            .iter()
            .enumerate()
            .find(|(_, w)| !(w.is_finite() && **w > 0.0))
        {
            return Err(ArapError::InvalidOption(format!(
                "soft weight {k} is {w}; weights must be finite and > 0"
            )));
        }
        let kappa = self.cells.kappa();
        let sys = &mut self.system;
        {
            let vals = sys.lower.val_mut();
            for (&(pos, base), &w) in sys.soft_diag.iter().zip(weights) {
                vals[pos] = base + w / kappa;
            }
        }
        sys.factor.refactor(&sys.lower)?;
        sys.generation += 1;
        for (s, &w) in self.soft.iter_mut().zip(weights) {
            s.1 = w;
        }
        Ok(())
    }

    /// Lets every cell scale uniformly within `[lo, hi]` besides rotating (as-similar-as-possible,
    /// `E = sum_i sum_(j,k) w_jk |(x_j - x_k) - s_i R_i (p_j - p_k)|^2`), e.g. so a garment can stretch
    /// a little; `None` restores the rigid energy. Needs `0 < lo <= 1 <= hi`, finite. Nothing is
    /// refactored: only the local step and the right-hand side change. O(1).
    pub fn set_scale_range(&mut self, range: Option<(f64, f64)>) -> Result<(), ArapError> {
        if let Some((lo, hi)) = range {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= 1.0 && hi >= 1.0) {
                return Err(ArapError::InvalidOption(format!(
                    "scale range [{lo}, {hi}] must satisfy 0 < lo <= 1 <= hi"
                )));
            }
        }
        self.scale_range = range;
        Ok(())
    }

    /// The soft weights, in the order given to [`Arap::new`].
    pub fn soft_weights(&self) -> Vec<f64> {
        self.soft.iter().map(|&(_, w)| w).collect()
    }

    /// Deforms `positions` (in: the initial guess, out: the result; one per vertex) so that handle `k`
    /// sits at `handle_targets[k]`, minimizing the energy.
    pub fn solve(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
    ) -> Result<SolveReport, ArapError> {
        self.solve_with(handle_targets, positions, options, None)
    }

    /// [`Arap::solve`] with the soft targets re-chosen before every energy evaluation: `update`
    /// receives the current positions (caller's vertex order), the soft targets and the soft
    /// weights (in the order given to [`Arap::new`]) to overwrite, and returns an energy added to
    /// the reported energy. Changed weights cost one numeric refactorization
    /// ([`Arap::set_soft_weights`]); unchanged ones cost nothing.
    ///
    /// This is how terms that depend on the positions enter the prefactored system (closest points
    /// on a prior, silhouettes, ...): the caller linearises them into soft targets, which only moves
    /// right-hand sides, and returns the difference between the true value of its terms and the soft
    /// energy `sum_s w_s |x_s - t_s|^2` at these positions, so that the reported energies (and the
    /// Anderson safeguard, which keeps an extrapolated step only if the energy does not rise) see
    /// the true objective. O(V) extra per evaluation, besides what `update` does.
    pub fn solve_with(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        update: Option<SoftUpdate<'_>>,
    ) -> Result<SolveReport, ArapError> {
        check_points("handle target", handle_targets, self.internal_handles.len())?;
        check_points("initial position", positions, self.mesh.n_vertices())?;
        if options.tolerance.is_nan() || options.tolerance < 0.0 {
            return Err(ArapError::InvalidOption(format!(
                "tolerance {} must be >= 0",
                options.tolerance
            )));
        }
        match options.acceleration {
            Acceleration::Anderson { window: 0 } => {
                return Err(ArapError::InvalidOption(
                    "Anderson window must be at least 1".into(),
                ))
            }
            Acceleration::Lbfgs { memory: 0 } => {
                return Err(ArapError::InvalidOption(
                    "L-BFGS memory must be at least 1".into(),
                ))
            }
            _ => {}
        }
        let mut work = std::mem::take(&mut self.work);
        for (w, &o) in work.iter_mut().zip(&self.order) {
            *w = positions[o as usize];
        }
        let mut hook = update.map(|f| Hook {
            update: f,
            caller: positions.to_vec(),
            targets: vec![Vec3::zeros(); self.soft.len()],
            weights: vec![0.0; self.soft.len()],
        });
        let report = self.iterate(handle_targets, &mut work, options, hook.as_mut());
        for (w, &o) in work.iter().zip(&self.order) {
            positions[o as usize] = *w;
        }
        self.work = work;
        report
    }

    /// The iterations, on positions in internal order.
    fn iterate(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        mut hook: Option<&mut Hook<'_>>,
    ) -> Result<SolveReport, ArapError> {
        for (k, h) in self.internal_handles.iter().enumerate() {
            positions[h.idx()] = handle_targets[k];
        }
        // Rotation fits start from the identity in every solve, so a solve's result depends on its
        // inputs alone, not on earlier solves (warm starts then act within the solve only).
        self.rotations
            .iter_mut()
            .for_each(|r| *r = Matrix3::identity());
        self.scales.iter_mut().for_each(|s| *s = 1.0);
        self.prepare_constant(handle_targets);
        let mut times = PhaseTimes::default();
        let t = Instant::now();
        let energy = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
        times.local += t.elapsed();
        let mut report = SolveReport {
            iterations: 0,
            converged: false,
            energies: vec![energy],
            rejections: 0,
            times,
        };
        match options.acceleration {
            Acceleration::Lbfgs { memory } => self.lbfgs(
                memory,
                handle_targets,
                positions,
                options,
                hook,
                &mut report,
            )?,
            other => {
                let window = match other {
                    Acceleration::Anderson { window } => Some(window),
                    _ => None,
                };
                self.fixed_point(
                    window,
                    handle_targets,
                    positions,
                    options,
                    hook,
                    &mut report,
                )?
            }
        }
        Ok(report)
    }

    /// Plain local/global iterations, or Anderson-accelerated ones with `window`, from positions
    /// whose rotations and energy (`report.energies[0]`) were just evaluated.
    fn fixed_point(
        &mut self,
        window: Option<usize>,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        mut hook: Option<&mut Hook<'_>>,
        report: &mut SolveReport,
    ) -> Result<(), ArapError> {
        let nu = self.system.free.len();
        let mut anderson = window.map(|m| Anderson::new(m, nu));
        let mut x = anderson.as_ref().map(|_| {
            let mut x = vec![Vec3::zeros(); nu];
            self.gather_free(positions, &mut x);
            x
        });
        let mut g = x.clone();
        let mut spill = Vec::new();
        let mut generation = self.system.generation;
        while report.iterations < options.max_iterations {
            let t = Instant::now();
            report.times.solve += self.global_step(positions);
            report.times.global += t.elapsed();
            let mut t = Instant::now();
            let mut e;
            if let (Some(aa), Some(x), Some(g)) = (anderson.as_mut(), x.as_mut(), g.as_mut()) {
                // positions now hold G(x); extrapolate from the history.
                let ta = Instant::now();
                self.gather_free(positions, g);
                if generation != self.system.generation {
                    // Soft weights changed by the hook: the history used the old matrix.
                    generation = self.system.generation;
                    aa.clear();
                }
                let lower = &self.system.lower;
                aa.step(x, g, |v, av| {
                    symmetric_lower_mul_points(lower, v, av, &mut spill);
                });
                self.scatter_free(x, positions);
                report.times.acceleration += ta.elapsed();
                // The local steps below are timed apart from the bookkeeping above.
                t = Instant::now();
                e = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
                let accepted = e <= report.final_energy();
                aa.outcome(accepted);
                if !accepted {
                    report.rejections += 1;
                    // Keep the plain iterate G(x), still in `g`.
                    x.copy_from_slice(g);
                    self.scatter_free(x, positions);
                    e = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
                }
            } else {
                e = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
            }
            report.times.local += t.elapsed();
            if report.record(e, options.tolerance) {
                break;
            }
        }
        Ok(())
    }

    /// L-BFGS iterations (see [`super::quasi_newton`]) keeping `memory` pairs, from positions whose
    /// rotations and energy (`report.energies[0]`) were just evaluated.
    ///
    /// Each iteration: the scaled gradient `g = A x - b(R(x))` (one right-hand side and one sparse
    /// product), the direction `p = H g` (two-loop recursion around one solve with `A`, the initial
    /// inverse Hessian `gamma A^{-1}` scaled by the last pair's curvature relative to `A`), the
    /// trial `x - alpha p` with `alpha = min(1, radius / |p|_A)`, accepted on Armijo's condition.
    /// A rejected trial shrinks the radius to a quarter of its step and is retried once; a second
    /// rejection takes the plain local/global step, which never raises the energy. The radius
    /// starts unbounded and doubles after a clipped step that decreased the energy well. Soft
    /// weights changed by the hook change `A`: the pairs are then dropped.
    fn lbfgs(
        &mut self,
        memory: usize,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        mut hook: Option<&mut Hook<'_>>,
        report: &mut SolveReport,
    ) -> Result<(), ArapError> {
        let nu = self.system.free.len();
        let two_kappa = 2.0 * self.cells.kappa();
        let mut qn = Lbfgs::new(memory, nu);
        let zeros = || vec![Vec3::zeros(); nu];
        let (mut x, mut g, mut x_old, mut g_old) = (zeros(), zeros(), zeros(), zeros());
        let (mut p, mut ap) = (zeros(), zeros());
        let mut spill = Vec::new();
        self.gather_free(positions, &mut x);
        let mut radius = f64::INFINITY;
        // Initial inverse-Hessian scale, and s^T A s of the last step.
        let (mut gamma, mut s_a_s) = (1.0, 0.0);
        let mut generation = self.system.generation;
        // A x, kept up to date by linearity (A x_new = A x_old - alpha A p) and recomputed from
        // the matrix every LBFGS_EXACT_PRODUCT iterations and whenever the matrix changes.
        let mut ax = zeros();
        let mut exact_at = 0;
        while report.iterations < options.max_iterations {
            let energy = report.final_energy();
            let t = Instant::now();
            self.assemble_rhs();
            let changed = generation != self.system.generation;
            if changed || report.iterations >= exact_at {
                symmetric_lower_mul_points(&self.system.lower, &x, &mut ax, &mut spill);
                exact_at = report.iterations + LBFGS_EXACT_PRODUCT;
            }
            combine(&ax, -1.0, &self.b, &mut g);
            report.times.global += t.elapsed();
            let t = Instant::now();
            if changed {
                generation = self.system.generation;
                qn.clear();
                gamma = 1.0;
            } else if report.iterations > 0 {
                if let Some(s_y) = qn.push(&x, &x_old, &g, &g_old) {
                    gamma = (s_a_s / s_y).clamp(1.0, LBFGS_MAX_GAMMA);
                }
            }
            p.copy_from_slice(&g);
            let factor = &mut self.system.factor;
            let mut solve = Duration::ZERO;
            let g_h_g = qn.apply(&mut p, &g, gamma, |q| {
                let ts = Instant::now();
                factor.solve_points(q);
                solve = ts.elapsed();
            });
            let slope = -two_kappa * g_h_g;
            symmetric_lower_mul_points(&self.system.lower, &p, &mut ap, &mut spill);
            let p_norm = dot(&p, &ap).max(0.0).sqrt();
            std::mem::swap(&mut x, &mut x_old);
            std::mem::swap(&mut g, &mut g_old);
            let elapsed = t.elapsed();
            report.times.solve += solve;
            report.times.global += solve;
            report.times.acceleration += elapsed - solve;
            let mut alpha = if p_norm > radius {
                radius / p_norm
            } else {
                1.0
            };
            let mut tries = 0;
            let e = loop {
                combine(&x_old, -alpha, &p, &mut x);
                self.scatter_free(&x, positions);
                let t = Instant::now();
                let e = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
                report.times.local += t.elapsed();
                // Below this, energy differences are round-off: a step that changes the energy by
                // less cannot be judged by it, and is kept unless it clearly raises the energy.
                let noise = LBFGS_NOISE * self.energy_scale;
                let at_noise_floor = -alpha * slope <= noise && e <= energy + noise;
                if slope < 0.0 && (e <= energy + LBFGS_ARMIJO * alpha * slope || at_noise_floor) {
                    if at_noise_floor {
                        // Converged as far as the energy can tell: the region has nothing left
                        // to guard, and a radius shrunk by round-off would stall the iterations.
                        radius = f64::INFINITY;
                    } else if alpha < 1.0 && e - energy <= LBFGS_GROW * alpha * slope {
                        radius *= 2.0;
                    }
                    s_a_s = alpha * alpha * p_norm * p_norm;
                    axpy(-alpha, &ap, &mut ax);
                    break e;
                }
                radius = 0.25 * alpha * p_norm;
                tries += 1;
                if tries < 2 && slope < 0.0 && p_norm > 0.0 {
                    alpha = radius / p_norm;
                    continue;
                }
                // The plain step from x_old: x_old - A^{-1} g_old.
                report.rejections += 1;
                let t = Instant::now();
                p.copy_from_slice(&g_old);
                self.system.factor.solve_points(&mut p);
                report.times.solve += t.elapsed();
                combine(&x_old, -1.0, &p, &mut x);
                s_a_s = dot(&g_old, &p);
                // Never trust less than a plain step (nor nothing, after a zero step).
                radius = radius.max(s_a_s.max(0.0).sqrt());
                if radius.is_nan() || radius <= 0.0 {
                    radius = f64::INFINITY;
                }
                // x = A^{-1} b(R(x_old)), and `self.b` still holds that b.
                ax.copy_from_slice(&self.b);
                self.scatter_free(&x, positions);
                report.times.global += t.elapsed();
                let t = Instant::now();
                let e = self.evaluate(positions, handle_targets, hook.as_deref_mut())?;
                report.times.local += t.elapsed();
                break e;
            };
            if report.record(e, options.tolerance) {
                break;
            }
        }
        Ok(())
    }

    /// Lets the hook (if any) re-choose the soft targets for `positions`, then fits the rotations;
    /// returns the energy (plus the hook's correction).
    fn evaluate(
        &mut self,
        positions: &[Vec3],
        handle_targets: &[Vec3],
        hook: Option<&mut Hook<'_>>,
    ) -> Result<f64, ArapError> {
        let mut extra = 0.0;
        if let Some(h) = hook {
            for (p, &o) in positions.iter().zip(&self.order) {
                h.caller[o as usize] = *p;
            }
            // Soft targets in the caller's order of `soft` (internal ids map back through `order`,
            // and the soft list keeps the caller's order).
            h.targets.copy_from_slice(&self.soft_targets);
            for (w, s) in h.weights.iter_mut().zip(&self.soft) {
                *w = s.1;
            }
            extra = (h.update)(&h.caller, &mut h.targets, &mut h.weights);
            if h.weights.iter().zip(&self.soft).any(|(w, s)| *w != s.1) {
                let weights = std::mem::take(&mut h.weights);
                let result = self.set_soft_weights(&weights);
                h.weights = weights;
                result?;
            }
            check_points("soft target", &h.targets, self.soft.len())?;
            if !extra.is_finite() {
                return Err(ArapError::InvalidOption(format!(
                    "the soft-target update returned a non-finite energy {extra}"
                )));
            }
            self.soft_targets.copy_from_slice(&h.targets);
            self.prepare_constant(handle_targets);
        }
        Ok(self.local_step(positions) + extra)
    }

    /// The energy at `positions` (caller's order; handles are taken where `positions` puts them)
    /// with the current soft targets, and its gradient with respect to every vertex position
    /// (handle rows included; zero them to keep handles fixed). The rotations are the optimal ones
    /// for `positions`, so by the envelope theorem the gradient is that of the energy with the
    /// rotations held fixed, and it is exact: `2 kappa ((-L) x - b(R)) + 2 W (x - t)`. O(V + F).
    pub fn energy_gradient(
        &mut self,
        positions: &[Vec3],
        gradient: &mut [Vec3],
    ) -> Result<f64, ArapError> {
        check_points("position", positions, self.mesh.n_vertices())?;
        if gradient.len() != positions.len() {
            return Err(ArapError::InvalidOption(format!(
                "gradient has {} entries for {} vertices",
                gradient.len(),
                positions.len()
            )));
        }
        let mut work = std::mem::take(&mut self.work);
        for (w, &o) in work.iter_mut().zip(&self.order) {
            *w = positions[o as usize];
        }
        self.rotations
            .iter_mut()
            .for_each(|r| *r = Matrix3::identity());
        self.scales.iter_mut().for_each(|s| *s = 1.0);
        let energy = self.local_step(&work);
        // 2 kappa ((-L) x - b(R)), every vertex (handles included).
        let (cells, rotations, scales) = (&self.cells, &self.rotations, &self.scales);
        let two_kappa = 2.0 * cells.kappa();
        let mut g = vec![Vec3::zeros(); work.len()];
        g.par_iter_mut().enumerate().for_each(|(i, g)| {
            *g = two_kappa
                * (cells.dirichlet_gradient(&work, i) - cells.rotated_rhs(rotations, scales, i));
        });
        for (&(v, w), t) in self.soft.iter().zip(&self.soft_targets) {
            g[v.idx()] += 2.0 * w * (work[v.idx()] - t);
        }
        for (k, &o) in self.order.iter().enumerate() {
            gradient[o as usize] = g[k];
        }
        self.work = work;
        Ok(energy)
    }

    /// The free vertices' positions, in free order, into `x`.
    fn gather_free(&self, positions: &[Vec3], x: &mut [Vec3]) {
        x.par_iter_mut()
            .zip(self.system.free.par_iter())
            .with_min_len(POINT_TASK)
            .for_each(|(xk, &v)| *xk = positions[v as usize]);
    }

    /// Writes the free vertices' positions `x` (free order) into `positions`.
    fn scatter_free(&self, x: &[Vec3], positions: &mut [Vec3]) {
        let free_of = &self.system.free_of;
        positions
            .par_iter_mut()
            .zip(free_of.par_iter())
            .with_min_len(POINT_TASK)
            .for_each(|(p, &k)| {
                if k != FREE_NONE {
                    *p = x[k as usize];
                }
            });
    }

    /// Fits the rotations to `positions` and returns the energy `E(positions)` with them.
    fn local_step(&mut self, positions: &[Vec3]) -> f64 {
        let cells = &self.cells;
        let kappa = cells.kappa();
        let [dirichlet, trace] = ordered_sum(&mut self.rotations, |base, rs, sum| {
            // The rotations of up to LANES cells fitted together; a short group pads with zero
            // covariances (identity, no steps).
            let mut s = [Matrix3::zeros(); LANES];
            let mut d = [0.0; LANES];
            for l in 0..rs.len() {
                (s[l], d[l]) = cells.covariance(positions, base + l);
            }
            let guess = std::array::from_fn(|l| rs.get(l).copied().unwrap_or_default());
            let fitted = fit_rotations_warm(&s, &guess);
            for (l, r) in rs.iter_mut().enumerate() {
                *r = fitted[l];
                sum[0] += d[l];
                sum[1] += (fitted[l] * s[l]).trace();
            }
        });
        self.energy_scale = kappa * (dirichlet.abs() + cells.rest_dirichlet.abs());
        let mut arap = kappa * (dirichlet + cells.rest_dirichlet) - 2.0 * trace;
        if let Some(range) = self.scale_range {
            arap += self.fit_scales(positions, range);
        }
        let soft: f64 = self
            .soft
            .iter()
            .zip(&self.soft_targets)
            .map(|(&(v, w), t)| w * (positions[v.idx()] - t).norm_squared())
            .sum();
        // Not clamped: with negative cotangent weights (obtuse triangles) the spokes energy can be
        // truly negative.
        arap + soft
    }

    /// As-similar-as-possible: each cell's optimal uniform scale for its fitted rotation,
    /// `s_i = tr(R_i S_i) / D_i` clamped to `range` (`D_i` the cell's rest Dirichlet energy), and
    /// the change of energy from scale 1: `sum_i (s_i^2 - 1) D_i - 2 (s_i - 1) tr(R_i S_i)`.
    fn fit_scales(&mut self, positions: &[Vec3], range: (f64, f64)) -> f64 {
        let (cells, rotations) = (&self.cells, &self.rotations);
        let [change] = ordered_sum(&mut self.scales, |base, scales, sum| {
            for (i, scale) in (base..).zip(scales) {
                let (s, _) = cells.covariance(positions, i);
                let tr = (rotations[i] * s).trace();
                let d = cells.rest_cell[i];
                let best = if d > 0.0 { tr / d } else { 1.0 };
                *scale = best.clamp(range.0, range.1);
                sum[0] += (*scale * *scale - 1.0) * d - 2.0 * (*scale - 1.0) * tr;
            }
        });
        change
    }

    /// The part of the right-hand side that does not depend on the rotations, per free vertex:
    /// `-(-L)_UB x_B + W t / kappa`. Computed once per solve (targets do not move during one).
    fn prepare_constant(&mut self, handle_targets: &[Vec3]) {
        let sys = &mut self.system;
        sys.constant.iter_mut().for_each(|c| *c = Vec3::zeros());
        let kappa = self.cells.kappa();
        for (s, &(v, w)) in self.soft.iter().enumerate() {
            sys.constant[sys.free_of[v.idx()] as usize] += self.soft_targets[s] * (w / kappa);
        }
        for &(row, h, q) in &sys.coupling {
            sys.constant[row as usize] -= q * handle_targets[h as usize];
        }
    }

    /// Solves for the free vertices with the current rotations; writes them into `positions`.
    /// Returns the time of the triangular solves.
    fn global_step(&mut self, positions: &mut [Vec3]) -> Duration {
        self.assemble_rhs();
        let sys = &mut self.system;
        let t = Instant::now();
        sys.factor.solve_points(&mut self.b);
        let solve = t.elapsed();
        let (free_of, b) = (&sys.free_of, &self.b);
        positions.par_iter_mut().enumerate().for_each(|(v, p)| {
            let k = free_of[v];
            if k != FREE_NONE {
                *p = b[k as usize];
            }
        });
        solve
    }

    /// The global step's right-hand side `b(R)` for the current rotations, into `self.b` (one
    /// point per free vertex). O(F), parallel over free vertices.
    fn assemble_rhs(&mut self) {
        let (cells, rotations, scales) = (&self.cells, &self.rotations, &self.scales);
        let (free, constant) = (&self.system.free, &self.system.constant);
        self.b.par_iter_mut().enumerate().for_each(|(k, b)| {
            *b = constant[k] + cells.rotated_rhs(rotations, scales, free[k] as usize);
        });
    }
}

/// Elements per parallel task in [`ordered_sum`] (a multiple of [`LANES`]).
const SUM_CHUNK: usize = 4096;

/// Calls `f(i, &mut items[i..i + g], &mut sum)` for consecutive groups of `g = LANES` elements (the
/// last one shorter) in parallel, `f` adding each element's terms into `sum` in element order, and
/// adds the per-chunk sums in a fixed order (fixed chunks, partial sums added in chunk order), so
/// results are bitwise reproducible whatever the thread scheduling.
fn ordered_sum<T: Send, const K: usize>(
    items: &mut [T],
    f: impl Fn(usize, &mut [T], &mut [f64; K]) + Sync,
) -> [f64; K] {
    let partial: Vec<[f64; K]> = items
        .par_chunks_mut(SUM_CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut sum = [0.0; K];
            for (g, group) in chunk.chunks_mut(LANES).enumerate() {
                f(c * SUM_CHUNK + g * LANES, group, &mut sum);
            }
            sum
        })
        .collect();
    partial.into_iter().fold([0.0; K], |mut a, b| {
        a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
        a
    })
}

fn relative_change_small(previous: f64, current: f64, tol: f64) -> bool {
    tol > 0.0 && (previous - current).abs() <= tol * previous.abs().max(current.abs())
}

fn check_points(what: &'static str, points: &[Vec3], expected: usize) -> Result<(), ArapError> {
    if points.len() != expected {
        return Err(ArapError::LengthMismatch {
            what,
            expected,
            got: points.len(),
        });
    }
    if let Some(index) = points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
    {
        return Err(ArapError::NonFinite { what, index });
    }
    Ok(())
}

/// Convenience: a rigid copy of the rest positions as an initial guess.
pub fn rest_positions(mesh: &TriMesh) -> Vec<Vec3> {
    mesh.positions.as_slice().to_vec()
}
