//! Feature lines: named open polylines and closed loops (garment creases such as hems, cuffs and
//! necklines) as first-class objects, their operations, and the DARTs training losses with analytic
//! gradients.
//!
//! - [`FeatureLine`]: points, closedness, optional template vertex ids; arc length, centroid,
//!   reversal, resampling and (random) upsampling ([`FeatureLine::resample`], [`FeatureLine::random_upsample`]), Hausdorff distance
//!   as curves ([`hausdorff`]).
//! - Correspondence: [`best_cyclic_match`] of two loops, [`line_targets`] of a
//!   template line on a target line of any point count.
//! - Losses, each returning its value and the gradient with respect to the points:
//!   [`chamfer()`] (both sets), [`edge_loss`] (Pixel2Mesh edge regularization), and
//!   [`circularity_loss`] (DARTs supplementary Eq. 4, with the first term squared; see there why).
//!   Together these are the terms of the DARTs objective `w_ce (L_chamfer + λ L_edge) + w_circ
//!   L_circ` (paper: `λ = 0.2`, `w_ce = 5`, `w_circ = 1` for the first five epochs, then 0).
//!
//! Conventions: points are [`Vec3`] in the caller's units; a loop does not repeat
//! its first point at the end (its closing segment is implicit); indices are 0-based; angles are in
//! radians. Losses validate their input (count, finiteness, degeneracy) and return
//! [`LinesError`] rather than NaN.

mod chamfer;
mod circularity;
mod correspondence;
mod edge;
mod error;
pub mod hausdorff;
mod polyline;
mod resample;

pub use chamfer::BRUTE_FORCE_MAX_PAIRS;
pub use chamfer::{
    chamfer, nearest_indices, ChamferDistance, ChamferLoss, ChamferOptions, NeighbourSearch,
};
pub use circularity::{circularity_loss, CircularityLoss};
pub use correspondence::{best_cyclic_match, line_targets, CyclicMatch};
pub use edge::edge_loss;
pub use error::LinesError;
pub use polyline::FeatureLine;
pub use resample::{random_upsample_factor, RANDOM_UPSAMPLE_FACTORS};

use crate::math::Vec3;

/// How per-element terms of a loss are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reduction {
    /// The mean over the elements (points of a set for chamfer, segments for the edge loss).
    #[default]
    Mean,
    /// The plain sum.
    Sum,
}

/// A loss value and its gradient with respect to the points it was computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct Loss {
    /// The loss.
    pub value: f64,
    /// `d value / d p_k`, one per point.
    pub grad: Vec<Vec3>,
}
