//! Resampling and upsampling of feature lines, including the randomized upsampling used as data
//! augmentation in DARTs (each edge loop upsampled by a random factor before it enters the network).

use std::ops::RangeInclusive;

use super::error::LinesError;
use super::polyline::{min_points, FeatureLine};
use crate::math::Vec3;

/// The factors [`FeatureLine::random_upsample`] draws from, uniformly.
pub const RANDOM_UPSAMPLE_FACTORS: RangeInclusive<usize> = 8..=18;

impl FeatureLine {
    /// `n` points equally spaced by arc length along the line.
    ///
    /// Open line: the first and last points are kept and the spacing is `L / (n - 1)`; needs
    /// `n >= 2`. Loop: starts at point 0, spacing `L / n`, the end is not duplicated; needs `n >= 3`.
    /// The new points lie on the original polyline, so corners between samples are cut: the
    /// Hausdorff distance to the original is at most half the new spacing (less on smooth curves:
    /// about `spacing² / (8 r)` at radius of curvature `r`). The result has the same name and
    /// closedness and no `vertices` (the samples are not template vertices).
    ///
    /// O(n + points).
    ///
    /// # Errors
    ///
    /// The [`FeatureLine::validate`] errors, [`LinesError::TooFewPoints`] for `n` below 2 (3 for a
    /// loop), [`LinesError::Degenerate`] for a line of zero arc length.
    pub fn resample(&self, n: usize) -> Result<FeatureLine, LinesError> {
        self.validate()?;
        let min = min_points(self.closed);
        if n < min {
            return Err(LinesError::TooFewPoints {
                name: self.name.clone(),
                got: n,
                min,
            });
        }
        let total = self.arc_length();
        if total <= 0.0 {
            return Err(LinesError::Degenerate {
                name: self.name.clone(),
                reason: "zero arc length".into(),
            });
        }
        let spacing = if self.closed {
            total / n as f64
        } else {
            total / (n - 1) as f64
        };
        let segments: Vec<(Vec3, Vec3)> = self.segments().collect();
        let mut points = Vec::with_capacity(n);
        // Walk the segments once; `start` is the arc length at the start of segment `seg`.
        let (mut seg, mut start) = (0usize, 0.0f64);
        for i in 0..n {
            let s = i as f64 * spacing;
            while seg + 1 < segments.len() && start + (segments[seg].1 - segments[seg].0).norm() < s
            {
                start += (segments[seg].1 - segments[seg].0).norm();
                seg += 1;
            }
            let (a, b) = segments[seg];
            let len = (b - a).norm();
            let t = if len > 0.0 {
                ((s - start) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            points.push(a + (b - a) * t);
        }
        if !self.closed {
            // Exactly the original end point, not a rounded arc-length position.
            points[n - 1] = self.points[self.points.len() - 1];
        }
        Ok(FeatureLine {
            name: self.name.clone(),
            points,
            closed: self.closed,
            vertices: None,
        })
    }

    /// Inserts `factor - 1` evenly spaced points on every segment (the closing one of a loop too),
    /// keeping the original points: `n·factor` points for a loop, `(n - 1)·factor + 1` for an open
    /// line. The curve is unchanged. `factor` 0 and 1 return a copy. Point `i` of the original is
    /// point `i·factor` of the result; `vertices` are dropped because the new points have none.
    /// O(n·factor).
    pub fn upsample(&self, factor: usize) -> FeatureLine {
        if factor <= 1 {
            return self.clone();
        }
        let mut points = Vec::with_capacity(self.segment_count() * factor + 1);
        for (a, b) in self.segments() {
            for j in 0..factor {
                points.push(a + (b - a) * (j as f64 / factor as f64));
            }
        }
        if !self.closed {
            if let Some(last) = self.points.last() {
                points.push(*last);
            }
        }
        FeatureLine {
            name: self.name.clone(),
            points,
            closed: self.closed,
            vertices: None,
        }
    }

    /// [`FeatureLine::upsample`] by [`random_upsample_factor`]`(rng_seed)`: a factor drawn
    /// uniformly from [`RANDOM_UPSAMPLE_FACTORS`] (8..=18), the same for the same seed on every
    /// platform and release (see [`random_upsample_factor`] for the generator).
    pub fn random_upsample(&self, rng_seed: u64) -> FeatureLine {
        self.upsample(random_upsample_factor(rng_seed))
    }
}

/// The upsampling factor [`FeatureLine::random_upsample`] uses for `rng_seed`: uniform on
/// [`RANDOM_UPSAMPLE_FACTORS`].
///
/// Generator: SplitMix64 (Steele, Lea and Flood 2014) started at state `rng_seed`; its 64-bit
/// outputs are drawn until one falls below the largest multiple of 11 representable, and that output
/// modulo 11 is added to 8 (rejection sampling, so exactly uniform; [`crate::rng::SplitMix64::below`]).
/// The generator is the crate's own rather than a dependency's, so that an upgrade can never change
/// the factors.
pub fn random_upsample_factor(rng_seed: u64) -> usize {
    let lo = *RANDOM_UPSAMPLE_FACTORS.start() as u64;
    let span = *RANDOM_UPSAMPLE_FACTORS.end() as u64 - lo + 1;
    (lo + crate::rng::SplitMix64::new(rng_seed).below(span)) as usize
}
