//! Errors of feature lines and their losses.

use crate::math::{first_non_finite, Vec3};

/// What is wrong with a feature line, a point set or a request on them.
///
/// `name` is the line's name, or for the loss functions that take bare point slices the role of the
/// slice (e.g. `"chamfer set a"`, `"circularity points"`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LinesError {
    /// Fewer points than the operation needs (2 for an open line, 3 for a loop, or the `n` asked of
    /// a resampling).
    #[error(
        "{}: {got} points, at least {min} needed",
        crate::names::shortened(name)
    )]
    TooFewPoints {
        /// The line or role.
        name: String,
        /// Points given (or asked for).
        got: usize,
        /// The minimum.
        min: usize,
    },
    /// A point with a NaN or infinite coordinate.
    #[error(
        "{}: point {point} has non-finite coordinate {value} on axis {axis}",
        crate::names::shortened(name)
    )]
    NonFinite {
        /// The line or role.
        name: String,
        /// 0-based index of the point.
        point: usize,
        /// 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// The offending value.
        value: f64,
    },
    /// Two lists that must have the same length do not.
    #[error(
        "{}: {what} has {got} entries, expected {expected}",
        crate::names::shortened(name)
    )]
    LengthMismatch {
        /// The line or role.
        name: String,
        /// Which list ("vertex ids", "second loop", ...).
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
    /// A point set with no point, where at least one is needed (chamfer distance).
    #[error("{}: the point set is empty", crate::names::shortened(name))]
    EmptySet {
        /// The role of the set.
        name: String,
    },
    /// The geometry is degenerate for the operation: zero arc length, all points coinciding, no
    /// well-defined best-fit plane, or a point on the loop's axis through the centroid.
    #[error("{}: degenerate geometry: {reason}", crate::names::shortened(name))]
    Degenerate {
        /// The line or role.
        name: String,
        /// What is degenerate.
        reason: String,
    },
    /// A template and a target that are not both open or both closed.
    #[error("template {} is {}, target {} is {}", crate::names::shortened(template), closed_word(*.template_closed), crate::names::shortened(target), closed_word(!*.template_closed))]
    ClosureMismatch {
        /// The template line's name.
        template: String,
        /// The target line's name.
        target: String,
        /// Whether the template is a loop (the target is then open).
        template_closed: bool,
    },
    /// An operation defined for loops only (the circularity loss) was given an open line.
    #[error(
        "{}: an open line, but a closed loop is needed",
        crate::names::shortened(name)
    )]
    NotClosed {
        /// The line's name.
        name: String,
    },
    /// The k-d tree could not be built (more points than its `u32` item ids can index).
    #[error(
        "{}: nearest-neighbour index: {message}",
        crate::names::shortened(name)
    )]
    NeighbourIndex {
        /// The role of the set.
        name: String,
        /// What kiddo reported.
        message: String,
    },
}

fn closed_word(closed: bool) -> &'static str {
    if closed {
        "closed"
    } else {
        "open"
    }
}

/// Checks that `points` has at least `min` points, all with finite coordinates.
///
/// Reports [`LinesError::TooFewPoints`] (or [`LinesError::EmptySet`] when `min == 1` and the slice is
/// empty) and [`LinesError::NonFinite`] naming `name`. O(n).
pub(crate) fn check_points(name: &str, points: &[Vec3], min: usize) -> Result<(), LinesError> {
    if points.is_empty() && min == 1 {
        return Err(LinesError::EmptySet { name: name.into() });
    }
    if points.len() < min {
        return Err(LinesError::TooFewPoints {
            name: name.into(),
            got: points.len(),
            min,
        });
    }
    if let Some((point, axis)) = first_non_finite(points) {
        return Err(LinesError::NonFinite {
            name: name.into(),
            point,
            axis,
            value: points[point][axis],
        });
    }
    Ok(())
}
