//! The one error type of mesh construction and validation.

use super::ids::{FaceId, VertexId};

/// What is wrong with a mesh. Faces are named by their index in the *input* polygon list (before
/// triangulation), vertices by their input index, so a message points at the offending element of
/// the caller's data or file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The mesh has no vertices or no faces.
    #[error("empty mesh: {vertices} vertices, {faces} faces")]
    Empty {
        /// Number of vertices given.
        vertices: usize,
        /// Number of faces given.
        faces: usize,
    },
    /// More elements than the 32-bit ids can address.
    #[error("mesh too large: {count} {what} (at most {max})")]
    TooLarge {
        /// Which element overflowed.
        what: &'static str,
        /// How many were given.
        count: usize,
        /// The largest supported count.
        max: usize,
    },
    /// A face has fewer than three corners.
    #[error("face {face} has {corners} corners, at least 3 are needed")]
    TooFewCorners {
        /// The face.
        face: FaceId,
        /// Its number of corners.
        corners: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} corner {corner} refers to {}, but there are only {vertex_count} vertices", vertex_index_text(*.index, *.one_based))]
    IndexOutOfRange {
        /// The face.
        face: FaceId,
        /// Corner position within the face.
        corner: usize,
        /// The offending index (0-based).
        index: i64,
        /// Number of vertices.
        vertex_count: usize,
        /// Whether the message counts vertices from 1, as the file it came from does (OBJ).
        one_based: bool,
    },
    /// A face uses the same vertex at two corners.
    #[error("face {face} repeats vertex {vertex}")]
    RepeatedVertex {
        /// The face.
        face: FaceId,
        /// The vertex that appears twice.
        vertex: VertexId,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {value} on axis {axis}")]
    NonFiniteCoordinate {
        /// The vertex.
        vertex: VertexId,
        /// 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// The value found.
        value: f64,
    },
    /// More than two faces share an edge.
    #[error("non-manifold edge {a}-{b}: shared by {count} faces, e.g. {first} and {second}")]
    NonManifoldEdge {
        /// One end of the edge.
        a: VertexId,
        /// The other end.
        b: VertexId,
        /// Number of faces on the edge.
        count: usize,
        /// A face on the edge.
        first: FaceId,
        /// Another face on the edge.
        second: FaceId,
    },
    /// Two neighbouring faces traverse their shared edge in the same direction.
    #[error("faces {first} and {second} are inconsistently oriented: both traverse edge {a}->{b}")]
    InconsistentOrientation {
        /// Tail of the doubly used directed edge.
        a: VertexId,
        /// Head of the doubly used directed edge.
        b: VertexId,
        /// One face.
        first: FaceId,
        /// The other face.
        second: FaceId,
    },
    /// The faces around a vertex form more than one fan (a bow-tie).
    #[error("non-manifold vertex {vertex}: its faces form {fans} separate fans")]
    NonManifoldVertex {
        /// The vertex.
        vertex: VertexId,
        /// Number of separate fans of faces around it.
        fans: usize,
    },
    /// A face has (numerically) zero area: twice its area is below `1e-12` times its longest edge squared.
    #[error(
        "face {face} has zero area (double area {double_area:e}, longest edge {longest_edge:e})"
    )]
    ZeroAreaFace {
        /// The face.
        face: FaceId,
        /// Twice the area of the (triangulated) face.
        double_area: f64,
        /// Its longest edge length.
        longest_edge: f64,
    },
    /// A face so large that its area (or the sums of areas in masses) would overflow `f64`: twice
    /// its area exceeds `2^990`.
    #[error("face {face} is too large for f64 geometry: its edges span {span:e}, so its area overflows; scale the mesh down")]
    GeometryOverflow {
        /// The face.
        face: FaceId,
        /// The largest coordinate difference between its corners.
        span: f64,
    },
    /// A face so small that its area would underflow `f64` (twice its area below `2^-990`),
    /// although it is not degenerate relative to its own size.
    #[error("face {face} is too small for f64 geometry: its edges span {span:e}, so its area underflows; scale the mesh up")]
    GeometryUnderflow {
        /// The face.
        face: FaceId,
        /// The largest coordinate difference between its corners.
        span: f64,
    },
    /// A vertex that no face uses.
    #[error("vertex {vertex} is not used by any face")]
    UnreferencedVertex {
        /// The vertex.
        vertex: VertexId,
    },
    /// A surface to sample has no area (zero, or not finite).
    #[error("cannot sample a surface of total area {total}")]
    NoArea {
        /// The total area.
        total: f64,
    },
    /// Per-vertex data whose length does not match the vertex count.
    #[error("{what} has {got} entries, the mesh has {expected} vertices")]
    LengthMismatch {
        /// Which data.
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
}

