//! Target lines as JSON, and the outputs of a fit.
//!
//! Target-line files hold `{"lines": [{"name": ..., "points": [[x, y, z], ...], "closed": true}]}`
//! (any point count per line, at least 3 for a closed line; `vertices` optional and ignored).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FitError, FitReport};
use crate::io::FileError;
use crate::lines::FeatureLine;
use crate::mesh::geometry::Aabb;
use crate::template::write_json;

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
/// [`FitError::File`] with [`FileError::Io`] when the file cannot be read, and with
/// [`FileError::Parse`] when it is not a target-line file or a line fails validation.
pub fn read_target_lines(path: &Path) -> Result<Vec<FeatureLine>, FitError> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let file: TargetLines =
        serde_json::from_str(&text).map_err(|e| FileError::parse(path, e.line(), e.to_string()))?;
    Ok(file.lines)
}

/// How far a target point may lie from the template's bounding box, in box diagonals, before it
/// is refused as an outlier ([`check_target_scale`]).
pub const MAX_TARGET_DISTANCE: f64 = 100.0;

/// Checks that every point of `targets` (read from `path`) lies within [`MAX_TARGET_DISTANCE`]
/// bounding-box diagonals of `template`'s box: a point far beyond the template's scale (a typo, a
/// stray `1e308`, other units) would otherwise be absorbed by the fit without a word.
///
/// # Errors
///
/// [`FileError::Invalid`] naming the line, the point's index and position and its distance.
pub fn check_target_scale(
    path: &Path,
    targets: &[FeatureLine],
    template: &Aabb,
) -> Result<(), FileError> {
    let diagonal = template.diagonal();
    let limit = MAX_TARGET_DISTANCE * diagonal;
    for line in targets {
        for (k, p) in line.points.iter().enumerate() {
            let d = (p - p.sup(&template.min).inf(&template.max)).norm();
            if d.is_nan() || d > limit {
                return Err(FileError::Invalid {
                    path: path.to_path_buf(),
                    message: format!(
                        "target line {:?} point {k} at ({:e}, {:e}, {:e}) is {d:e} from the \
                         template, beyond {MAX_TARGET_DISTANCE} times its bounding-box diagonal \
                         ({diagonal:e}): an outlier, or other units?",
                        line.name, p.x, p.y, p.z
                    ),
                });
            }
        }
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
    write_json(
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
