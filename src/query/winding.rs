//! The generalized winding number (Jacobson, Kavan, Sorkine-Hornung 2013).

use rayon::prelude::*;

use super::{check_finite, QueryError, SurfaceQuery};
use crate::math::Vec3;

impl SurfaceQuery {
    /// The generalized winding number of the surface around `p`: the sum of the signed solid
    /// angles of all triangles seen from `p`, divided by 4 pi. For a closed, consistently
    /// counter-clockwise mesh it is 1 inside and 0 outside (k inside k nested shells); for an open
    /// mesh it varies smoothly, and `w > 1/2` is the usual inside test. On the surface itself it
    /// is ill-defined (a triangle seen edge-on contributes 0), values near 1/2 are typical there.
    ///
    /// Exact evaluation, O(F) per query, parallel over triangles (no hierarchical approximation).
    /// Solid angles use Van Oosterom-Strackee's `atan2` formula, accurate at any distance.
    ///
    /// # Errors
    ///
    /// Fails with [`QueryError::NonFinitePoint`] when `p` has a NaN or infinite coordinate.
    pub fn winding_number(&self, p: Vec3) -> Result<f64, QueryError> {
        check_finite(&[p])?;
        let total: f64 = self
            .triangles
            .par_chunks(4096)
            .map(|chunk| chunk.iter().map(|t| solid_angle(t, p)).sum::<f64>())
            .sum();
        Ok(total / (4.0 * std::f64::consts::PI))
    }
}

/// Signed solid angle of triangle `t` seen from `p`, in steradians (positive when `p` is behind
/// the counter-clockwise face, i.e. on the side opposite its normal). Zero when `p` is in the
/// triangle's plane, including at a corner (where `atan2(0, 0) = 0`).
fn solid_angle(t: &[Vec3; 3], p: Vec3) -> f64 {
    let a = t[0] - p;
    let b = t[1] - p;
    let c = t[2] - p;
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let numerator = a.dot(&b.cross(&c));
    let denominator = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    2.0 * numerator.atan2(denominator)
}
