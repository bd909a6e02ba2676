//! Polygon face lists (the input of mesh construction) and the triangulation rule.

use super::ids::{FaceId, VertexId};
use crate::math::Vec3;

/// A list of polygon faces stored flat: face `i` is `corners[offsets[i]..offsets[i + 1]]`.
///
/// Indices are 0-based vertex indices as given by the caller or the file; they are checked only when a
/// mesh is built from them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Polygons {
    corners: Vec<u32>,
    offsets: Vec<usize>,
}

impl Default for Polygons {
    fn default() -> Self {
        Self::new()
    }
}

impl Polygons {
    /// An empty list.
    pub fn new() -> Self {
        Self {
            corners: Vec::new(),
            offsets: vec![0],
        }
    }

    /// An empty list with room for `faces` faces of `corners` corners in all.
    pub fn with_capacity(faces: usize, corners: usize) -> Self {
        let mut offsets = Vec::with_capacity(faces + 1);
        offsets.push(0);
        Self {
            corners: Vec::with_capacity(corners),
            offsets,
        }
    }

    /// A list of triangles.
    pub fn from_triangles(triangles: &[[u32; 3]]) -> Self {
        let mut p = Self::with_capacity(triangles.len(), 3 * triangles.len());
        for t in triangles {
            p.push(t);
        }
        p
    }

    /// Appends one face.
    pub fn push(&mut self, face: &[u32]) {
        self.corners.extend_from_slice(face);
        self.offsets.push(self.corners.len());
    }

    /// Number of faces.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True when there is no face.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The corners of face `i`.
    pub fn face(&self, i: usize) -> &[u32] {
        &self.corners[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Iterates over the faces in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[u32]> + '_ {
        self.offsets.windows(2).map(|w| &self.corners[w[0]..w[1]])
    }

    /// Total number of corners.
    pub fn corner_count(&self) -> usize {
        self.corners.len()
    }

    /// Number of triangles the faces split into (`corners - 2` each).
    pub fn triangle_count(&self) -> usize {
        self.iter().map(|f| f.len().saturating_sub(2)).sum()
    }
}

/// Splits one polygon (at least 3 valid, distinct corners) into triangles, appending them to `out`
/// together with the polygon's id in `source`.
///
/// **The rule**, deterministic and documented once:
/// - a triangle is kept as it is;
/// - a quad `(0,1,2,3)` is split along its shorter diagonal: `(0,1,2),(0,2,3)` when `|p0 p2| <= |p1 p3|`
///   (ties go to the `0-2` diagonal, as a fan from corner 0), else `(0,1,3),(1,2,3)`;
/// - an n-gon is ear-clipped: repeatedly cut off the corner whose closing diagonal is shortest (ties to
///   the lowest remaining position).
///
/// Every triangle keeps the polygon's orientation.
pub fn triangulate_polygon(
    face: &[u32],
    face_id: FaceId,
    positions: &[Vec3],
    out: &mut Vec<[VertexId; 3]>,
    source: &mut Vec<FaceId>,
) {
    let v = |i: u32| VertexId(i);
    let p = |i: u32| positions[i as usize];
    match face.len() {
        3 => {
            out.push([v(face[0]), v(face[1]), v(face[2])]);
            source.push(face_id);
        }
        4 => {
            let d02 = (p(face[0]) - p(face[2])).norm_squared();
            let d13 = (p(face[1]) - p(face[3])).norm_squared();
            if d02 <= d13 {
                out.push([v(face[0]), v(face[1]), v(face[2])]);
                out.push([v(face[0]), v(face[2]), v(face[3])]);
            } else {
                out.push([v(face[0]), v(face[1]), v(face[3])]);
                out.push([v(face[1]), v(face[2]), v(face[3])]);
            }
            source.push(face_id);
            source.push(face_id);
        }
        _ => {
            let mut ring: Vec<u32> = face.to_vec();
            while ring.len() > 3 {
                let n = ring.len();
                let mut best = 0;
                let mut best_len = f64::INFINITY;
                for i in 0..n {
                    let prev = ring[(i + n - 1) % n];
                    let next = ring[(i + 1) % n];
                    let len = (p(prev) - p(next)).norm_squared();
                    if len < best_len {
                        best_len = len;
                        best = i;
                    }
                }
                let prev = ring[(best + n - 1) % n];
                let next = ring[(best + 1) % n];
                out.push([v(prev), v(ring[best]), v(next)]);
                source.push(face_id);
                ring.remove(best);
            }
            out.push([v(ring[0]), v(ring[1]), v(ring[2])]);
            source.push(face_id);
        }
    }
}
