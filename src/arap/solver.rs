//! The ARAP problem: set-up (weights, reduced system, Cholesky factor) and local/global iterations.

use std::time::{Duration, Instant};

use nalgebra::Matrix3;
use rayon::prelude::*;

use super::cells::Cells;
use super::options::Stop;
use super::roles::{
    check_anchored, internal_ids, locality_order, reordered, roles, Numbering, VertexRole,
};
use super::rotation::{fit_rotations_warm, LANES};
use super::system::{reduced_analysis, AssembledSystem, System, FREE_NONE};
use super::{
    Acceleration, ArapEnergy, ArapError, PhaseTimes, SoftUpdate, SolveOptions, SolveReport,
    StopRule,
};
use crate::interrupt::Interrupt;
use crate::math::Vec3;
use crate::mesh::{TriMesh, VertexId};

/// Points per parallel task in the gathers and scatters of free vertices.
const POINT_TASK: usize = 4096;

/// The hook and its buffers during one solve.
pub(super) struct Hook<'a> {
    update: SoftUpdate<'a>,
    /// Positions in the caller's order.
    caller: Vec<Vec3>,
    /// Soft targets handed to the update.
    targets: Vec<Vec3>,
    /// Soft weights handed to the update.
    weights: Vec<f64>,
}

/// What every iteration of one solve reads: the handle targets, the options, the hook and the
/// caller's stopping rule.
pub(super) struct Run<'a, 'h> {
    pub(super) handle_targets: &'a [Vec3],
    pub(super) options: &'a SolveOptions,
    pub(super) hook: Option<&'a mut Hook<'h>>,
    pub(super) stop: Option<&'a mut Stop<'a>>,
}

/// A prefactored ARAP deformation problem.
///
/// **Energy** (Eq. 6 of the DARTs paper, with cotangent weights): `E(x) = min_R sum_i sum_{(j,k) in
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
    pub(super) order: Vec<u32>,
    rank: Vec<u32>,
    pub(super) cells: Cells,
    /// Handles as the caller gave them, and in internal ids; soft targets in internal ids.
    handles: Vec<VertexId>,
    pub(super) internal_handles: Vec<VertexId>,
    pub(super) soft: Vec<(VertexId, f64)>,
    /// Positions in internal order during a solve.
    work: Vec<Vec3>,
    pub(super) system: System,
    pub(super) soft_targets: Vec<Vec3>,
    // Scratch.
    rotations: Vec<Matrix3<f64>>,
    pub(super) b: Vec<Vec3>,
    /// As-similar-as-possible: the allowed range of per-cell scales (None: rigid, scale 1).
    pub(super) scale_range: Option<(f64, f64)>,
    /// Per-cell scales (all 1 unless `scale_range` is set).
    scales: Vec<f64>,
    /// Size of the terms the last energy was summed from (`kappa (D(x) + D(p))`): the energy is
    /// a difference of such terms, so its round-off is a small multiple of `1e-16` times this.
    pub(super) energy_scale: f64,
    setup_time: Duration,
    /// Asked once per iteration; `None`: never interrupted.
    interrupt: Option<Interrupt>,
}

