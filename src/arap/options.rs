//! Options and report of a solve: the acceleration, the iteration limits, the time per phase, and
//! the soft-target update hook.

use std::time::Duration;

use crate::math::Vec3;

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

/// Which [`Acceleration`], without its history: what a name (`"anderson"`) says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AccelerationKind {
    /// [`Acceleration::None`].
    #[default]
    None,
    /// [`Acceleration::Anderson`].
    Anderson,
    /// [`Acceleration::Lbfgs`].
    Lbfgs,
}

crate::names::named! {
    AccelerationKind, "acceleration" {
        None = "none": "plain local/global iterations, as libigl's arap_solve",
        Anderson = "anderson": "Anderson acceleration over a window of the last iterates",
        Lbfgs = "lbfgs": "L-BFGS with the prefactored global matrix as initial inverse Hessian",
    }
}

impl AccelerationKind {
    /// The history of a caller who gives none: an Anderson window of 5 (Peng et al.'s choice),
    /// an L-BFGS memory of 3 (see [`Acceleration::Lbfgs`]); 0 for none.
    pub fn default_history(self) -> usize {
        match self {
            AccelerationKind::None => 0,
            AccelerationKind::Anderson => 5,
            AccelerationKind::Lbfgs => 3,
        }
    }

    /// This acceleration with `history` as its Anderson window or L-BFGS memory (unused for
    /// none); [`Acceleration::check`] tells whether it is in range.
    pub fn with_history(self, history: usize) -> Acceleration {
        match self {
            AccelerationKind::None => Acceleration::None,
            AccelerationKind::Anderson => Acceleration::Anderson { window: history },
            AccelerationKind::Lbfgs => Acceleration::Lbfgs { memory: history },
        }
    }
}

impl From<AccelerationKind> for Acceleration {
    /// The acceleration with its [`AccelerationKind::default_history`].
    fn from(kind: AccelerationKind) -> Self {
        kind.with_history(kind.default_history())
    }
}

impl Acceleration {
    /// The largest Anderson window or L-BFGS memory accepted: each kept iterate costs two vectors
    /// of the mesh's size, and windows past a few dozen stop helping.
    pub const MAX_HISTORY: usize = 64;

    /// Which acceleration this is (its name is the kind's).
    pub fn kind(&self) -> AccelerationKind {
        match self {
            Acceleration::None => AccelerationKind::None,
            Acceleration::Anderson { .. } => AccelerationKind::Anderson,
            Acceleration::Lbfgs { .. } => AccelerationKind::Lbfgs,
        }
    }

    /// Checks the window or memory: at least 1 and at most [`Acceleration::MAX_HISTORY`].
    ///
    /// # Errors
    ///
    /// A message naming the option and its range otherwise.
    pub fn check(&self) -> Result<(), String> {
        let (name, n) = match *self {
            Acceleration::None => return Ok(()),
            Acceleration::Anderson { window } => ("Anderson window", window),
            Acceleration::Lbfgs { memory } => ("L-BFGS memory", memory),
        };
        if (1..=Self::MAX_HISTORY).contains(&n) {
            Ok(())
        } else {
            Err(format!(
                "{name} {n} is out of range: use 1 to {}",
                Self::MAX_HISTORY
            ))
        }
    }
}

/// Options of [`Arap::solve`](super::Arap::solve).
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

/// Wall-clock time spent in each phase of [`Arap::solve`](super::Arap::solve).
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
    /// True when the relative energy change reached the tolerance, or the caller's stopping rule
    /// ([`Arap::solve_until`](super::Arap::solve_until)) ended the solve.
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

    /// Counts an iteration that ended at energy `e`; returns whether the tolerance or the
    /// caller's stopping rule `stop` (asked with the energies including `e`) is met.
    pub(super) fn record(&mut self, e: f64, tolerance: f64, stop: Option<&mut Stop<'_>>) -> bool {
        self.converged = relative_change_small(self.final_energy(), e, tolerance);
        self.iterations += 1;
        self.energies.push(e);
        if !self.converged {
            if let Some(stop) = stop {
                self.converged = stop(&self.energies);
            }
        }
        self.converged
    }
}

/// Re-chooses soft targets (and optionally soft weights) from the current positions; see
/// [`Arap::solve_with`](super::Arap::solve_with).
pub type SoftUpdate<'a> = &'a mut dyn FnMut(&[Vec3], &mut [Vec3], &mut [f64]) -> f64;

/// A caller's stopping rule, asked after every iteration with the energies so far (index 0: the
/// start, as in [`SolveReport::energies`]); `true` ends the solve as converged. See
/// [`Arap::solve_until`](super::Arap::solve_until).
pub type StopRule<'a> = &'a mut dyn FnMut(&[f64]) -> bool;

/// The function behind a [`StopRule`], with its own lifetime (so it can be reborrowed shorter).
pub(super) type Stop<'s> = dyn FnMut(&[f64]) -> bool + 's;

fn relative_change_small(previous: f64, current: f64, tol: f64) -> bool {
    tol > 0.0 && (previous - current).abs() <= tol * previous.abs().max(current.abs())
}
