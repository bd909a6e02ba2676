//! Errors of the cloth simulator.

use thiserror::Error;

use crate::linalg::CholeskyError;
use crate::mesh::MeshError;
use crate::query::QueryError;

/// What can go wrong setting up or stepping a [`super::Cloth`].
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// An option is out of its range (the message names it and the range).
    #[error("invalid simulation option: {0}")]
    InvalidOption(String),
    /// A vertex index (pinned vertex, spring end) is not a vertex of the garment.
    #[error("{what} {index} is not a garment vertex (the garment has {n_vertices})")]
    VertexOutOfRange {
        /// What the index came from (e.g. "pinned vertex", "spring end").
        what: &'static str,
        /// The index.
        index: usize,
        /// The garment's vertex count.
        n_vertices: usize,
    },
    /// A list has the wrong length (positions per vertex, body frames of one topology...).
    #[error("{what}: expected {expected}, got {got}")]
    LengthMismatch {
        /// What was counted.
        what: &'static str,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A position (input or computed) is NaN or infinite.
    #[error("{what}: vertex {index} is not finite")]
    NotFinite {
        /// Which positions.
        what: &'static str,
        /// The vertex.
        index: usize,
    },
    /// A triangle of the rest shape has (almost) no area, so its strain is undefined.
    #[error("rest triangle {0} has no area")]
    DegenerateTriangle(usize),
    /// The system matrix could not be factored.
    #[error("the cloth's system matrix: {0}")]
    Factor(#[from] CholeskyError),
    /// A body frame is not a valid mesh.
    #[error("collision body: {0}")]
    Body(#[from] MeshError),
    /// The caller asked to stop ([`crate::interrupt::Interrupt`]).
    #[error("interrupted")]
    Interrupted,
    /// A body query failed.
    #[error("collision body query: {0}")]
    Query(#[from] QueryError),
}
