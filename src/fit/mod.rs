//! Offline garment fitting: the CRDL layer of the DARTs seed (section 4). A template's feature
//! lines are driven to target lines; ARAP keeps the rest of the template as rigid as possible; a
//! prior (body or scan) draws nearby parts to a clearance and keeps the garment outside; a
//! silhouette can constrain the projected outline.
//!
//! - [`terms`]: the added energy terms with exact gradients.
//! - [`solve`]: the fit and its two solvers (local/global + Anderson; L-BFGS).
//! - [`collision`]: the penetration guarantee (lines inside the body, depths, projection).
//! - [`convergence`]: the stopping rule's windowed decrease and the gradient norm.
//! - [`lbfgs`]: the L-BFGS minimiser.
//! - [`files`]: target lines and fit outputs as files.
//! - [`from_files`]: a fit from files to files (`darts fit`).
//! - [`picture`]: pictures of fits.
//! - [`eval`]: the synthetic benchmark with ground truth (`darts eval-fit`).
//! - [`demo`]: the fits of `darts demo`.
//! - [`variations`]: seeded fresh line targets from a template's own lines.

pub mod collision;
pub mod convergence;
pub mod demo;
pub mod error;
pub mod eval;
pub mod files;
pub mod from_files;
pub mod lbfgs;
pub mod picture;
pub mod scanner;
pub mod solve;
pub mod synthetic;
pub mod terms;
pub mod variations;

pub use demo::{demo_fits, demo_targets, DemoFit, DEMO_FITS};
pub use error::FitError;
pub use eval::{evaluate, ground_truth_warps, EvalCase, EvalOptions, EvalRow, ModeRow};
pub use from_files::{fit_files, FitFiles};
pub use picture::{eval_picture, fit_picture, fits_picture};
pub use solve::{fit, line_handles, Fit, FitInputs, FitOptions, FitReport, HandleMode, Solver};
pub use terms::SilhouetteTerm;
