//! Errors of ARAP set-up and solving.

use crate::linalg::CholeskyError;
use crate::mesh::{MeshError, VertexId};

/// What is wrong with an ARAP problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ArapError {
    /// A handle or soft-target vertex id is not a vertex of the mesh.
    #[error("{role} {position} is vertex {vertex}, but the mesh has {vertex_count} vertices")]
    VertexOutOfRange {
        /// "handle" or "soft target".
        role: &'static str,
        /// Position in the list given.
        position: usize,
        /// The id given.
        vertex: VertexId,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// A vertex appears twice among the handles (or among the soft targets).
    #[error("{role} vertex {vertex} is given twice")]
    RepeatedVertex {
        /// "handle" or "soft target".
        role: &'static str,
        /// The repeated vertex.
        vertex: VertexId,
    },
    /// A soft target on a handle vertex (a handle is already fixed).
    #[error("vertex {vertex} is both a handle and a soft target")]
    SoftTargetOnHandle {
        /// The vertex.
        vertex: VertexId,
    },
    /// A connected component has no handle and no soft target: its position is undetermined and the
    /// system would be singular.
    #[error("connected component {component} ({vertices} vertices, e.g. {vertex}) has no handle or soft target")]
    FreeComponent {
        /// Component number (as [`crate::mesh::topology::connected_components`]).
        component: usize,
        /// Its smallest vertex.
        vertex: VertexId,
        /// Its vertex count.
        vertices: usize,
    },
    /// A soft-target weight that is not finite and positive.
    #[error("soft target weight {weight} of vertex {vertex} must be finite and positive")]
    BadWeight {
        /// The vertex.
        vertex: VertexId,
        /// The weight given.
        weight: f64,
    },
    /// A list whose length does not match what the problem expects.
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// Which list.
        what: &'static str,
        /// Entries expected.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A target or initial position with a NaN or infinite coordinate.
    #[error("{what} {index} has a non-finite coordinate")]
    NonFinite {
        /// "handle target", "soft target" or "initial position".
        what: &'static str,
        /// Its position in its list.
        index: usize,
    },
    /// An option out of its range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The caller's [`crate::interrupt::Interrupt`] asked to stop; the positions hold the last
    /// iterate.
    #[error("interrupted after {iterations} iterations")]
    Interrupted {
        /// Iterations completed.
        iterations: usize,
    },
    /// The mesh itself is invalid.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The factorization failed.
    #[error(transparent)]
    Factorization(#[from] CholeskyError),
}
