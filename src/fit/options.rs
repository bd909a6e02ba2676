//! The options of a fit: how line vertices follow their targets, the solver, the weights, the
//! stopping rule and the penetration guarantee.

use serde::Serialize;

use super::FitError;
use crate::arap::{Acceleration, ArapEnergy};

/// How feature-line vertices follow their targets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum HandleMode {
    /// Fixed exactly at the targets (ARAP handles).
    Hard,
    /// Pulled by `w_h |x_h - t_h|^2` with this `w_h`.
    Soft(f64),
}

/// Which solver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Solver {
    /// Prefactored local/global; soft terms enter as targets on a constant diagonal, iterated as
    /// [`Acceleration`] says.
    LocalGlobal {
        /// Plain, Anderson or L-BFGS iterations.
        acceleration: Acceleration,
    },
    /// L-BFGS on the energy and its exact gradient.
    Lbfgs {
        /// History length.
        memory: usize,
    },
}

/// Which [`Solver`], without its history: what a name (`"local-global"`) says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SolverKind {
    /// [`Solver::LocalGlobal`].
    #[default]
    LocalGlobal,
    /// [`Solver::Lbfgs`].
    Lbfgs,
}

crate::names::named! {
    SolverKind, "solver" {
        LocalGlobal = "local-global": "Prefactored local/global with Anderson acceleration (fast)",
        Lbfgs = "lbfgs": "L-BFGS on the energy and its exact gradient (differentiable path)",
    }
}

impl SolverKind {
    /// This solver with `history` (the command line's `--anderson`): local/global's Anderson
    /// window, plain iterations for 0 ([`Solver::local_global`]); L-BFGS's memory, at least 1.
    pub fn with_history(self, history: usize) -> Solver {
        match self {
            SolverKind::LocalGlobal => Solver::local_global(history),
            SolverKind::Lbfgs => Solver::Lbfgs {
                memory: history.max(1),
            },
        }
    }
}

impl Solver {
    /// Local/global with Anderson acceleration over a window of `window` iterates, or plain
    /// iterations for 0 (the command line's `--anderson W`).
    pub fn local_global(window: usize) -> Self {
        Solver::LocalGlobal {
            acceleration: if window > 0 {
                Acceleration::Anderson { window }
            } else {
                Acceleration::None
            },
        }
    }

    /// Which solver this is (its name is the kind's).
    pub fn kind(&self) -> SolverKind {
        match self {
            Solver::LocalGlobal { .. } => SolverKind::LocalGlobal,
            Solver::Lbfgs { .. } => SolverKind::Lbfgs,
        }
    }

    /// Its history: the window or memory of local/global's acceleration (0 without one), the
    /// memory of L-BFGS.
    pub fn history(&self) -> usize {
        match *self {
            Solver::LocalGlobal { acceleration } => match acceleration {
                Acceleration::None => 0,
                Acceleration::Anderson { window } => window,
                Acceleration::Lbfgs { memory } => memory,
            },
            Solver::Lbfgs { memory } => memory,
        }
    }
}

