//! Target lines as JSON, and the outputs of a fit.
//!
//! Target-line files hold `{"lines": [{"name": ..., "points": [[x, y, z], ...], "closed": true}]}`
//! (any point count per line, at least 3 for a closed line; `vertices` optional and ignored).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FitError, FitReport};
use crate::io::FileError;
use crate::lines::FeatureLine;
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
