//! The penetration guarantee of a fit: which target lines lie inside the body, how deep the fitted
//! garment is inside it, and the active set of vertices that the final rounds of a fit hold on the
//! clearance surface.
//!
//! The one-sided penetration term of [`super::Terms`] is a penalty: a finite weight lets a vertex
//! sink where ARAP pushes hard enough (a shortened sleeve bulging into the arm). After the fit has
//! converged, every vertex deeper than the body's surface is *projected* along the signed
//! distance's gradient onto the clearance surface (`s = δ`) and held there as a hard constraint
//! while the whole energy is minimised again, so its neighbours follow it out the way ARAP bends
//! cloth. Vertices pushed in by that re-solve join the set in the next round; the set only grows,
//! so the rounds end. A vertex still deeper than the tolerance after the last round is projected
//! without a re-solve, so the stated bound always holds.

use crate::math::Vec3;
use crate::query::SurfaceQuery;

use super::FitError;

/// Depth inside the body (`max(0, -s)`) of the target points of each line, by name; only lines
/// with some point inside are listed. `handles` are the fit's per-vertex targets, line after line,
/// with `counts[k]` of them for `names[k]`.
///
/// # Errors
/// When the body cannot be queried.
pub fn lines_inside(
    body: &SurfaceQuery,
    names: &[String],
    counts: &[usize],
    handles: &[(usize, Vec3)],
) -> Result<Vec<(String, f64)>, FitError> {
    let points: Vec<Vec3> = handles.iter().map(|&(_, t)| t).collect();
    let s = body.signed_distances(&points)?;
    let mut out = Vec::new();
    let mut offset = 0;
    for (name, &n) in names.iter().zip(counts) {
        let depth = s[offset..offset + n]
            .iter()
            .map(|s| -s.signed_distance)
            .fold(0.0, f64::max);
        offset += n;
        if depth > 0.0 {
            out.push((name.clone(), depth));
        }
    }
    Ok(out)
}

/// How deep a configuration is inside the body.
#[derive(Clone, Debug)]
pub struct Depths {
    /// Per vertex, the signed distance to the body (negative inside).
    pub signed: Vec<f64>,
    /// Per vertex, the outward unit gradient of the signed distance.
    pub normal: Vec<Vec3>,
}

impl Depths {
    /// Exact signed distances of every point of `x`.
    ///
    /// # Errors
    /// When the body cannot be queried.
    pub fn of(body: &SurfaceQuery, x: &[Vec3]) -> Result<Self, FitError> {
        let s = body.signed_distances(x)?;
        Ok(Self {
            signed: s.iter().map(|s| s.signed_distance).collect(),
            normal: s.iter().map(|s| s.normal).collect(),
        })
    }

    /// The deepest vertex's depth inside the body (0 when none is inside), over the vertices not
    /// in `exempt`.
    pub fn max_depth(&self, exempt: &[bool]) -> f64 {
        self.signed
            .iter()
            .zip(exempt)
            .filter(|(_, &e)| !e)
            .map(|(s, _)| -s)
            .fold(0.0, f64::max)
    }

    /// Vertices not in `exempt` with a signed distance below `below`.
    pub fn deeper_than(&self, below: f64, exempt: &[bool]) -> Vec<usize> {
        (0..self.signed.len())
            .filter(|&i| !exempt[i] && self.signed[i] < below)
            .collect()
    }

    /// Where vertex `i` at `x` lands when moved along the gradient onto the surface `s = level`.
    pub fn projected(&self, i: usize, x: Vec3, level: f64) -> Vec3 {
        x + (level - self.signed[i]) * self.normal[i]
    }
}

/// Projects every vertex of `x` deeper than `tolerance` (not in `exempt`) onto `s = level`, up to
/// `rounds` times (a projection along the gradient lands on the level set up to the surface's
/// curvature); returns the vertices moved.
///
/// # Errors
/// When the body cannot be queried.
pub fn project_out(
    body: &SurfaceQuery,
    x: &mut [Vec3],
    exempt: &[bool],
    tolerance: f64,
    level: f64,
    rounds: usize,
) -> Result<Vec<usize>, FitError> {
    let mut moved = Vec::new();
    for _ in 0..rounds {
        let depths = Depths::of(body, x)?;
        let deep = depths.deeper_than(-tolerance, exempt);
        if deep.is_empty() {
            break;
        }
        for &i in &deep {
            x[i] = depths.projected(i, x[i], level);
        }
        moved.extend(deep);
    }
    moved.sort_unstable();
    moved.dedup();
    Ok(moved)
}
