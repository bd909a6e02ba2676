//! How deep a garment sits inside the body, per animation frame.

use serde::Serialize;

use crate::math::Vec3;
use crate::query::SurfaceQuery;

/// How deep garment vertices sit inside the body.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Penetration {
    /// Largest `max(0, -signed_distance)`, dm.
    pub max: f64,
    /// Mean of `max(0, -signed_distance)` over all garment vertices, dm.
    pub mean: f64,
    /// Vertices with a negative signed distance.
    pub inside: usize,
}

impl Penetration {
    /// The penetration of `points` into the surface of `body` (pseudonormal sign). O(n log F).
    ///
    /// # Errors
    /// A [`crate::query::QueryError`] when the signed distances cannot be computed (e.g. a
    /// non-finite point).
    pub fn of(body: &SurfaceQuery, points: &[Vec3]) -> crate::Result<Self> {
        Ok(Self::from_depths(&depths(body, points)?))
    }

    /// The figures of per-point depths `max(0, -signed_distance)` ([`depths`]).
    pub fn from_depths(depths: &[f64]) -> Self {
        Self {
            max: depths.iter().copied().fold(0.0, f64::max),
            mean: depths.iter().sum::<f64>() / depths.len().max(1) as f64,
            inside: depths.iter().filter(|&&d| d > 0.0).count(),
        }
    }
}

/// Per point of `points`, its depth inside the surface of `body`: `max(0, -signed_distance)`.
///
/// # Errors
/// As [`Penetration::of`].
pub fn depths(body: &SurfaceQuery, points: &[Vec3]) -> crate::Result<Vec<f64>> {
    Ok(body
        .signed_distances(points)?
        .iter()
        .map(|s| (-s.signed_distance).max(0.0))
        .collect())
}

/// What happened at one output frame.
#[derive(Clone, Debug, Serialize)]
pub struct FrameReport {
    /// Output frame index (0-based).
    pub frame: usize,
    /// Time, seconds.
    pub time: f64,
    /// Penetration of the skinned garment.
    pub before: Penetration,
    /// Penetration after the correction (when one was asked for).
    pub after: Option<Penetration>,
    /// Iterations of the correction.
    pub iterations: Option<usize>,
    /// Vertices the correction left deeper inside the body than skinning did (even after its
    /// projection); they keep their skinned positions.
    pub kept_skinned: usize,
    /// How much the correction's displacement changed since the previous frame: the mean over
    /// vertices of `|(x_k - s_k) - (x_{k-1} - s_{k-1})|` (dm), with `x` corrected and `s` skinned
    /// positions; 0 at the first frame, `None` without a correction.
    pub jitter: Option<f64>,
    /// The correction's fit report (its console summary is its `Display`); `None` without a
    /// correction. Not serialized.
    #[serde(skip)]
    pub fit: Option<crate::fit::FitReport>,
}
