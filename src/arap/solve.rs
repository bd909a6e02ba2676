//! The solve entry points: [`Arap::solve`], with a soft-target hook ([`Arap::solve_with`]) and
//! with a caller's stopping rule ([`Arap::solve_until`]).

use super::{Arap, ArapError, SoftUpdate, SolveOptions, SolveReport, StopRule};
use crate::math::Vec3;

impl Arap {
    /// Deforms `positions` (in: the initial guess, out: the result; one per vertex) so that handle `k`
    /// sits at `handle_targets[k]`, minimizing the energy.
    ///
    /// ```
    /// use darts::arap::{rest_positions, Arap, ArapEnergy, SolveOptions};
    /// use darts::math::Vec3;
    /// use darts::mesh::{TriMesh, VertexId};
    /// // A strip of four unit squares along x: its left end fixed, its right end lifted further
    /// // and further, each solve reusing the one factorization.
    /// let p: Vec<Vec3> = (0..10).map(|k| Vec3::new((k / 2) as f64, (k % 2) as f64, 0.0)).collect();
    /// let faces: Vec<[u32; 3]> = (0..4).flat_map(|i| [[2 * i, 2 * i + 2, 2 * i + 3], [2 * i, 2 * i + 3, 2 * i + 1]]).collect();
    /// let mesh = TriMesh::from_triangles(p.clone(), &faces).unwrap();
    /// let handles = [0, 1, 8, 9].map(VertexId);
    /// let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &handles).unwrap();
    /// let mut last_energy = 0.0;
    /// for lift in [0.5, 1.0, 1.5] {
    ///     let up = Vec3::new(0.0, 0.0, lift);
    ///     let targets = [p[0], p[1], p[8] + up, p[9] + up];
    ///     let mut x = rest_positions(&mesh);
    ///     let report = arap.solve(&targets, &mut x, &SolveOptions::default()).unwrap();
    ///     assert_eq!(x[8], targets[2]); // handles sit exactly at their targets
    ///     assert!(x[4].z > 0.0 && x[4].z < lift); // the middle follows part of the way
    ///     assert!(report.final_energy() > last_energy); // bending further costs more
    ///     last_energy = report.final_energy();
    /// }
    /// ```
    ///
    /// # Errors
    ///
    /// [`ArapError::LengthMismatch`] unless there is one target per handle and one position per
    /// vertex, [`ArapError::NonFinite`] for a non-finite target or position,
    /// [`ArapError::InvalidOption`] for a negative or NaN tolerance or an Anderson window or
    /// L-BFGS memory outside `1..=`[`Acceleration::MAX_HISTORY`](super::Acceleration::MAX_HISTORY), [`ArapError::Interrupted`] when
    /// the interrupt set with [`Arap::set_interrupt`] asks to stop.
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
    ///
    /// # Errors
    ///
    /// As [`Arap::solve`], and as [`Arap::set_soft_weights`] and [`Arap::set_soft_targets`] for
    /// what `update` writes; [`ArapError::InvalidOption`] when it returns a non-finite energy.
    pub fn solve_with(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        update: Option<SoftUpdate<'_>>,
    ) -> Result<SolveReport, ArapError> {
        self.run_solve(handle_targets, positions, options, update, None)
    }

    /// [`Arap::solve_with`] that also ends when the caller's rule `stop` says so: it is asked after
    /// every iteration with the energies so far (index 0: the start; the last: the current
    /// positions) and its `true` ends the solve with [`SolveReport::converged`] set, as when the
    /// relative change reaches [`SolveOptions::tolerance`] (set that to 0 to stop by the rule alone).
    /// One solve keeps the acceleration's history across all its iterations, so a rule over several
    /// iterations (a windowed decrease, say) is checked here at every iteration rather than between
    /// short solves that would each restart the history. O(1) extra per iteration, besides what
    /// `stop` does.
    ///
    /// ```
    /// use darts::arap::{rest_positions, Acceleration, Arap, ArapEnergy, SolveOptions};
    /// use darts::math::Vec3;
    /// use darts::mesh::{TriMesh, VertexId};
    /// let p: Vec<Vec3> = (0..10).map(|k| Vec3::new((k / 2) as f64, (k % 2) as f64, 0.0)).collect();
    /// let faces: Vec<[u32; 3]> = (0..4).flat_map(|i| [[2 * i, 2 * i + 2, 2 * i + 3], [2 * i, 2 * i + 3, 2 * i + 1]]).collect();
    /// let mesh = TriMesh::from_triangles(p.clone(), &faces).unwrap();
    /// let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &[0, 1, 8, 9].map(VertexId)).unwrap();
    /// let up = Vec3::new(0.0, 0.0, 1.0);
    /// let targets = [p[0], p[1], p[8] + up, p[9] + up];
    /// let mut x = rest_positions(&mesh);
    /// let options = SolveOptions { max_iterations: 500, tolerance: 0.0, acceleration: Acceleration::Anderson { window: 5 } };
    /// // Stop once the energy fell by at most 1e-9 of itself over the last 5 iterations.
    /// let mut stop = |e: &[f64]| e.len() > 5 && e[e.len() - 6] - e[e.len() - 1] <= 1e-9 * e[e.len() - 1].abs();
    /// let report = arap.solve_until(&targets, &mut x, &options, None, &mut stop).unwrap();
    /// assert!(report.converged && report.iterations < 500);
    /// ```
    ///
    /// # Errors
    ///
    /// As [`Arap::solve_with`].
    pub fn solve_until(
        &mut self,
        handle_targets: &[Vec3],
        positions: &mut [Vec3],
        options: &SolveOptions,
        update: Option<SoftUpdate<'_>>,
        stop: StopRule<'_>,
    ) -> Result<SolveReport, ArapError> {
        self.run_solve(handle_targets, positions, options, update, Some(stop))
    }
}
