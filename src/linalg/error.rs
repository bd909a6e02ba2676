//! The error of the sparse Cholesky factorization.

/// Why a factorization failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CholeskyError {
    /// The matrix is not symmetric positive definite (numerically).
    #[error("the system matrix is not positive definite (is a component free of handles?)")]
    NotPositiveDefinite,
    /// The symbolic analysis failed (out of memory or index overflow).
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// The matrix given to a numeric factorization does not have the analysed size.
    #[error("the matrix does not have the analysed sparsity pattern")]
    Pattern,
}
