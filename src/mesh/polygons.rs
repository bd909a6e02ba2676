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
///   the lowest remaining position), then the last three corners from the lowest remaining one.
///
/// Every triangle keeps the polygon's orientation. O(n log n) for an n-gon (a heap of the closing
/// diagonals over a linked ring), so a polygon of a million corners splits in a fraction of a second.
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
        _ => clip_shortest_diagonals(face, face_id, positions, out, source),
    }
}

/// The n-gon rule of [`triangulate_polygon`]: the corners on a doubly linked ring, their closing
/// diagonals' squared lengths in a min-heap (lazy deletion by version), so each cut costs
/// O(log n). Ties go to the lowest corner index, which is the lowest remaining ring position
/// since cutting keeps the ring's order.
fn clip_shortest_diagonals(
    face: &[u32],
    face_id: FaceId,
    positions: &[Vec3],
    out: &mut Vec<[VertexId; 3]>,
    source: &mut Vec<FaceId>,
) {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = face.len();
    let p = |k: usize| positions[face[k] as usize];
    let mut prev: Vec<usize> = (0..n).map(|i| (i + n - 1) % n).collect();
    let mut next: Vec<usize> = (0..n).map(|i| (i + 1) % n).collect();
    let mut version = vec![0u32; n];
    let mut alive = vec![true; n];
    // Non-negative lengths order as their bits; NaN counts as infinite (never preferred).
    let key = |a: usize, b: usize| {
        let len = (p(a) - p(b)).norm_squared();
        if len.is_nan() {
            f64::INFINITY.to_bits()
        } else {
            len.to_bits()
        }
    };
    let mut heap: BinaryHeap<Reverse<(u64, usize, u32)>> = (0..n)
        .map(|i| Reverse((key(prev[i], next[i]), i, 0)))
        .collect();
    let mut remaining = n;
    while remaining > 3 {
        let Some(Reverse((_, i, ver))) = heap.pop() else {
            break;
        };
        if !alive[i] || ver != version[i] {
            continue;
        }
        let (a, b) = (prev[i], next[i]);
        out.push([VertexId(face[a]), VertexId(face[i]), VertexId(face[b])]);
        source.push(face_id);
        alive[i] = false;
        next[a] = b;
        prev[b] = a;
        remaining -= 1;
        for j in [a, b] {
            version[j] += 1;
            heap.push(Reverse((key(prev[j], next[j]), j, version[j])));
        }
    }
    let first = alive.iter().position(|&x| x).unwrap_or(0);
    let (second, third) = (next[first], next[next[first]]);
    out.push([
        VertexId(face[first]),
        VertexId(face[second]),
        VertexId(face[third]),
    ]);
    source.push(face_id);
}
