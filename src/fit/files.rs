//! Target lines as JSON, and the outputs of a fit.
//!
//! Target-line files hold `{"lines": [{"name": ..., "points": [[x, y, z], ...], "closed": true}]}`
//! (any point count per line, at least 3 for a closed line; `vertices` optional and ignored).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FitError, FitReport, TargetBounds};
use crate::io::atomic::Transaction;
use crate::io::FileError;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::geometry::{bounding_box, Aabb};
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::template::{stage_json, write_json, Template};

/// The target-line file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetLines {
    /// The lines.
    pub lines: Vec<FeatureLine>,
}

/// Reads target lines; every line is validated (point counts, finite coordinates).
///
/// # Errors
///
/// [`FitError::File`] with [`FileError::Io`] when the file cannot be read, with
/// [`FileError::Parse`] when it is not a target-line file or a line fails validation, and with
/// [`FileError::Invalid`] for a line name longer than [`MAX_LINE_NAME`].
pub fn read_target_lines(path: &Path) -> Result<Vec<FeatureLine>, FitError> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let file: TargetLines =
        serde_json::from_str(&text).map_err(|e| FileError::parse(path, e.line(), e.to_string()))?;
    drop(text);
    if let Some((k, line)) = file
        .lines
        .iter()
        .enumerate()
        .find(|(_, l)| l.name.len() > MAX_LINE_NAME)
    {
        let cut = crate::names::shortened(&line.name);
        return Err(FileError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "line {k} is named {cut:?} ({} bytes), more than {MAX_LINE_NAME}",
                line.name.len()
            ),
        }
        .into());
    }
    Ok(file.lines.into_iter().map(cap_target_line).collect())
}

/// The longest line name a target-line file may hold, bytes (a longer one is refused, shown cut
/// to 60 characters).
pub const MAX_LINE_NAME: usize = 256;

/// The most points a target line keeps as it is read ([`read_target_lines`]): a longer one is
/// resampled to this many, evenly along its arc length (a template line has far fewer vertices,
/// so the fit loses nothing), and memory stays a small multiple of the file.
pub const MAX_TARGET_LINE_POINTS: usize = 4096;

/// `line` resampled to [`MAX_TARGET_LINE_POINTS`] when it has more; as it is otherwise, and when
/// it cannot be resampled (a non-finite point, no length: the validation names those).
fn cap_target_line(line: FeatureLine) -> FeatureLine {
    if line.n_points() <= MAX_TARGET_LINE_POINTS {
        return line;
    }
    match line.resample(MAX_TARGET_LINE_POINTS) {
        Ok(l) => l,
        Err(_) => line,
    }
}

/// How far a target point may lie from the template's bounding box, in box diagonals, before it
/// is refused as an outlier ([`check_target_distance`]).
pub const MAX_TARGET_DISTANCE: f64 = 100.0;

/// Checks that every point of `targets` lies within [`MAX_TARGET_DISTANCE`] bounding-box
/// diagonals of `template`'s box: a point far beyond the template's scale (a typo, a stray `1e308`,
/// other units) would otherwise be absorbed by the fit without a word. [`super::fit`] runs it.
///
/// # Errors
///
/// [`FitError::TargetOutlier`] naming the line, the point's index and position and its distance.
pub fn check_target_distance(targets: &[FeatureLine], template: &Aabb) -> Result<(), FitError> {
    let diagonal = template.diagonal();
    let limit = MAX_TARGET_DISTANCE * diagonal;
    for line in targets {
        for (k, p) in line.points.iter().enumerate() {
            // Non-finite points are the line validation's to name.
            let d = (p - p.sup(&template.min).inf(&template.max)).norm();
            if p.iter().all(|c| c.is_finite()) && d > limit {
                return Err(FitError::TargetOutlier {
                    line: line.name.clone(),
                    point: k,
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    distance: d,
                    diagonal,
                    limit: MAX_TARGET_DISTANCE,
                });
            }
        }
    }
    Ok(())
}

/// How much larger or smaller the target lines' bounding box (its diagonal) may be than the
/// bounding box of the template's lines of the same names before the targets are refused as being
/// in other units ([`check_target_frame`]). Legit targets lie within 0.98 and 1.40 times their
/// template lines' size (measured: `darts demo`, whose widened skirt hem is the largest;
/// `darts eval-fit` seeds 1 to 3; `darts reconstruct` of the bundled image as every category; the
/// fits of `tests/fit.rs` and `tests/fit_guarantees.rs`); other units are 10 (centimetres), 100
/// (millimetres) or 0.1 (metres) times it. 3 is about the geometric middle of 1 and 10.
pub const MAX_TARGET_SCALE: f64 = 3.0;

/// How far the centre of the target lines' bounding box may lie from the centre of the template's
/// lines of the same names, in template bounding-box diagonals, before the targets are refused as
/// being in another frame ([`check_target_frame`]): a fit follows a rigid motion of its targets,
/// but lines several template sizes away are in another origin or up axis.
pub const MAX_TARGET_OFFSET: f64 = 3.0;