/// Weights and stopping rules of a fit. Distances are in the template's units (decimetres for the
/// bundled library).
#[derive(Clone, Debug, Serialize)]
pub struct FitOptions {
    /// The ARAP energy.
    #[serde(skip)]
    pub energy: ArapEnergy,
    /// How line vertices follow their targets.
    pub handles: HandleMode,
    /// Per-cell uniform stretch allowed besides rotation (as-similar-as-possible), as `[lo, hi]`;
    /// `None` is plain ARAP. Garments stretch, so fits allow some by default.
    pub stretch: Option<(f64, f64)>,
    /// `w_fit` with a body prior (a gentle pull: the body does not say how loose a garment is).
    pub fit_weight: f64,
    /// `w_fit` with a scan prior (the scan is the garment's surface, so it pulls harder).
    pub scan_weight: f64,
    /// `w_pen`.
    pub penetration_weight: f64,
    /// `δ`: how far outside the prior the garment should sit.
    pub clearance: f64,
    /// `r_fit`: vertices within this distance of the body prior are drawn to the clearance.
    pub fit_radius: f64,
    /// `r_fit` for a scan prior (which the garment should reach everywhere, so it is larger).
    pub scan_radius: f64,
    /// A vertex is drawn to a scan only where the scan's normal and the garment's are within
    /// `acos` of this (0.5: 60 degrees); -1 turns the check off. Scans must be oriented toward
    /// their scanner (outward), as [`crate::fit::scanner::range_scan`] makes them.
    pub scan_normal_cosine: f64,
    /// `w_sil`.
    pub silhouette_weight: f64,
    /// The solver.
    pub solver: Solver,
    /// Iteration cap (of the fit; each round of the penetration guarantee has the same cap).
    pub max_iterations: usize,
    /// Local/global stops when the energy decreased by at most this, relatively, over the last
    /// [`FitOptions::window`] iterations: `|E_{k-w} - E_k| <= tolerance |E_k|`; 0 runs every
    /// iteration. A window, not one iteration: Anderson's extrapolations and a refactorization
    /// after a contact weight grows make single steps stall and jump, so a per-iteration change
    /// stops on a stall far from the minimum or never stops on the noise; over a window the rule
    /// measures the rate the solve is still making progress at. The report states the decrease
    /// over the last window and the gradient norm at the result. (L-BFGS keeps its per-iteration
    /// rule.)
    pub tolerance: f64,
    /// Iterations over which [`FitOptions::tolerance`] is measured (>= 1).
    pub window: usize,
    /// With a body prior and `penetration_weight > 0`, the fit's result has no vertex deeper than
    /// this inside the body, except line vertices of target lines that lie inside it themselves
    /// ([`super::FitReport::lines_inside_prior`]); `None` leaves it to the penetration term.
    pub penetration_tolerance: Option<f64>,
    /// Rounds of the penetration guarantee (projection onto the clearance surface, then a
    /// re-solve with the projected vertices held); what is still deeper after them is projected
    /// without a re-solve.
    pub guarantee_rounds: usize,
    /// A vertex that moved less than this (prior units) since its last exact distance query
    /// reuses it to first order instead of querying again: the tangent plane of the body, the
    /// fixed closest point of a scan (an upper bound of the distance, as in ICP). The model's
    /// error is about `moved^2 / (2 R)` for surface curvature radius `R`. 0: always query.
    /// The fit's final report is always exact.
    pub requery: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            energy: ArapEnergy::SpokesAndRims,
            handles: HandleMode::Hard,
            stretch: Some((0.7, 1.5)),
            fit_weight: 0.05,
            scan_weight: 0.5,
            penetration_weight: 20.0,
            clearance: 0.05,
            fit_radius: 0.1,
            scan_radius: 1.0,
            scan_normal_cosine: 0.5,
            silhouette_weight: 1.0,
            solver: Solver::LocalGlobal {
                acceleration: Acceleration::Anderson { window: 5 },
            },
            max_iterations: 600,
            tolerance: 1e-5,
            window: 10,
            penetration_tolerance: Some(0.01),
            guarantee_rounds: 6,
            requery: 0.01,
        }
    }
}

impl FitOptions {
    pub(super) fn check(&self) -> Result<(), FitError> {
        let nonneg = |name, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(FitError::BadOption {
                    name,
                    value: v,
                    why: "must be finite and >= 0",
                })
            }
        };
        nonneg("fit_weight", self.fit_weight)?;
        nonneg("scan_weight", self.scan_weight)?;
        nonneg("penetration_weight", self.penetration_weight)?;
        nonneg("clearance", self.clearance)?;
        nonneg("fit_radius", self.fit_radius)?;
        nonneg("scan_radius", self.scan_radius)?;
        nonneg("silhouette_weight", self.silhouette_weight)?;
        nonneg("tolerance", self.tolerance)?;
        nonneg("requery", self.requery)?;
        if let Some(t) = self.penetration_tolerance {
            nonneg("penetration_tolerance", t)?;
        }
        let history = match self.solver {
            Solver::LocalGlobal { acceleration } => match acceleration {
                Acceleration::None => None,
                Acceleration::Anderson { window } => Some(("anderson_window", window)),
                Acceleration::Lbfgs { memory } => Some(("lbfgs_memory", memory)),
            },
            Solver::Lbfgs { memory } => Some(("lbfgs_memory", memory)),
        };
        if let Some((name, n)) = history {
            if !(1..=Acceleration::MAX_HISTORY).contains(&n) {
                return Err(FitError::BadOption {
                    name,
                    value: n as f64,
                    why: "must be in 1..=64 (Acceleration::MAX_HISTORY)",
                });
            }
        }
        if self.window == 0 {
            return Err(FitError::BadOption {
                name: "window",
                value: 0.0,
                why: "must be >= 1",
            });
        }
        if !(self.scan_normal_cosine.is_finite() && self.scan_normal_cosine.abs() <= 1.0) {
            return Err(FitError::BadOption {
                name: "scan_normal_cosine",
                value: self.scan_normal_cosine,
                why: "must be in [-1, 1]",
            });
        }
        if let HandleMode::Soft(w) = self.handles {
            if !(w.is_finite() && w > 0.0) {
                return Err(FitError::BadOption {
                    name: "handle_weight",
                    value: w,
                    why: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}
