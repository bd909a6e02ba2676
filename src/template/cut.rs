//! Snapping a feature-line plane to the closest closed edge loop of a quad mesh.

use std::collections::BTreeSet;
use std::f64::consts::TAU;

use super::quads::QuadMesh;
use super::TemplateError;
use crate::math::Vec3;

/// Where a line should be: a point on the limb's (or torso's) axis and the axis direction.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    /// A point inside the limb.
    pub point: Vec3,
    /// The unit axis direction.
    pub axis: Vec3,
}

/// Finds the closed edge loop that winds once around the axis line and lies closest (mean absolute
/// distance) to the plane through `placement.point` perpendicular to the axis.
///
/// Candidate loops are traced from every ring-direction quad edge (at most 60 degrees off the
/// plane) whose midpoint is within one local edge length of the plane and within `4 r` of the
/// point, `r` being the distance from the point to the nearest vertex; a loop must stay within
/// `6 r` of the point. The loop is returned as a vertex cycle winding positively about the axis,
/// starting at its smallest vertex index. O(V + candidates x loop length).
///
/// # Errors
///
/// [`TemplateError::NoLoop`] (naming the line `name`) when the axis has zero length, the point
/// lies on a vertex or the mesh is empty, or no candidate loop qualifies.
pub fn find_loop(
    mesh: &QuadMesh,
    placement: Placement,
    name: &str,
) -> Result<Vec<u32>, TemplateError> {
    let Placement { point: p, axis } = placement;
    let axis = axis
        .try_normalize(1e-12)
        .ok_or_else(|| TemplateError::NoLoop {
            line: name.to_string(),
            detail: "the axis has zero length".into(),
        })?;
    let r = mesh
        .positions
        .iter()
        .map(|x| (x - p).norm())
        .fold(f64::INFINITY, f64::min);
    if !(r.is_finite() && r > 0.0) {
        return Err(TemplateError::NoLoop {
            line: name.to_string(),
            detail: "the landmark lies on a vertex or the surface is empty".into(),
        });
    }
    let (e1, e2) = plane_basis(axis);
    let mut seen = BTreeSet::new();
    let mut best: Option<(f64, Vec<u32>)> = None;
    let mut traced = 0usize;
    for a in 0..mesh.n_vertices() as u32 {
        let pa = mesh.positions[a as usize];
        if (pa - p).norm() > 4.0 * r {
            continue;
        }
        for &b in mesh.neighbours(a) {
            if b < a {
                continue;
            }
            let pb = mesh.positions[b as usize];
            let e = pb - pa;
            let len = e.norm();
            if axis.dot(&e).abs() > 0.5 * len {
                continue;
            }
            if axis.dot(&((pa + pb) * 0.5 - p)).abs() > local_length(mesh, a, b) {
                continue;
            }
            let Some(cycle) = mesh.edge_loop(a, b, 4 * mesh.n_vertices()) else {
                continue;
            };
            traced += 1;
            let key: Vec<u32> = {
                let mut k = cycle.clone();
                k.sort_unstable();
                k
            };
            if !seen.insert(key) {
                continue;
            }
            let pts: Vec<Vec3> = cycle.iter().map(|&v| mesh.positions[v as usize]).collect();
            if pts.iter().any(|x| (x - p).norm() > 6.0 * r) {
                continue;
            }
            let winding = winding_about(&pts, p, e1, e2);
            if winding.abs() != 1 {
                continue;
            }
            let score =
                pts.iter().map(|x| axis.dot(&(x - p)).abs()).sum::<f64>() / pts.len() as f64;
            if best.as_ref().is_none_or(|(s, _)| score < *s) {
                let mut c = cycle;
                if winding < 0 {
                    c.reverse();
                }
                best = Some((score, canonical_start(c)));
            }
        }
    }
    best.map(|(_, c)| c).ok_or_else(|| TemplateError::NoLoop {
        line: name.to_string(),
        detail: format!(
            "{traced} closed loops traced near the point, none winds once around the axis within {:.3} of it",
            6.0 * r
        ),
    })
}

/// Mean length of the quad edges at `a` and `b`.
fn local_length(mesh: &QuadMesh, a: u32, b: u32) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for &v in &[a, b] {
        for &w in mesh.neighbours(v) {
            sum += (mesh.positions[v as usize] - mesh.positions[w as usize]).norm();
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// An orthonormal basis of the plane perpendicular to unit `axis`, with `e1 x e2 = axis`.
pub fn plane_basis(axis: Vec3) -> (Vec3, Vec3) {
    let helper = if axis.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = (helper - axis * axis.dot(&helper)).normalize();
    let e2 = axis.cross(&e1);
    (e1, e2)
}

/// How many times the closed polyline winds around the line through `c` along `e1 x e2`.
pub fn winding_about(points: &[Vec3], c: Vec3, e1: Vec3, e2: Vec3) -> i64 {
    let angle = |x: &Vec3| {
        let d = x - c;
        d.dot(&e2).atan2(d.dot(&e1))
    };
    let mut total = 0.0;
    for k in 0..points.len() {
        let a = angle(&points[k]);
        let b = angle(&points[(k + 1) % points.len()]);
        let mut d = b - a;
        while d > std::f64::consts::PI {
            d -= TAU;
        }
        while d < -std::f64::consts::PI {
            d += TAU;
        }
        total += d;
    }
    (total / TAU).round() as i64
}

/// Rotates a cycle to start at its smallest element.
pub fn canonical_start(mut cycle: Vec<u32>) -> Vec<u32> {
    if let Some(k) = cycle
        .iter()
        .enumerate()
        .min_by_key(|(_, &v)| v)
        .map(|(k, _)| k)
    {
        cycle.rotate_left(k);
    }
    cycle
}
