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
/// diagonals' squared lengths in an indexed min-heap ordered by `(length, corner)`, so each cut
/// costs O(log n) and the heap never holds more than the remaining corners (16 bytes per corner in
/// all: a million-corner polygon's working set stays in cache). Ties go to the lowest corner
/// index, which is the lowest remaining ring position since cutting keeps the ring's order.
fn clip_shortest_diagonals(
    face: &[u32],
    face_id: FaceId,
    positions: &[Vec3],
    out: &mut Vec<[VertexId; 3]>,
    source: &mut Vec<FaceId>,
) {
    let n = face.len();
    let p = |k: u32| positions[face[k as usize] as usize];
    let mut prev: Vec<u32> = (0..n).map(|i| ((i + n - 1) % n) as u32).collect();
    let mut next: Vec<u32> = (0..n).map(|i| ((i + 1) % n) as u32).collect();
    // Non-negative lengths order as their bits; NaN counts as infinite (never preferred).
    let key = |a: u32, b: u32| {
        let len = (p(a) - p(b)).norm_squared();
        if len.is_nan() {
            f64::INFINITY.to_bits()
        } else {
            len.to_bits()
        }
    };
    let mut heap = CornerHeap::new((0..n).map(|i| key(prev[i], next[i])).collect());
    let mut remaining = n;
    while remaining > 3 {
        let Some(i) = heap.pop() else {
            break;
        };
        let (a, b) = (prev[i as usize], next[i as usize]);
        out.push([
            VertexId(face[a as usize]),
            VertexId(face[i as usize]),
            VertexId(face[b as usize]),
        ]);
        source.push(face_id);
        next[a as usize] = b;
        prev[b as usize] = a;
        remaining -= 1;
        for j in [a, b] {
            heap.update(j, key(prev[j as usize], next[j as usize]));
        }
    }
    let first = heap.lowest_corner().unwrap_or(0);
    let (second, third) = (next[first as usize], next[next[first as usize] as usize]);
    out.push([
        VertexId(face[first as usize]),
        VertexId(face[second as usize]),
        VertexId(face[third as usize]),
    ]);
    source.push(face_id);
}

/// A 4-ary min-heap of corners ordered by `(key, corner)`, the keys stored in the heap's entries
/// (a node's four children share a cache line) and each corner's heap position kept so that its key
/// can change in place.
struct CornerHeap {
    /// `(key, corner)` in heap order.
    heap: Vec<(u64, u32)>,
    /// Each corner's position in `heap` (`u32::MAX` once popped).
    pos: Vec<u32>,
}

impl CornerHeap {
    const ARITY: usize = 4;

    /// All corners `0..keys.len()` with their keys, heapified in O(n).
    fn new(keys: Vec<u64>) -> Self {
        let n = keys.len();
        let mut h = Self {
            heap: keys.into_iter().zip(0u32..).collect(),
            pos: (0..n as u32).collect(),
        };
        for k in (0..n.div_ceil(Self::ARITY)).rev() {
            h.down(k);
        }
        h
    }

    fn place(&mut self, k: usize, entry: (u64, u32)) {
        self.heap[k] = entry;
        self.pos[entry.1 as usize] = k as u32;
    }

    fn up(&mut self, mut k: usize) {
        let entry = self.heap[k];
        while k > 0 {
            let parent = (k - 1) / Self::ARITY;
            if entry >= self.heap[parent] {
                break;
            }
            self.place(k, self.heap[parent]);
            k = parent;
        }
        self.place(k, entry);
    }

    fn down(&mut self, mut k: usize) {
        let n = self.heap.len();
        let entry = self.heap[k];
        loop {
            let first = Self::ARITY * k + 1;
            if first >= n {
                break;
            }
            let last = (first + Self::ARITY).min(n);
            let mut best = first;
            for c in first + 1..last {
                if self.heap[c] < self.heap[best] {
                    best = c;
                }
            }
            if self.heap[best] >= entry {
                break;
            }
            self.place(k, self.heap[best]);
            k = best;
        }
        self.place(k, entry);
    }

    /// The lowest-numbered corner still in the heap. O(size).
    fn lowest_corner(&self) -> Option<u32> {
        self.heap.iter().map(|e| e.1).min()
    }

    /// Removes and returns the smallest corner.
    fn pop(&mut self) -> Option<u32> {
        let top = self.heap.first()?.1;
        let last = self.heap.pop()?;
        self.pos[top as usize] = u32::MAX;
        if !self.heap.is_empty() {
            self.heap[0] = last;
            self.down(0);
        }
        Some(top)
    }

    /// Gives corner `c` (still in the heap) the key `key`.
    fn update(&mut self, c: u32, key: u64) {
        let k = self.pos[c as usize] as usize;
        let old = self.heap[k];
        self.heap[k].0 = key;
        if (key, c) < old {
            self.up(k);
        } else {
            self.down(k);
        }
    }
}