impl MeshError {
    /// The input face this error is about, if any (used to point at a file line).
    pub fn face(&self) -> Option<FaceId> {
        match self {
            MeshError::TooFewCorners { face, .. }
            | MeshError::IndexOutOfRange { face, .. }
            | MeshError::RepeatedVertex { face, .. }
            | MeshError::ZeroAreaFace { face, .. }
            | MeshError::GeometryOverflow { face, .. }
            | MeshError::GeometryUnderflow { face, .. } => Some(*face),
            MeshError::NonManifoldEdge { second, .. }
            | MeshError::InconsistentOrientation { second, .. } => Some(*second),
            _ => None,
        }
    }

    /// The input vertex this error is about, if it is about a vertex alone.
    pub fn vertex(&self) -> Option<VertexId> {
        match self {
            MeshError::NonFiniteCoordinate { vertex, .. }
            | MeshError::UnreferencedVertex { vertex }
            | MeshError::NonManifoldVertex { vertex, .. } => Some(*vertex),
            _ => None,
        }
    }

    /// Renames every vertex id in the error with `f` (e.g. back to input ids after compaction).
    pub fn map_vertices(&mut self, f: impl Fn(VertexId) -> VertexId) {
        match self {
            MeshError::RepeatedVertex { vertex, .. }
            | MeshError::NonFiniteCoordinate { vertex, .. }
            | MeshError::NonManifoldVertex { vertex, .. }
            | MeshError::UnreferencedVertex { vertex } => *vertex = f(*vertex),
            MeshError::NonManifoldEdge { a, b, .. }
            | MeshError::InconsistentOrientation { a, b, .. } => {
                *a = f(*a);
                *b = f(*b);
            }
            _ => {}
        }
    }

    /// A short stable name of the variant, for JSON reports and tests.
    pub fn kind(&self) -> &'static str {
        match self {
            MeshError::Empty { .. } => "empty",
            MeshError::TooLarge { .. } => "too_large",
            MeshError::TooFewCorners { .. } => "too_few_corners",
            MeshError::IndexOutOfRange { .. } => "index_out_of_range",
            MeshError::RepeatedVertex { .. } => "repeated_vertex",
            MeshError::NonFiniteCoordinate { .. } => "non_finite_coordinate",
            MeshError::NonManifoldEdge { .. } => "non_manifold_edge",
            MeshError::InconsistentOrientation { .. } => "inconsistent_orientation",
            MeshError::NonManifoldVertex { .. } => "non_manifold_vertex",
            MeshError::ZeroAreaFace { .. } => "zero_area_face",
            MeshError::GeometryOverflow { .. } => "geometry_overflow",
            MeshError::GeometryUnderflow { .. } => "geometry_underflow",
            MeshError::UnreferencedVertex { .. } => "unreferenced_vertex",
            MeshError::NoArea { .. } => "no_area",
            MeshError::LengthMismatch { .. } => "length_mismatch",
        }
    }
}

/// A vertex index as a message shows it: 0-based, or as a file that counts from 1 writes it.
fn vertex_index_text(index: i64, one_based: bool) -> String {
    match (one_based, index) {
        (false, i) => format!("vertex index {i}"),
        (true, i) if i >= 0 => format!("vertex {} (counting from 1, as the file does)", i + 1),
        (true, i) => format!(
            "a vertex {} before the first (a relative index reaching too far back)",
            -i
        ),
    }
}
