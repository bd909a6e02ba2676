//! Fresh line targets: seeded variations of a template's own feature lines, the way a user
//! reshapes a garment. Each line is widened (scaled about its centroid in the plane across `up`);
//! body lines (neck, waist, hem, armholes) are also lowered along `-up`; cuffs (wrists, ankles,
//! sleeve and leg ends) are moved along their limb, the axis of the cuff's own loop (its plane
//! normal, pointing away from the garment). A draw is kept only when every point of the line and
//! every segment midpoint lies at least [`VariationOptions::margin`] outside the body, so the
//! targets can be met without entering it.

use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::query::SurfaceQuery;
use crate::rng::SplitMix64;
use crate::template::Template;

use super::FitError;

/// The ranges of a variation. Distances in template units (decimetres for the bundled library).
#[derive(Clone, Debug)]
pub struct VariationOptions {
    /// The vertical direction.
    pub up: Vec3,
    /// Lines are widened by a factor drawn in `[1, 1 + max_widen]`.
    pub max_widen: f64,
    /// Body lines are lowered by a distance drawn in `[0, max_lower]`.
    pub max_lower: f64,
    /// Cuffs move along their limb by a distance drawn in this range (negative: toward the
    /// garment, shortening the sleeve or leg).
    pub cuff_shift: (f64, f64),
    /// Smallest signed distance to the body of a kept line's points and segment midpoints.
    pub margin: f64,
    /// Draws per line before giving up; later draws shrink the lowering and the shift toward 0.
    pub tries: usize,
}

impl Default for VariationOptions {
    fn default() -> Self {
        Self {
            up: Vec3::y(),
            max_widen: 0.35,
            max_lower: 0.9,
            cuff_shift: (-0.8, 0.4),
            margin: 0.05,
            tries: 200,
        }
    }
}

/// How one line of a variation was changed.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LineChange {
    /// The line.
    pub name: String,
    /// Widening factor.
    pub scale: f64,
    /// Distance lowered along `-up` (body lines; 0 for cuffs).
    pub lowered: f64,
    /// Distance moved along the limb (cuffs; 0 for body lines).
    pub along_limb: f64,
}

/// A set of target lines for one template.
#[derive(Clone, Debug)]
pub struct Variation {
    /// The target lines, one per template line, by name.
    pub targets: Vec<FeatureLine>,
    /// What was done to each.
    pub changes: Vec<LineChange>,
}

/// Whether a line of that name is a cuff (the end of a sleeve or a leg), moved along its limb.
pub fn is_cuff(name: &str) -> bool {
    ["wrist", "ankle", "short_sleeve", "thigh"]
        .iter()
        .any(|p| name.starts_with(p))
}

/// `line` scaled by `scale` about its centroid in the plane perpendicular to `up` (unit), then
/// moved by `shift`. The result has no vertex ids.
pub fn reshape_line(line: &FeatureLine, up: Vec3, scale: f64, shift: Vec3) -> FeatureLine {
    let c = line.centroid();
    let points = line
        .points
        .iter()
        .map(|p| {
            let d = p - c;
            let along = up * up.dot(&d);
            c + along + (d - along) * scale + shift
        })
        .collect();
    FeatureLine {
        name: line.name.clone(),
        points,
        closed: line.closed,
        vertices: None,
    }
}

/// The unit normal of a line's best plane (Newell's method for a loop), oriented away from
/// `outside_of`; `None` for a degenerate line.
fn limb_axis(line: &FeatureLine, outside_of: Vec3) -> Option<Vec3> {
    let c = line.centroid();
    let n = line.points.len();
    let mut normal = Vec3::zeros();
    for k in 0..n {
        let (a, b) = (line.points[k] - c, line.points[(k + 1) % n] - c);
        normal += a.cross(&b);
    }
    let normal = normal.try_normalize(1e-12)?;
    Some(if normal.dot(&(c - outside_of)) < 0.0 {
        -normal
    } else {
        normal
    })
}

/// The smallest signed distance to `body` of `line`'s points and segment midpoints.
///
/// # Errors
/// When the body cannot be queried.
pub fn line_clearance(line: &FeatureLine, body: &SurfaceQuery) -> Result<f64, FitError> {
    let mut probes = line.points.clone();
    probes.extend(line.segments().map(|(a, b)| 0.5 * (a + b)));
    Ok(body
        .signed_distances(&probes)?
        .iter()
        .map(|s| s.signed_distance)
        .fold(f64::INFINITY, f64::min))
}

/// A seeded variation of every feature line of `template`, each line outside `body` by the margin.
///
/// # Errors
/// When the body cannot be queried, or no draw of some line within `options.tries` stays outside
/// the body ([`FitError::BadOption`] naming `margin`).
pub fn line_variation(
    template: &Template,
    body: &SurfaceQuery,
    seed: u64,
    options: &VariationOptions,
) -> Result<Variation, FitError> {
    let up = options.up.try_normalize(1e-12).ok_or(FitError::BadOption {
        name: "up",
        value: options.up.norm(),
        why: "must be a non-zero direction",
    })?;
    let positions = template.mesh.positions.as_slice();
    let centre = positions.iter().sum::<Vec3>() / positions.len().max(1) as f64;
    let mut rng = SplitMix64::new(seed);
    let mut targets = Vec::new();
    let mut changes = Vec::new();
    for line in &template.lines {
        let cuff = is_cuff(&line.name);
        let axis = if cuff { limb_axis(line, centre) } else { None };
        let tries = options.tries.max(1);
        let mut kept = None;
        for k in 0..tries {
            // Later draws move the line less, so a line that only fits near where it was is found.
            let reach = 1.0 - k as f64 / tries as f64;
            let scale = 1.0 + options.max_widen * rng.unit();
            let (lowered, along_limb, shift) = match axis {
                Some(a) => {
                    let (lo, hi) = options.cuff_shift;
                    let t = reach * rng.range(lo, hi);
                    (0.0, t, a * t)
                }
                None => {
                    let d = reach * options.max_lower * rng.unit();
                    (d, 0.0, -d * up)
                }
            };
            let candidate = reshape_line(line, up, scale, shift);
            if line_clearance(&candidate, body)? >= options.margin {
                kept = Some((
                    candidate,
                    LineChange {
                        name: line.name.clone(),
                        scale,
                        lowered,
                        along_limb,
                    },
                ));
                break;
            }
        }
        let (target, change) = kept.ok_or(FitError::BadOption {
            name: "margin",
            value: options.margin,
            why: "no variation of a line stays this far outside the body",
        })?;
        targets.push(target);
        changes.push(change);
    }
    Ok(Variation { targets, changes })
}
