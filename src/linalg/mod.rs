//! Sparse linear algebra: the one sparse matrix type of the library and its conversions.

pub mod cholesky;
mod diagonal_update;
mod error;
pub(crate) mod lbfgs;
pub mod ordering_cache;
mod point_solve;
mod sparse;
mod supernodal_llt;
mod supernodes;

pub use error::CholeskyError;
#[cfg(feature = "nalgebra-sparse")]
pub use sparse::to_nalgebra;
#[cfg(feature = "sprs")]
pub use sparse::to_sprs;
pub use sparse::SparseMatrix;
pub use sparse::{diagonal, from_csc_parts, mul_vec, symmetric_lower_mul_points, triplets};
