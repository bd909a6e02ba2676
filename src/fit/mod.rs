//! Offline garment fitting: the ARAP layer of the DARTs paper (CRDL, section 4). A template's feature
//! lines are driven to target lines; ARAP keeps the rest of the template as rigid as possible; a
//! prior (body or scan) draws nearby parts to a clearance and keeps the garment outside; a
//! silhouette can constrain the projected outline.
//!
//! - The added energy terms with exact gradients ([`Terms`], [`SilhouetteTerm`], [`TermValues`]).
//! - [`fit()`]: the fit and its two solvers (local/global + Anderson; L-BFGS), [`FitOptions`], [`FitReport`].
//! - [`FitSettings`]: the options by the names of `darts fit` and Python's `darts.fit`.
//! - [`collision`]: the penetration guarantee (lines inside the body, depths, projection).
//! - [`convergence`]: the stopping rule's windowed decrease and the gradient norm.
//! - [`lbfgs`]: the L-BFGS minimiser.
//! - [`files`]: target lines and fit outputs as files.
//! - [`fit_files`]: a fit from files to files (`darts fit`).
//! - [`fit_picture`], [`fits_picture`], [`eval_picture`]: pictures of fits.
//! - [`evaluate`]: the synthetic benchmark with ground truth (`darts eval-fit`).
//! - [`demo_fits`]: the fits of `darts demo`.
//! - [`variations`]: seeded fresh line targets from a template's own lines.

pub mod collision;
pub mod convergence;
mod demo;
mod error;
mod eval;
pub mod files;
mod from_files;
pub mod lbfgs;
mod options;
mod picture;
pub mod scanner;
mod settings;
mod solve;
pub mod synthetic;
mod terms;
pub mod variations;

pub use demo::{
    demo_fits, demo_targets, lift_out_of, loosened_targets, DemoFit, DEMO_FITS, DEMO_HEM_WIDENING,
};
pub use error::{FitError, TargetBounds};
pub use eval::{
    evaluate, ground_truth_warps, synthetic_case, EvalCase, EvalOptions, EvalRow, ModeRow,
};
pub use from_files::{
    check_camera_placement, fit_files, fit_output_names, fit_targets_into, FitFiles,
};
pub use options::{FitOptions, HandleMode, Solver, SolverKind};
pub use picture::{eval_picture, fit_picture, fits_picture};
pub use settings::FitSettings;
pub use solve::best_rigid_motion;
pub use solve::{fit, line_handles, Fit, FitInputs, FitReport};
pub use terms::SilhouetteTerm;
pub use terms::{CollisionTerm, DistanceCache, NormalCheck, PriorTerm, TermValues, Terms};
