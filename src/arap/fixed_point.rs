//! The fixed-point driver: plain local/global iterations, optionally Anderson-accelerated.

use std::time::Instant;

use super::anderson::Anderson;
use super::solver::Run;
use super::{Arap, ArapError, SolveReport};
use crate::linalg::symmetric_lower_mul_points;
use crate::math::Vec3;

impl Arap {
    /// Plain local/global iterations, or Anderson-accelerated ones with `window`, from positions
    /// whose rotations and energy (`report.energies[0]`) were just evaluated.
    pub(super) fn fixed_point(
        &mut self,
        window: Option<usize>,
        run: &mut Run<'_, '_>,
        positions: &mut [Vec3],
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
        while report.iterations < run.options.max_iterations {
            let t = Instant::now();
            report.times.solve += self.global_step(positions);
            report.times.global += t.elapsed();
            let mut t = Instant::now();
            let mut e;
            if let (Some(aa), Some(x), Some(g)) = (anderson.as_mut(), x.as_mut(), g.as_mut()) {
                // positions now hold G(x); extrapolate from the history.
                let ta = Instant::now();
                self.gather_free(positions, g);
                let lower = &self.system.lower;
                if generation != self.system.generation {
                    // Soft weights changed by the hook: the history is carried into the new
                    // matrix's inner product.
                    generation = self.system.generation;
                    aa.rebase(|v, av| symmetric_lower_mul_points(lower, v, av, &mut spill));
                }
                aa.step(x, g, |v, av| {
                    symmetric_lower_mul_points(lower, v, av, &mut spill);
                });
                self.scatter_free(x, positions);
                report.times.acceleration += ta.elapsed();
                // The local steps below are timed apart from the bookkeeping above.
                t = Instant::now();
                e = self.evaluate(positions, run.handle_targets, run.hook.as_deref_mut())?;
                let accepted = e <= report.final_energy();
                aa.outcome(accepted);
                if !accepted {
                    report.rejections += 1;
                    // Keep the plain iterate G(x), still in `g`.
                    x.copy_from_slice(g);
                    self.scatter_free(x, positions);
                    e = self.evaluate(positions, run.handle_targets, run.hook.as_deref_mut())?;
                }
            } else {
                e = self.evaluate(positions, run.handle_targets, run.hook.as_deref_mut())?;
            }
            report.times.local += t.elapsed();
            if report.record(e, run.options.tolerance, run.stop.as_deref_mut()) {
                break;
            }
            self.check_interrupt(report.iterations)?;
        }
        Ok(())
    }
}
