//! Synthetic ground truth for evaluating fits: smooth warps that are *not* as-rigid-as-possible
//! (flare, lengthening, random RBF fields), pushed outside the body, and the surface-to-surface
//! chamfer distance used to score a fit against them.

use crate::math::Vec3;
use crate::mesh::sample_surface;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::rng::SplitMix64;

use super::FitError;

/// A smooth warp of a garment. Heights are measured along `up`, radii about the vertical axis
/// through the garment's centroid.
#[derive(Clone, Debug)]
pub enum Warp {
    /// Radial scale `1 + amount t^2`, `t` from 0 at the garment's top to 1 at its bottom.
    Flare {
        /// Extra radius at the bottom, as a fraction.
        amount: f64,
    },
    /// Heights below the top scaled by `1 + amount` (the garment gets longer).
    Lengthen {
        /// Extra length, as a fraction.
        amount: f64,
    },
    /// Sum of Gaussian bumps `c_k exp(-|p - q_k|^2 / (2 sigma^2))` at `count` random vertices
    /// `q_k`, with random directions `c_k` of length `amplitude`.
    Rbf {
        /// Bump size, in mesh units.
        amplitude: f64,
        /// Bump width, in mesh units.
        sigma: f64,
        /// Number of bumps.
        count: usize,
        /// Random seed.
        seed: u64,
    },
}

/// Applies the warps in order to `positions`. O(V x warps x count).
pub fn warp(positions: &[Vec3], up: Vec3, warps: &[Warp]) -> Vec<Vec3> {
    let mut out = positions.to_vec();
    for w in warps {
        let n = out.len().max(1) as f64;
        let centroid = out.iter().sum::<Vec3>() / n;
        let heights: Vec<f64> = out.iter().map(|p| up.dot(p)).collect();
        let top = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let bottom = heights.iter().copied().fold(f64::INFINITY, f64::min);
        let span = (top - bottom).max(1e-12);
        match *w {
            Warp::Flare { amount } => {
                for (p, &h) in out.iter_mut().zip(&heights) {
                    let t = (top - h) / span;
                    let radial = (*p - centroid) - up * up.dot(&(*p - centroid));
                    *p += radial * (amount * t * t);
                }
            }
            Warp::Lengthen { amount } => {
                for (p, &h) in out.iter_mut().zip(&heights) {
                    *p -= up * ((top - h) * amount);
                }
            }
            Warp::Rbf {
                amplitude,
                sigma,
                count,
                seed,
            } => {
                let mut rng = SplitMix64::new(seed);
                let bumps: Vec<(Vec3, Vec3)> = (0..count)
                    .map(|_| {
                        let q = out[rng.below(out.len() as u64) as usize];
                        let dir = rng.unit_vector();
                        (q, dir * amplitude)
                    })
                    .collect();
                let s2 = 2.0 * sigma * sigma;
                let base = out.clone();
                for (p, b) in out.iter_mut().zip(&base) {
                    for (q, c) in &bumps {
                        *p += c * (-(b - q).norm_squared() / s2).exp();
                    }
                }
            }
        }
    }
    out
}

/// Moves every point closer to the prior than `clearance` (or inside it) out along the prior's
/// normal to exactly `clearance`. O(V log F). Returns the number of points moved.
///
/// # Errors
///
/// [`FitError::Query`] with [`crate::query::QueryError::NonFinitePoint`] for a point with a NaN
/// or infinite coordinate (nothing is moved then).
pub fn push_outside(
    positions: &mut [Vec3],
    prior: &SurfaceQuery,
    clearance: f64,
) -> Result<usize, FitError> {
    let signed = prior.signed_distances(positions)?;
    let mut moved = 0;
    for (p, s) in positions.iter_mut().zip(&signed) {
        if s.signed_distance < clearance {
            *p += s.normal * (clearance - s.signed_distance);
            moved += 1;
        }
    }
    Ok(moved)
}

/// Symmetric surface chamfer distance: `1/2 (mean_{a in A} d(a, B) + mean_{b in B} d(b, A))` over
/// `n` area-uniform samples of each surface, `d` the (unsquared) point-to-surface distance. Also
/// returns the largest sampled distance (a Hausdorff estimate). In mesh units.
///
/// # Errors
///
/// [`FitError::Query`] with [`crate::query::QueryError::EmptyMesh`] when either mesh has no face;
/// [`FitError::Mesh`] with [`crate::mesh::MeshError::NoArea`] when either has no area.
pub fn surface_chamfer(
    a: &TriMesh,
    b: &TriMesh,
    n: usize,
    seed: u64,
) -> Result<(f64, f64), FitError> {
    let qa = SurfaceQuery::new(a)?;
    let qb = SurfaceQuery::new(b)?;
    let points = |m: &TriMesh, seed: u64| -> Result<Vec<Vec3>, FitError> {
        Ok(sample_surface(m, n, seed)?
            .into_iter()
            .map(|s| s.point)
            .collect())
    };
    let sa = points(a, seed)?;
    let sb = points(b, seed ^ 0x9e37_79b9_7f4a_7c15)?;
    let da = qb.closest_points(&sa)?;
    let db = qa.closest_points(&sb)?;
    let mean = |d: &[crate::query::Closest]| {
        d.iter().map(|c| c.distance).sum::<f64>() / d.len().max(1) as f64
    };
    let max = da.iter().chain(&db).map(|c| c.distance).fold(0.0, f64::max);
    Ok((0.5 * (mean(&da) + mean(&db)), max))
}
