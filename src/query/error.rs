//! Errors of surface queries.

/// What is wrong with a surface query.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QueryError {
    /// A query point has a NaN or infinite coordinate.
    #[error("query point {index} is not finite: {point:?}")]
    NonFinitePoint {
        /// Position of the point in the list given (0 for single-point queries).
        index: usize,
        /// The point's coordinates.
        point: [f64; 3],
    },
    /// A ray was given a zero direction.
    #[error("a ray direction must not be zero")]
    ZeroDirection,
    /// A hinted query got a different number of hints than points.
    #[error("{hints} hints for {points} query points")]
    HintCount {
        /// Hints given.
        hints: usize,
        /// Points given.
        points: usize,
    },
    /// The mesh has no triangle, so there is no surface to query.
    #[error("the mesh has no triangle")]
    EmptyMesh,
    /// A refit was given a mesh of other counts than the query's.
    #[error("refit with {got_vertices} vertices and {got_faces} faces; the query has {vertices} and {faces}")]
    RefitMismatch {
        /// The query's vertices.
        vertices: usize,
        /// The query's faces.
        faces: usize,
        /// The mesh's vertices.
        got_vertices: usize,
        /// The mesh's faces.
        got_faces: usize,
    },
}
