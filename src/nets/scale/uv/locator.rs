//! Point location in a UV layout: which body face lies under a UV point, and where on it.
//!
//! The faces' UV triangles are bucketed once in a uniform grid over their bounding box. A query
//! returns the lowest-id face whose UV triangle contains the point (the rule of the raster's
//! pixels, so a pixel centre is located on the face of its pixel), and for a point that no triangle
//! contains (off the charts, between islands) the nearest point of the nearest triangle in UV, so
//! every query has an answer on the body.

use crate::mesh::FaceId;
use crate::nets::scale::UvLayout;

/// Buckets per side of the grid.
const BUCKETS: usize = 128;

/// A bucket grid over a layout's UV triangles (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct UvLocator {
    triangles: Vec<[[f64; 2]; 3]>,
    lo: [f64; 2],
    cell: [f64; 2],
    /// Faces of bucket `b` are `faces[starts[b]..starts[b + 1]]`, ascending.
    starts: Vec<u32>,
    faces: Vec<u32>,
}

/// Barycentric coordinates of `p` in the triangle `t`, or `None` when `p` is outside it or the
/// triangle has no area. Points on an edge are inside.
pub(super) fn barycentric(t: &[[f64; 2]; 3], p: [f64; 2]) -> Option<[f64; 3]> {
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    let area = cross(t[0], t[1], t[2]);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    // The sub-triangle opposite each corner, signed like the whole (UV islands may be mirrored).
    let l = [
        cross(p, t[1], t[2]) / area,
        cross(t[0], p, t[2]) / area,
        cross(t[0], t[1], p) / area,
    ];
    if l.iter().any(|&x| x < 0.0 || x.is_nan()) {
        return None;
    }
    let sum = l[0] + l[1] + l[2];
    Some(l.map(|x| (x / sum).min(1.0)))
}

/// The barycentric coordinates of the point of triangle `t` nearest to `p` in the plane, and the
/// squared distance to it (0 inside, as [`barycentric`] decides it). Degenerate triangles are
/// measured by their edges.
fn nearest_on_triangle(t: &[[f64; 2]; 3], p: [f64; 2]) -> ([f64; 3], f64) {
    if let Some(l) = barycentric(t, p) {
        return (l, 0.0);
    }
    let mut best = ([1.0, 0.0, 0.0], f64::INFINITY);
    for (i, j) in [(0, 1), (1, 2), (2, 0)] {
        let (a, b) = (t[i], t[j]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let s = if len2 > 0.0 {
            (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + s * d[0], a[1] + s * d[1]];
        let dist2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
        if dist2 < best.1 {
            let mut l = [0.0; 3];
            l[i] = 1.0 - s;
            l[j] = s;
            best = (l, dist2);
        }
    }
    best
}

impl UvLocator {
    /// Buckets the UV triangles of `layout`.
    pub fn new(layout: &UvLayout) -> Self {
        let triangles = layout.corner_uvs().to_vec();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for c in triangles.iter().flatten() {
            for a in 0..2 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        if !(lo[0].is_finite() && hi[0].is_finite() && lo[1].is_finite() && hi[1].is_finite()) {
            (lo, hi) = ([0.0; 2], [1.0; 2]); // no triangle: every query finds nothing
        }
        let cell = [0, 1].map(|a| ((hi[a] - lo[a]) / BUCKETS as f64).max(f64::MIN_POSITIVE));
        let mut located = Self {
            triangles,
            lo,
            cell,
            starts: Vec::new(),
            faces: Vec::new(),
        };
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); BUCKETS * BUCKETS];
        for (f, t) in located.triangles.iter().enumerate() {
            let b0 = t.iter().map(|c| located.bucket_of(*c));
            let (mut i0, mut j0, mut i1, mut j1) = (BUCKETS, BUCKETS, 0, 0);
            for (i, j) in b0 {
                (i0, j0, i1, j1) = (i0.min(i), j0.min(j), i1.max(i), j1.max(j));
            }
            for i in i0..=i1 {
                for j in j0..=j1 {
                    lists[i * BUCKETS + j].push(f as u32);
                }
            }
        }
        located.starts.push(0);
        for l in &lists {
            located.faces.extend_from_slice(l);
            // The layout's face count fits in u32 (UvLayout stores FaceId indices).
            located.starts.push(located.faces.len() as u32);
        }
        located
    }

    fn bucket_of(&self, p: [f64; 2]) -> (usize, usize) {
        let at = |a: usize| {
            let x = ((p[a] - self.lo[a]) / self.cell[a]).floor();
            // Saturating casts: NaN and negatives go to 0, beyond the end to the last bucket.
            (x.max(0.0) as usize).min(BUCKETS - 1)
        };
        (at(0), at(1))
    }

    fn bucket(&self, i: usize, j: usize) -> &[u32] {
        let b = i * BUCKETS + j;
        &self.faces[self.starts[b] as usize..self.starts[b + 1] as usize]
    }

    /// The body face under the UV point `p` and the point's barycentric coordinates on it (each in
    /// `[0, 1]`, summing to 1): the lowest-id face whose UV triangle contains `p`, else the face
    /// with the UV point nearest to `p` (lowest id among equals) and that nearest point. `None` only
    /// for a layout without faces or a non-finite `p`.
    pub fn locate(&self, p: [f64; 2]) -> Option<(FaceId, [f64; 3])> {
        if self.triangles.is_empty() || !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let (ci, cj) = self.bucket_of(p);
        // The buckets' own faces first: inside one of them is the common answer.
        if let Some(f) = self.bucket(ci, cj).iter().find_map(|&f| {
            let (l, d) = nearest_on_triangle(&self.triangles[f as usize], p);
            (d == 0.0).then_some((FaceId::from_idx(f as usize), l))
        }) {
            return Some(f);
        }
        // Rings of buckets around the query until no unvisited bucket can be nearer than the best.
        let mut best: Option<(u32, [f64; 3], f64)> = None;
        let ring_gap = self.cell[0].min(self.cell[1]);
        for ring in 0..BUCKETS {
            let (i0, i1) = (ci.saturating_sub(ring), (ci + ring).min(BUCKETS - 1));
            let (j0, j1) = (cj.saturating_sub(ring), (cj + ring).min(BUCKETS - 1));
            for i in i0..=i1 {
                for j in j0..=j1 {
                    let on_ring = i.abs_diff(ci) == ring || j.abs_diff(cj) == ring;
                    if !on_ring {
                        continue;
                    }
                    for &f in self.bucket(i, j) {
                        let (l, d) = nearest_on_triangle(&self.triangles[f as usize], p);
                        let better = match best {
                            None => true,
                            Some((bf, _, bd)) => d < bd || (d == bd && f < bf),
                        };
                        if better {
                            best = Some((f, l, d));
                        }
                    }
                }
            }
            // A bucket of the next ring is at least `ring` buckets away from the query's bucket.
            if let Some((_, _, d)) = best {
                if d.sqrt() <= ring as f64 * ring_gap {
                    break;
                }
            }
        }
        best.map(|(f, l, _)| (FaceId::from_idx(f as usize), l))
    }
}
