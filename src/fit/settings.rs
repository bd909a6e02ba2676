//! The options of a fit by the names users give them: the command line (`darts fit --iters
//! ...`) and Python (`darts.fit(..., iters=...)`) both build their [`FitOptions`] here, so the two
//! cannot drift apart.

use super::{FitOptions, HandleMode, SolverKind};

/// The options of a fit as `darts fit` names them (Python's keyword options, with `_` for `-`).
/// [`FitSettings::default`] is [`FitOptions::default`] in these terms; [`FitSettings::apply`]
/// turns them into [`FitOptions`].
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// `iters`: [`FitOptions::max_iterations`].
    pub iters: usize,
    /// `tol`: [`FitOptions::tolerance`].
    pub tol: f64,
    /// `solver`: local/global or L-BFGS.
    pub solver: SolverKind,
    /// `anderson`: local/global's Anderson window (0: plain iterations), L-BFGS's memory (at
    /// least 1); see [`SolverKind::with_history`].
    pub anderson: usize,
    /// `handle_weight`: soft line handles with this weight; `None`, hard handles
    /// ([`FitOptions::handles`]).
    pub handle_weight: Option<f64>,
    /// `fit_weight`: [`FitOptions::fit_weight`].
    pub fit_weight: f64,
    /// `scan_weight`: [`FitOptions::scan_weight`].
    pub scan_weight: f64,
    /// `rigid`: plain ARAP, no per-cell stretch ([`FitOptions::stretch`] `None`).
    pub rigid: bool,
    /// `penetration_weight`: [`FitOptions::penetration_weight`].
    pub penetration_weight: f64,
    /// `clearance`: [`FitOptions::clearance`].
    pub clearance: f64,
    /// `fit_radius`: [`FitOptions::fit_radius`].
    pub fit_radius: f64,
    /// `silhouette_weight`: [`FitOptions::silhouette_weight`].
    pub silhouette_weight: f64,
}

impl FitSettings {
    /// The names of the settings, in the order of `darts fit --help` (the command line writes
    /// `-` for `_`).
    pub const NAMES: [&'static str; 12] = [
        "iters",
        "tol",
        "solver",
        "anderson",
        "handle_weight",
        "fit_weight",
        "scan_weight",
        "rigid",
        "penetration_weight",
        "clearance",
        "fit_radius",
        "silhouette_weight",
    ];

    /// `base` with these settings: the options they name set, the others (energy, stretch bounds
    /// unless `rigid`, scan radius, window, guarantee, ...) kept.
    pub fn apply(&self, base: FitOptions) -> FitOptions {
        FitOptions {
            handles: self
                .handle_weight
                .map_or(HandleMode::Hard, HandleMode::Soft),
            fit_weight: self.fit_weight,
            scan_weight: self.scan_weight,
            stretch: if self.rigid { None } else { base.stretch },
            penetration_weight: self.penetration_weight,
            clearance: self.clearance,
            fit_radius: self.fit_radius,
            silhouette_weight: self.silhouette_weight,
            solver: self.solver.with_history(self.anderson),
            max_iterations: self.iters,
            tolerance: self.tol,
            ..base
        }
    }

    /// The default options with these settings.
    pub fn options(&self) -> FitOptions {
        self.apply(FitOptions::default())
    }
}

impl Default for FitSettings {
    /// [`FitOptions::default`]'s values: 600 iterations, tolerance 1e-5, local/global with an
    /// Anderson window of 5, hard handles, stretch allowed.
    fn default() -> Self {
        let o = FitOptions::default();
        Self {
            iters: o.max_iterations,
            tol: o.tolerance,
            solver: o.solver.kind(),
            anderson: o.solver.history(),
            handle_weight: match o.handles {
                HandleMode::Hard => None,
                HandleMode::Soft(w) => Some(w),
            },
            fit_weight: o.fit_weight,
            scan_weight: o.scan_weight,
            rigid: o.stretch.is_none(),
            penetration_weight: o.penetration_weight,
            clearance: o.clearance,
            fit_radius: o.fit_radius,
            silhouette_weight: o.silhouette_weight,
        }
    }
}