impl Arap {
    /// Sets up the problem: `handles` are fixed vertices; `soft` are `(vertex, weight)` pairs pulled
    /// toward targets given later with [`Arap::set_soft_targets`] (initially their rest positions).
    ///
    /// # Errors
    ///
    /// [`ArapError::VertexOutOfRange`], [`ArapError::RepeatedVertex`],
    /// [`ArapError::SoftTargetOnHandle`] or [`ArapError::BadWeight`] for bad handles or soft
    /// targets, [`ArapError::FreeComponent`] when a connected component has neither (the system
    /// would be singular), [`ArapError::Mesh`] for an invalid mesh and
    /// [`ArapError::Factorization`] when the Cholesky factorization fails.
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
        let internal_numbering = Numbering::permuted(&rank, &order);
        let (analysis, prepared) = rayon::join(
            || {
                reduced_analysis(
                    &mesh.connectivity,
                    Numbering::IDENTITY,
                    internal_numbering,
                    &caller_role,
                )
            },
            || -> Result<_, ArapError> {
                check_anchored(&mesh.connectivity, Numbering::IDENTITY, &caller_role)?;
                let internal = reordered(mesh, &order, &rank);
                let role: Vec<VertexRole> =
                    order.iter().map(|&o| caller_role[o as usize]).collect();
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
            interrupt: None,
        })
    }

    /// [`Arap::new`] without soft targets: `handles` are the fixed vertices.
    ///
    /// # Errors
    ///
    /// As [`Arap::new`].
    pub fn with_handles(
        mesh: &TriMesh,
        energy: ArapEnergy,
        handles: &[VertexId],
    ) -> Result<Self, ArapError> {
        Self::new(mesh, energy, handles, &[])
    }

    /// Replaces the handle set and soft-target set, keeping the precomputed weights, adjacency and
    /// scratch; only the reduced system is rebuilt and factored (its sparsity changes with the set).
    /// Soft targets restart at their rest positions.
    ///
    /// # Errors
    ///
    /// As [`Arap::new`]; on error the solver keeps its previous handle set.
    pub fn set_handles(
        &mut self,
        handles: &[VertexId],
        soft: &[(VertexId, f64)],
    ) -> Result<(), ArapError> {
        let start = Instant::now();
        let caller_role = roles(self.mesh.n_vertices(), handles, soft)?;
        let kappa = self.cells.kappa();
        let (mesh, order, rank) = (&self.mesh, &self.order, &self.rank);
        let numbering = Numbering::permuted(order, rank);
        let (h_in, s_in) = internal_ids(rank, handles, soft);
        let (analysis, assembled) = rayon::join(
            || {
                reduced_analysis(
                    &mesh.connectivity,
                    numbering,
                    Numbering::IDENTITY,
                    &caller_role,
                )
            },
            || {
                check_anchored(&mesh.connectivity, numbering, &caller_role)?;
                let role: Vec<VertexRole> =
                    order.iter().map(|&o| caller_role[o as usize]).collect();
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
    /// Heap bytes held by the solver (factor, weights, system, scratch), excluding its renumbered
    /// copy of the mesh: every field's heap by capacity (the factor and the factored matrix by their
    /// stored lengths, the factor's symbolic structure not counted).
    pub fn heap_bytes(&self) -> usize {
        // Destructured without `..`, so a new field cannot be left out.
        let Self {
            mesh: _,
            order,
            rank,
            cells,
            handles,
            internal_handles,
            soft,
            work,
            system,
            soft_targets,
            rotations,
            b,
            scale_range: _,
            scales,
            energy_scale: _,
            setup_time: _,
            interrupt: _, // a shared handle owned by the caller
        } = self;
        let System {
            free_of,
            free,
            coupling,
            factor,
            lower,
            soft_diag,
            constant,
            generation: _,
        } = system;
        let (pattern, values) = lower.parts();
        let lower_bytes = (pattern.col_ptr().len() + pattern.row_idx().len()) * size_of::<usize>()
            + std::mem::size_of_val(values);
        let factor_bytes = factor.factor_len() * size_of::<f64>() + factor.point_solve_bytes();
        vec_bytes(order)
            + vec_bytes(rank)
            + cells.heap_bytes()
            + vec_bytes(handles)
            + vec_bytes(internal_handles)
            + vec_bytes(soft)
            + vec_bytes(work)
            + vec_bytes(free_of)
            + vec_bytes(free)
            + vec_bytes(coupling)
            + factor_bytes
            + lower_bytes
            + vec_bytes(soft_diag)
            + vec_bytes(constant)
            + vec_bytes(soft_targets)
            + vec_bytes(rotations)
            + vec_bytes(b)
            + vec_bytes(scales)
    }

    /// Moves the soft targets (one per soft vertex, in the order given to [`Arap::new`]). Only
    /// right-hand sides change: nothing is refactored.
    ///
    /// # Errors
    ///
    /// [`ArapError::LengthMismatch`] unless there is one target per soft vertex,
    /// [`ArapError::NonFinite`] for a target with a NaN or infinite coordinate.
    pub fn set_soft_targets(&mut self, targets: &[Vec3]) -> Result<(), ArapError> {
        check_points("soft target", targets, self.soft.len())?;
        self.soft_targets.copy_from_slice(targets);
        Ok(())
    }

    /// Changes the soft weights (one per soft vertex, in the order given to [`Arap::new`], each
    /// finite and > 0). Only the diagonal changes: weights that grow are rank-one updates of the
    /// factor along their elimination-tree paths, when that is cheaper than a numeric
    /// refactorization with the symbolic analysis reused (O(nnz(L factor))); no allocation.
    ///
    /// # Errors
    ///
    /// [`ArapError::InvalidOption`] for a weight count other than the soft vertex count or a weight
    /// that is not finite and positive, [`ArapError::Factorization`] when the refactorization fails.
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
        // Each changed diagonal entry, by unknown (a soft vertex's free index), with its change:
        // from the weights the factor holds to the new ones.
        let free_of = &sys.free_of;
        let changes = weights
            .iter()
            .zip(&self.soft)
            .filter(|(&w, s)| w != s.1)
            .map(|(&w, &(v, old))| (free_of[v.idx()] as usize, (w - old) / kappa));
        sys.factor.add_to_diagonal(&sys.lower, changes)?;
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
    ///
    /// # Errors
    ///
    /// [`ArapError::InvalidOption`] for a range that does not satisfy `0 < lo <= 1 <= hi`.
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

    /// Sets (or with `None` clears) the request to stop that [`Arap::solve`] asks after every
    /// iteration; when it answers `true` the solve returns [`ArapError::Interrupted`] with the
    /// positions at the last iterate. O(1).
    pub fn set_interrupt(&mut self, interrupt: Option<Interrupt>) {
        self.interrupt = interrupt;
    }

    /// [`ArapError::Interrupted`] when the caller's interrupt asks to stop after `iterations`.
    pub(super) fn check_interrupt(&self, iterations: usize) -> Result<(), ArapError> {
        match &self.interrupt {
            Some(i) if i.requested() => Err(ArapError::Interrupted { iterations }),
            _ => Ok(()),
        }
    }

    /// The soft weights, in the order given to [`Arap::new`].
    pub fn soft_weights(&self) -> Vec<f64> {
        self.soft.iter().map(|&(_, w)| w).collect()
    }

    /// [`Arap::solve_until`] with the stopping rule optional (the body of every solve).
    pub(super) fn run_solve(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        update: Option<SoftUpdate<'_>>,
        stop: Option<StopRule<'_>>,
    ) -> Result<SolveReport, ArapError> {
        check_points("handle target", handle_targets, self.internal_handles.len())?;
        check_points("initial position", positions, self.mesh.n_vertices())?;
        if options.tolerance.is_nan() || options.tolerance < 0.0 {
            return Err(ArapError::InvalidOption(format!(
                "tolerance {} must be >= 0",
                options.tolerance
            )));
        }
        options
            .acceleration
            .check()
            .map_err(ArapError::InvalidOption)?;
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
        let report = self.iterate(handle_targets, &mut work, options, hook.as_mut(), stop);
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
        stop: Option<StopRule<'_>>,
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
        let mut run = Run {
            handle_targets,
            options,
            hook,
            stop: stop.map(|s| s as &mut Stop<'_>),
        };
        match options.acceleration {
            Acceleration::Lbfgs { memory } => {
                self.lbfgs(memory, &mut run, positions, &mut report)?
            }
            Acceleration::Anderson { window } => {
                self.fixed_point(Some(window), &mut run, positions, &mut report)?
            }
            Acceleration::None => self.fixed_point(None, &mut run, positions, &mut report)?,
        }
        Ok(report)
    }

    /// Lets the hook (if any) re-choose the soft targets for `positions` while the rotations are
    /// fitted on another thread (they depend on the positions alone); returns the energy (plus the
    /// hook's correction).
    pub(super) fn evaluate(
        &mut self,
        positions: &[Vec3],
        handle_targets: &[Vec3],
        hook: Option<&mut Hook<'_>>,
    ) -> Result<f64, ArapError> {
        let Some(h) = hook else {
            return Ok(self.local_step(positions));
        };
        for (p, &o) in positions.iter().zip(&self.order) {
            h.caller[o as usize] = *p;
        }
        // Soft targets in the caller's order of `soft` (internal ids map back through `order`,
        // and the soft list keeps the caller's order).
        h.targets.copy_from_slice(&self.soft_targets);
        for (w, s) in h.weights.iter_mut().zip(&self.soft) {
            *w = s.1;
        }
        let (cells, rotations, scales) = (&self.cells, &mut self.rotations, &mut self.scales);
        let range = self.scale_range;
        let mut sums = [0.0; 3];
        // The hook need not be `Send`: it runs here, the local step is the spawned task.
        let extra = rayon::in_place_scope(|scope| {
            scope.spawn(|_| sums = fit_rotations(cells, rotations, scales, range, positions));
            (h.update)(&h.caller, &mut h.targets, &mut h.weights)
        });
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
        Ok(self.local_energy(positions, sums) + extra)
    }

    /// The energy at `positions` (caller's order; handles are taken where `positions` puts them)
    /// with the current soft targets, and its gradient with respect to every vertex position
    /// (handle rows included; zero them to keep handles fixed). The rotations are the optimal ones
    /// for `positions`, so by the envelope theorem the gradient is that of the energy with the
    /// rotations held fixed, and it is exact: `2 kappa ((-L) x - b(R)) + 2 W (x - t)`. O(V + F).
    ///
    /// # Errors
    ///
    /// [`ArapError::LengthMismatch`] or [`ArapError::NonFinite`] unless `positions` has one finite
    /// position per vertex, [`ArapError::InvalidOption`] unless `gradient` is as long.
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
    pub(super) fn gather_free(&self, positions: &[Vec3], x: &mut [Vec3]) {
        x.par_iter_mut()
            .zip(self.system.free.par_iter())
            .with_min_len(POINT_TASK)
            .for_each(|(xk, &v)| *xk = positions[v as usize]);
    }

    /// Writes the free vertices' positions `x` (free order) into `positions`.
    pub(super) fn scatter_free(&self, x: &[Vec3], positions: &mut [Vec3]) {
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
        let sums = fit_rotations(
            &self.cells,
            &mut self.rotations,
            &mut self.scales,
            self.scale_range,
            positions,
        );
        self.local_energy(positions, sums)
    }

    /// The energy at `positions` from the local step's sums ([`fit_rotations`], just run for
    /// them): the cells' energy (with their scales when a range is set) and the soft terms.
    fn local_energy(&mut self, positions: &[Vec3], [dirichlet, trace, scaling]: [f64; 3]) -> f64 {
        let cells = &self.cells;
        let kappa = cells.kappa();
        self.energy_scale = kappa * (dirichlet.abs() + cells.rest_dirichlet.abs());
        let arap = kappa * (dirichlet + cells.rest_dirichlet) - 2.0 * trace + scaling;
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
    pub(super) fn global_step(&mut self, positions: &mut [Vec3]) -> Duration {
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
    pub(super) fn assemble_rhs(&mut self) {
        let (cells, rotations, scales) = (&self.cells, &self.rotations, &self.scales);
        let (free, constant) = (&self.system.free, &self.system.constant);
        self.b.par_iter_mut().enumerate().for_each(|(k, b)| {
            *b = constant[k] + cells.rotated_rhs(rotations, scales, free[k] as usize);
        });
    }
}

/// The local step: each cell's rotation fitted to `positions` (warm-started from `rotations`,
/// which it overwrites) and, with a scale `range` (as-similar-as-possible), its optimal uniform
/// scale for that rotation, `s_i = tr(R_i S_i) / D_i` clamped to the range (`D_i` the cell's rest
/// Dirichlet energy), written into `scales`. Returns the sums the energy is made of:
/// `[sum_i D_i(x), sum_i tr(R_i S_i), sum_i (s_i^2 - 1) D_i - 2 (s_i - 1) tr(R_i S_i)]` (`D_i(x)`
/// the cell's Dirichlet energy at `positions`, `S_i` its covariance; the last is the change of
/// energy from scale 1, zero without a range).
fn fit_rotations(
    cells: &Cells,
    rotations: &mut [Matrix3<f64>],
    scales: &mut [f64],
    range: Option<(f64, f64)>,
    positions: &[Vec3],
) -> [f64; 3] {
    ordered_sum(rotations, scales, |base, rs, ss, sum| {
        // The rotations of up to LANES cells fitted together; a short group pads with zero
        // covariances (identity, no steps).
        let mut s = [Matrix3::zeros(); LANES];
        let mut d = [0.0; LANES];
        for l in 0..rs.len() {
            (s[l], d[l]) = cells.covariance(positions, base + l);
        }
        let guess = std::array::from_fn(|l| rs.get(l).copied().unwrap_or_default());
        let fitted = fit_rotations_warm(&s, &guess);
        for (l, (r, scale)) in rs.iter_mut().zip(ss.iter_mut()).enumerate() {
            *r = fitted[l];
            let tr = (fitted[l] * s[l]).trace();
            sum[0] += d[l];
            sum[1] += tr;
            if let Some((lo, hi)) = range {
                let rest = cells.rest_cell[base + l];
                let best = if rest > 0.0 { tr / rest } else { 1.0 };
                *scale = best.clamp(lo, hi);
                sum[2] += (*scale * *scale - 1.0) * rest - 2.0 * (*scale - 1.0) * tr;
            }
        }
    })
}

/// Elements per parallel task in [`ordered_sum`] (a multiple of [`LANES`]): small enough that a
/// garment of a few thousand vertices is fitted on both threads.
const SUM_CHUNK: usize = 1024;

/// Calls `f(i, &mut a[i..i + g], &mut b[i..i + g], &mut sum)` for consecutive groups of `g = LANES`
/// elements (the last one shorter) of two slices of one length, in parallel, `f` adding each
/// element's terms into `sum` in element order, and adds the per-chunk sums in a fixed order (fixed
/// chunks, partial sums added in chunk order), so results are bitwise reproducible whatever the
/// thread scheduling.
fn ordered_sum<A: Send, B: Send, const K: usize>(
    a: &mut [A],
    b: &mut [B],
    f: impl Fn(usize, &mut [A], &mut [B], &mut [f64; K]) + Sync,
) -> [f64; K] {
    debug_assert_eq!(a.len(), b.len());
    let partial: Vec<[f64; K]> = a
        .par_chunks_mut(SUM_CHUNK)
        .zip(b.par_chunks_mut(SUM_CHUNK))
        .enumerate()
        .map(|(c, (chunk_a, chunk_b))| {
            let mut sum = [0.0; K];
            let groups = chunk_a.chunks_mut(LANES).zip(chunk_b.chunks_mut(LANES));
            for (g, (group_a, group_b)) in groups.enumerate() {
                f(c * SUM_CHUNK + g * LANES, group_a, group_b, &mut sum);
            }
            sum
        })
        .collect();
    partial.into_iter().fold([0.0; K], |mut a, b| {
        a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
        a
    })
}

pub(super) fn check_points(
    what: &'static str,
    points: &[Vec3],
    expected: usize,
) -> Result<(), ArapError> {
    if points.len() != expected {
        return Err(ArapError::LengthMismatch {
            what,
            expected,
            got: points.len(),
        });
    }
    if let Some((index, _axis)) = crate::math::first_non_finite(points) {
        return Err(ArapError::NonFinite { what, index });
    }
    Ok(())
}

/// Heap bytes of a vector's buffer (its capacity).
fn vec_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * size_of::<T>()
}

/// Convenience: a rigid copy of the rest positions as an initial guess.
pub fn rest_positions(mesh: &TriMesh) -> Vec<Vec3> {
    mesh.positions.as_slice().to_vec()
}
