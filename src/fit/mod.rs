//! Offline garment fitting: the CRDL layer of the DARTs seed (section 4). A template's feature
//! lines are driven to target lines; ARAP keeps the rest of the template as rigid as possible; a
//! prior (body or scan) draws nearby parts to a clearance and keeps the garment outside; a
//! silhouette can constrain the projected outline.
//!
//! - [`terms`]: the added energy terms with exact gradients.
//! - [`solve`]: the fit and its two solvers (local/global + Anderson; L-BFGS).
//! - [`lbfgs`]: the L-BFGS minimiser.
//! - [`files`]: target lines and fit outputs as files.

pub mod error;
pub mod files;
pub mod lbfgs;
pub mod scanner;
pub mod solve;
pub mod synthetic;
pub mod terms;

pub use error::FitError;
pub use solve::{fit, line_handles, Fit, FitInputs, FitOptions, FitReport, HandleMode, Solver};
pub use terms::SilhouetteTerm;
