//! The evaluation measures of SCALE's tables, as the official code computes them: Chamfer-L2 as
//! `s2m + m2s` (scan to model: mean over the ground truth of the squared distance to the nearest
//! prediction; model to scan: mean over the predictions of the squared *point-to-plane* distance
//! to their nearest ground-truth point along its normal), in square metres; and the normal
//! difference, the mean absolute difference per component between each predicted normal and its
//! nearest ground-truth point's normal.

use crate::math::Vec3;
use crate::nets::scale::OrientedPoints;
use crate::nets::NetsError;

/// The measures of one prediction against its ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CloudMetrics {
    /// Scan to model, m².
    pub s2m: f64,
    /// Model to scan (point to plane), m².
    pub m2s: f64,
    /// `s2m + m2s`, m².
    pub chamfer: f64,
    /// Mean absolute normal difference per component.
    pub normal: f64,
}

impl CloudMetrics {
    /// The mean of several measures.
    pub fn mean(all: &[CloudMetrics]) -> CloudMetrics {
        let n = all.len().max(1) as f64;
        let sum = |f: fn(&CloudMetrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        CloudMetrics {
            s2m: sum(|m| m.s2m),
            m2s: sum(|m| m.m2s),
            chamfer: sum(|m| m.chamfer),
            normal: sum(|m| m.normal),
        }
    }
}

/// For each query, the index of its nearest point (a k-d tree; see [`crate::lines::nearest_indices`]).
pub(super) fn nearest(queries: &[Vec3], points: &[Vec3]) -> Result<Vec<usize>, NetsError> {
    crate::lines::nearest_indices(queries, points).map_err(|e| NetsError::Invalid(e.to_string()))
}

/// The measures of `pred` against `truth`, both in body units of `meters_per_unit` metres.
///
/// # Errors
/// [`NetsError::Invalid`] when a set is empty or holds a non-finite point.
pub fn cloud_metrics(
    pred: &OrientedPoints,
    truth: &OrientedPoints,
    meters_per_unit: f64,
) -> Result<CloudMetrics, NetsError> {
    if pred.is_empty() || truth.is_empty() {
        return Err(NetsError::Invalid("metrics of an empty point set".into()));
    }
    let s2 = meters_per_unit * meters_per_unit;
    let to_pred = nearest(&truth.points, &pred.points)?;
    let to_truth = nearest(&pred.points, &truth.points)?;
    let s2m = truth
        .points
        .iter()
        .zip(&to_pred)
        .map(|(t, &j)| (pred.points[j] - t).norm_squared())
        .sum::<f64>()
        / truth.len() as f64;
    let (mut m2s, mut normal) = (0.0, 0.0);
    for (i, &j) in to_truth.iter().enumerate() {
        let d = (truth.points[j] - pred.points[i]).dot(&truth.normals[j]);
        m2s += d * d;
        normal += (pred.normals[i] - truth.normals[j]).abs().sum() / 3.0;
    }
    let n = pred.len() as f64;
    let (s2m, m2s) = (s2m * s2, m2s / n * s2);
    Ok(CloudMetrics {
        s2m,
        m2s,
        chamfer: s2m + m2s,
        normal: normal / n,
    })
}
