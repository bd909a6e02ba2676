//! Hausdorff distance between two feature lines taken as curves (all the points of their segments),
//! not just their vertex sets.

use super::polyline::FeatureLine;
use crate::math::Vec3;

/// Distance from `p` to the segment `a`–`b` (a point when `a == b`).
pub(crate) fn point_segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Subdivision depth at which a piece of a segment is accepted whatever its bounds: 2^-60 of a
/// segment is far below `f64` resolution of its end points.
const MAX_DEPTH: u32 = 60;

impl FeatureLine {
    /// Symmetric Hausdorff distance between the two lines as curves: the larger of
    /// `sup_{x on self} dist(x, other)` and `sup_{y on other} dist(y, self)`, where `dist` is to the
    /// nearest point of any segment (the closing segment of a loop included). Caller's units.
    ///
    /// Computed by branch and bound on each segment: on a piece `[x0, x1]` of a segment the distance
    /// to the other curve lies between `max(d(x0), d(x1))` and `min_j max(d_j(x0), d_j(x1))` (the
    /// distance to one segment `j` is convex along a line). Pieces are halved until the upper bound
    /// is within `1e-12 ×` the diagonal of the two lines' bounding box of the best lower bound, so the
    /// result is exact to that tolerance (and exact when one segment is nearest along a whole
    /// segment, e.g. for an upsampled copy). Cost O(|self|·|other|) plus the refinement near the
    /// maximum. Returns 0 for two lines without points, infinity when only one has none.
    pub fn hausdorff(&self, other: &FeatureLine) -> f64 {
        let a: Vec<(Vec3, Vec3)> = segments_or_point(self);
        let b: Vec<(Vec3, Vec3)> = segments_or_point(other);
        match (a.is_empty(), b.is_empty()) {
            (true, true) => return 0.0,
            (true, false) | (false, true) => return f64::INFINITY,
            _ => {}
        }
        let tol = 1e-12 * bounding_diagonal(self.points.iter().chain(&other.points));
        directed(&a, &b, tol).max(directed(&b, &a, tol))
    }
}

/// The segments of `line`, or for a one-point line (not a valid line, but not worth a panic) one
/// zero-length segment.
fn segments_or_point(line: &FeatureLine) -> Vec<(Vec3, Vec3)> {
    match line.points.len() {
        0 => Vec::new(),
        1 => vec![(line.points[0], line.points[0])],
        _ => line.segments().collect(),
    }
}

fn bounding_diagonal<'a>(points: impl Iterator<Item = &'a Vec3>) -> f64 {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).norm()
}

/// `(d(x0), d(x1), min_j max(d_j(x0), d_j(x1)))` for the piece `x0`–`x1` against segments `b`.
fn piece_bounds(x0: &Vec3, x1: &Vec3, b: &[(Vec3, Vec3)]) -> (f64, f64, f64) {
    let (mut d0, mut d1, mut upper) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for (p, q) in b {
        let e0 = point_segment_distance(x0, p, q);
        let e1 = point_segment_distance(x1, p, q);
        d0 = d0.min(e0);
        d1 = d1.min(e1);
        upper = upper.min(e0.max(e1));
    }
    (d0, d1, upper)
}

/// `sup_{x on a} dist(x, b)` to within `tol` (see [`FeatureLine::hausdorff`]).
fn directed(a: &[(Vec3, Vec3)], b: &[(Vec3, Vec3)], tol: f64) -> f64 {
    let mut best = 0.0f64;
    // Pieces still to examine: (start, end, upper bound, depth).
    let mut stack = Vec::new();
    for (x0, x1) in a {
        let (d0, d1, upper) = piece_bounds(x0, x1, b);
        best = best.max(d0).max(d1);
        stack.push((*x0, *x1, upper, 0u32));
    }
    while let Some((x0, x1, upper, depth)) = stack.pop() {
        if upper <= best + tol || depth >= MAX_DEPTH {
            continue;
        }
        let mid = (x0 + x1) * 0.5;
        for (s, e) in [(x0, mid), (mid, x1)] {
            let (d0, d1, up) = piece_bounds(&s, &e, b);
            best = best.max(d0).max(d1);
            stack.push((s, e, up, depth + 1));
        }
    }
    best
}
