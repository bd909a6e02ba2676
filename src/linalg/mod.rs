//! Sparse linear algebra: the one sparse matrix type of the library and its conversions.

pub mod cholesky;
mod error;
pub(crate) mod lbfgs;
mod point_solve;
pub mod sparse;
mod supernodal_llt;
mod supernodes;

pub use error::CholeskyError;
pub use sparse::SparseMatrix;