/// The units [`likely_units`] names when the ratio is near no usual unit.
const OTHER_UNITS: &str = "other units?";

/// The likely units of target lines `ratio` times the size of a template in decimetres.
fn likely_units(ratio: f64) -> &'static str {
    match ratio {
        r if (30.0..=300.0).contains(&r) => "millimetres (the template is in decimetres)?",
        r if (3.0..30.0).contains(&r) => "centimetres (the template is in decimetres)?",
        r if (0.03..=0.3).contains(&r) => "metres (the template is in decimetres)?",
        _ => OTHER_UNITS,
    }
}

/// The bounding box of `points` without the 2% most extreme coordinates each way on each axis, so
/// a single stray point (which [`check_target_distance`] names) does not set it; `None` when empty.
fn robust_box(points: &[Vec3]) -> Option<Aabb> {
    let n = points.len();
    if n == 0 {
        return None;
    }
    let k = n / 50;
    let (mut min, mut max) = (Vec3::zeros(), Vec3::zeros());
    for axis in 0..3 {
        let mut c: Vec<f64> = points.iter().map(|p| p[axis]).collect();
        c.sort_by(f64::total_cmp);
        min[axis] = c[k];
        max[axis] = c[n - 1 - k];
    }
    Some(Aabb { min, max })
}

/// The checks of target lines against `template` that [`super::fit`] runs, in their order:
/// [`check_target_frame`] when it names likely units (millimetres, centimetres, metres), else
/// [`check_target_distance`] (a stray point), then [`check_target_frame`].
///
/// # Errors
///
/// [`FitError::TargetUnits`], [`FitError::TargetOutlier`] or [`FitError::TargetFrame`].
pub fn check_targets(targets: &[FeatureLine], template: &Template) -> Result<(), FitError> {
    let frame = check_target_frame(targets, template);
    if let Err(FitError::TargetUnits { units, .. }) = &frame {
        if *units != OTHER_UNITS {
            return frame;
        }
    }
    check_target_distance(targets, &bounding_box(&template.mesh))?;
    frame
}

/// Checks that `targets` are in `template`'s units and frame: the bounding box of their points
/// (but the 2% most extreme coordinates each way) has a diagonal within a factor
/// [`MAX_TARGET_SCALE`] of that of the template's lines of the same names (the whole template's
/// when those are degenerate), and its centre lies within [`MAX_TARGET_OFFSET`] template
/// diagonals of theirs. Targets in millimetres would otherwise fit with "line error 0.00 mm" into
/// a giant funnel, targets in metres collapse the garment. Malformed lines and lines naming no
/// line of the template are left to [`super::line_handles`]. [`super::fit`] runs it through
/// [`check_targets`].
///
/// # Errors
///
/// [`FitError::TargetUnits`] when the sizes differ by more than the factor,
/// [`FitError::TargetFrame`] when the centres are too far apart; both give both bounding boxes.
pub fn check_target_frame(targets: &[FeatureLine], template: &Template) -> Result<(), FitError> {
    let finite = |points: &[Vec3]| -> Vec<Vec3> {
        points
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .copied()
            .collect()
    };
    let (mut target_points, mut template_points) = (Vec::new(), Vec::new());
    // Malformed lines (too few points, non-finite) are the line validation's to name.
    for line in targets.iter().filter(|l| l.validate().is_ok()) {
        if let Some(own) = template.line(&line.name) {
            target_points.extend(finite(&line.points));
            template_points.extend(finite(&own.points));
        }
    }
    let (Some(target), Some(lines)) = (robust_box(&target_points), robust_box(&template_points))
    else {
        return Ok(());
    };
    let whole = bounding_box(&template.mesh);
    let reference = if lines.diagonal() > 1e-9 * whole.diagonal() {
        lines
    } else {
        whole
    };
    let (dt, dr) = (target.diagonal(), reference.diagonal());
    if dr <= 0.0 {
        return Ok(());
    }
    let ratio = dt / dr;
    let bounds = || {
        Box::new(TargetBounds {
            target_min: target.min.into(),
            target_max: target.max.into(),
            template_min: reference.min.into(),
            template_max: reference.max.into(),
        })
    };
    if !(1.0 / MAX_TARGET_SCALE..=MAX_TARGET_SCALE).contains(&ratio) {
        return Err(FitError::TargetUnits {
            ratio,
            limit: MAX_TARGET_SCALE,
            bounds: bounds(),
            units: likely_units(ratio),
        });
    }
    let offset = (target.center() - reference.center()).norm();
    let diagonals = offset / whole.diagonal().max(f64::MIN_POSITIVE);
    if diagonals > MAX_TARGET_OFFSET {
        return Err(FitError::TargetFrame {
            offset,
            diagonals,
            limit: MAX_TARGET_OFFSET,
            bounds: bounds(),
        });
    }
    Ok(())
}

