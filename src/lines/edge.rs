//! Pixel2Mesh-style edge-length regularization of a line: squared segment lengths.

use super::error::{check_points, LinesError};
use super::polyline::{min_points, FeatureLine};
use super::{Loss, Reduction};
use crate::math::Vec3;

/// Edge regularization of the line through `points`: `w · sum_s ||p_{s+1} - p_s||²` over its
/// segments (a loop includes the closing segment `p_{n-1} -> p_0`), with `w = 1/segments` for
/// [`Reduction::Mean`] (Pixel2Mesh's convention: the mean squared edge length) and `w = 1` for
/// [`Reduction::Sum`]. Squared caller's units.
///
/// The gradient is exact: each segment adds `2w (p_{s+1} - p_s)` to its end and the opposite to its
/// start. O(n).
///
/// # Errors
///
/// [`LinesError::TooFewPoints`] below 2 points (3 when closed) and [`LinesError::NonFinite`] for a
/// NaN or infinite coordinate, role `"edge-loss points"`.
pub fn edge_loss(points: &[Vec3], closed: bool, reduction: Reduction) -> Result<Loss, LinesError> {
    edge_loss_named("edge-loss points", points, closed, reduction)
}

impl FeatureLine {
    /// [`edge_loss`] of this line's points, errors naming the line.
    ///
    /// # Errors
    ///
    /// As [`edge_loss`].
    pub fn edge_loss(&self, reduction: Reduction) -> Result<Loss, LinesError> {
        edge_loss_named(&self.name, &self.points, self.closed, reduction)
    }
}

fn edge_loss_named(
    name: &str,
    points: &[Vec3],
    closed: bool,
    reduction: Reduction,
) -> Result<Loss, LinesError> {
    check_points(name, points, min_points(closed))?;
    let n = points.len();
    let segments = if closed { n } else { n - 1 };
    let w = match reduction {
        Reduction::Mean => 1.0 / segments as f64,
        Reduction::Sum => 1.0,
    };
    let mut value = 0.0;
    let mut grad = vec![Vec3::zeros(); n];
    for s in 0..segments {
        let e = (s + 1) % n;
        let d = points[e] - points[s];
        value += w * d.norm_squared();
        grad[e] += d * (2.0 * w);
        grad[s] -= d * (2.0 * w);
    }
    Ok(Loss { value, grad })
}