/// [`check_target_distance`] for targets read from `path`, the error naming the file.
///
/// # Errors
///
/// [`FileError::Invalid`] with the message of [`FitError::TargetOutlier`].
pub fn check_target_scale(
    path: &Path,
    targets: &[FeatureLine],
    template: &Aabb,
) -> Result<(), FileError> {
    check_target_distance(targets, template).map_err(|e| FileError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// How much larger (or smaller) a prior's bounding-box diagonal may be than the template's before
/// it is refused as a prior in other units ([`check_prior_frame`]).
pub const MAX_PRIOR_SCALE: f64 = 10.0;

/// How far, in template bounding-box diagonals, the template's vertices may lie from a body prior
/// in the median before it is refused as being in another frame ([`check_prior_frame`]). The
/// bundled templates lie 0.004 to 0.025 diagonals from the body they were cut from; the body turned
/// Z-up lies 0.08 to 0.48 diagonals from them.
pub const MAX_PRIOR_GAP: f64 = 0.05;

/// As [`MAX_PRIOR_GAP`] for a registered scan, which may sit further from the template (a looser
/// garment).
pub const MAX_SCAN_GAP: f64 = 0.15;

/// Checks that the prior (or scan) read from `path` is in the template's frame: its bounding-box
/// diagonal within a factor [`MAX_PRIOR_SCALE`] of the template's, and the template's vertices (up
/// to 512 of them, evenly spread) at a median distance from it of at most `max_gap` template
/// diagonals ([`MAX_PRIOR_GAP`] for a body, [`MAX_SCAN_GAP`] for a scan). A body in other units or with another up axis or origin fails one or the
/// other; a fit against it would otherwise "converge" without a word.
///
/// # Errors
///
/// [`FileError::Invalid`] with both bounding boxes; a [`crate::query::QueryError`] (as
/// [`FitError::Query`]) when a distance query fails.
pub fn check_prior_frame(
    path: &Path,
    prior: &SurfaceQuery,
    prior_box: &Aabb,
    template: &TriMesh,
    max_gap: f64,
) -> Result<(), FitError> {
    let template_box = bounding_box(template);
    let (dp, dt) = (prior_box.diagonal(), template_box.diagonal());
    let refuse = |why: String| {
        FitError::File(FileError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "{why} (the prior's bounding box is {:.4?}..{:.4?}, diagonal {dp:.4}; the \
                 template's {:.4?}..{:.4?}, diagonal {dt:.4})",
                prior_box.min.as_slice(),
                prior_box.max.as_slice(),
                template_box.min.as_slice(),
                template_box.max.as_slice()
            ),
        })
    };
    let scale = dp / dt;
    if !(scale.is_finite() && (1.0 / MAX_PRIOR_SCALE..=MAX_PRIOR_SCALE).contains(&scale)) {
        return Err(refuse(format!(
            "the prior is {scale:.3e} times the template's size: other units?"
        )));
    }
    let positions = template.positions.as_slice();
    let step = positions.len().div_ceil(512).max(1);
    let sample: Vec<_> = positions.iter().step_by(step).copied().collect();
    let mut gaps: Vec<f64> = prior
        .closest_points(&sample)?
        .iter()
        .map(|c| c.distance)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(0.0);
    if median > max_gap * dt {
        return Err(refuse(format!(
            "the template's vertices lie {median:.4} from the prior in the median, {:.2} of its \
             diagonal: other units, another up axis or origin?",
            median / dt
        )));
    }
    Ok(())
}

/// Writes target lines, atomically.
///
/// # Errors
///
/// [`FitError::Template`] (holding a [`crate::template::TemplateError::File`]) when the file
/// cannot be written.
pub fn write_target_lines(path: &Path, lines: &[FeatureLine]) -> Result<(), FitError> {
    let mut tx = Transaction::new();
    stage_target_lines(&mut tx, path, lines)?;
    Ok(tx.commit()?)
}

/// Stages what [`write_target_lines`] writes in `tx`.
///
/// # Errors
///
/// [`FitError::Template`] (holding a [`crate::template::TemplateError::File`]) when the file
/// cannot be staged.
pub fn stage_target_lines(
    tx: &mut Transaction,
    path: &Path,
    lines: &[FeatureLine],
) -> Result<(), FitError> {
    stage_json(
        tx,
        path,
        &TargetLines {
            lines: lines.to_vec(),
        },
    )?;
    Ok(())
}

/// Writes a fit report as JSON, atomically.
///
/// # Errors
///
/// [`FitError::Template`] (holding a [`crate::template::TemplateError::File`]) when the file
/// cannot be written.
pub fn write_report(path: &Path, report: &FitReport) -> Result<(), FitError> {
    write_json(path, report)?;
    Ok(())
}
