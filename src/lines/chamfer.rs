//! Bidirectional chamfer distance between two point sets, with its gradient with respect to both
//! sets, nearest neighbours by a k-d tree (kiddo) or brute force.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::error::{check_points, LinesError};
use super::Reduction;
use crate::math::Vec3;

/// How a nearest-neighbour distance enters the chamfer sum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ChamferDistance {
    /// `||a - b||²` (Pixel2Mesh and DARTs training); squared caller's units.
    #[default]
    Squared,
    /// `||a - b||` (common for evaluation); caller's units.
    Euclidean,
}

/// How nearest neighbours are found. All give the same neighbours except for exact ties, where the
/// chosen index may differ (same distance, so the same value).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NeighbourSearch {
    /// Brute force when `|a|·|b| <= ` [`BRUTE_FORCE_MAX_PAIRS`], a k-d tree otherwise.
    #[default]
    Auto,
    /// A kiddo k-d tree over each set: O((|a| + |b|) log) per evaluation.
    KdTree,
    /// All pairs, O(|a|·|b|); on ties the lowest index wins.
    BruteForce,
}

/// Pair count up to which [`NeighbourSearch::Auto`] uses brute force.
pub const BRUTE_FORCE_MAX_PAIRS: usize = 4096;

/// Options of [`chamfer`]. The default, squared distances averaged per direction and summed, is the
/// Pixel2Mesh / DARTs training convention.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ChamferOptions {
    /// Squared or plain distances.
    pub distance: ChamferDistance,
    /// Each direction averaged over its own set ([`Reduction::Mean`]) or summed.
    pub reduction: Reduction,
    /// Nearest-neighbour method.
    pub search: NeighbourSearch,
}

/// Value, gradients and nearest-neighbour assignments of [`chamfer`].
#[derive(Clone, Debug, PartialEq)]
pub struct ChamferLoss {
    /// The chamfer distance.
    pub value: f64,
    /// `d value / d a[i]`, one per point of `a`.
    pub grad_a: Vec<Vec3>,
    /// `d value / d b[j]`, one per point of `b`.
    pub grad_b: Vec<Vec3>,
    /// For each `a[i]`, the index of its nearest point in `b`.
    pub nearest_in_b: Vec<usize>,
    /// For each `b[j]`, the index of its nearest point in `a`.
    pub nearest_in_a: Vec<usize>,
}

/// The bidirectional chamfer distance between point sets `a` and `b`, and its gradients.
///
/// With `d` the squared or plain distance ([`ChamferDistance`]), `nn_B(x)` the nearest point of `B`
/// to `x`, and weights `w_a = 1/|a|`, `w_b = 1/|b|` for [`Reduction::Mean`] (`1` for
/// [`Reduction::Sum`]):
///
/// `value = w_a · sum_i d(a_i, nn_b(a_i)) + w_b · sum_j d(b_j, nn_a(b_j))`.
///
/// So the default (squared, mean) is the mean squared distance from `a` to `b` plus the mean squared
/// distance from `b` to `a`, the Pixel2Mesh / DARTs loss. The value is symmetric in `a` and `b`.
///
/// Gradients hold the nearest-neighbour assignments fixed, which is the exact gradient wherever the
/// nearest neighbours are unique (almost everywhere): for squared distances each pair `(x, y = nn(x))`
/// contributes `2 w (x - y)` to `x` and the opposite to `y`; for plain distances `w (x - y)/||x - y||`
/// and its opposite, and nothing for a pair at distance 0 (the zero subgradient).
///
/// Cost: see [`NeighbourSearch`]; O(|a| + |b|) memory.
///
/// # Errors
///
/// [`LinesError::EmptySet`] for an empty set and [`LinesError::NonFinite`] for a NaN or infinite
/// coordinate (roles `"chamfer set a"`, `"chamfer set b"`), [`LinesError::NeighbourIndex`] if
/// kiddo cannot index a set (more than `u32::MAX` points).
pub fn chamfer(
    a: &[Vec3],
    b: &[Vec3],
    options: &ChamferOptions,
) -> Result<ChamferLoss, LinesError> {
    check_points("chamfer set a", a, 1)?;
    check_points("chamfer set b", b, 1)?;
    let use_tree = match options.search {
        NeighbourSearch::Auto => a.len().saturating_mul(b.len()) > BRUTE_FORCE_MAX_PAIRS,
        NeighbourSearch::KdTree => true,
        NeighbourSearch::BruteForce => false,
    };
    let (nearest_in_b, nearest_in_a) = if use_tree {
        (
            nearest_kdtree(a, b, "chamfer set b")?,
            nearest_kdtree(b, a, "chamfer set a")?,
        )
    } else {
        (nearest_brute_force(a, b), nearest_brute_force(b, a))
    };
    let (w_a, w_b) = match options.reduction {
        Reduction::Mean => (1.0 / a.len() as f64, 1.0 / b.len() as f64),
        Reduction::Sum => (1.0, 1.0),
    };
    let mut value = 0.0;
    let mut grad_a = vec![Vec3::zeros(); a.len()];
    let mut grad_b = vec![Vec3::zeros(); b.len()];
    // Direction a -> b, then b -> a; `g` is d/dx of w·d(x, y), and d/dy is -g.
    for (i, &j) in nearest_in_b.iter().enumerate() {
        let (v, g) = term(a[i] - b[j], w_a, options.distance);
        value += v;
        grad_a[i] += g;
        grad_b[j] -= g;
    }
    for (j, &i) in nearest_in_a.iter().enumerate() {
        let (v, g) = term(b[j] - a[i], w_b, options.distance);
        value += v;
        grad_b[j] += g;
        grad_a[i] -= g;
    }
    Ok(ChamferLoss {
        value,
        grad_a,
        grad_b,
        nearest_in_b,
        nearest_in_a,
    })
}

/// `w·d(diff)` and its gradient with respect to the first point of `diff = x - y`.
fn term(diff: Vec3, w: f64, distance: ChamferDistance) -> (f64, Vec3) {
    match distance {
        ChamferDistance::Squared => (w * diff.norm_squared(), diff * (2.0 * w)),
        ChamferDistance::Euclidean => {
            let len = diff.norm();
            if len > 0.0 {
                (w * len, diff * (w / len))
            } else {
                (0.0, Vec3::zeros())
            }
        }
    }
}

/// For each query, the index of its nearest point in `points` (all pairs; lowest index on ties).
fn nearest_brute_force(queries: &[Vec3], points: &[Vec3]) -> Vec<usize> {
    queries
        .iter()
        .map(|q| {
            let mut best = (0, f64::INFINITY);
            for (j, p) in points.iter().enumerate() {
                let d = (q - p).norm_squared();
                if d < best.1 {
                    best = (j, d);
                }
            }
            best.0
        })
        .collect()
}

/// For each query, the index of its nearest point in `points`, by a kiddo k-d tree over `points`
/// (`name` is the role of `points` for the error).
/// For each query, the index of its nearest point of `points` (a kiddo k-d tree).
///
/// # Errors
/// [`LinesError::EmptySet`] when `points` is empty, [`LinesError::NeighbourIndex`] when kiddo
/// cannot index it.
pub fn nearest_indices(queries: &[Vec3], points: &[Vec3]) -> Result<Vec<usize>, LinesError> {
    check_points("nearest-neighbour points", points, 1)?;
    nearest_kdtree(queries, points, "nearest-neighbour points")
}

fn nearest_kdtree(queries: &[Vec3], points: &[Vec3], name: &str) -> Result<Vec<usize>, LinesError> {
    let entries: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let tree = ImmutableKdTree::<f64, 3>::new_from_slice(&entries).map_err(|e| {
        LinesError::NeighbourIndex {
            name: name.into(),
            message: e.to_string(),
        }
    })?;
    Ok(queries
        .iter()
        .map(|q| {
            tree.query(&[q.x, q.y, q.z])
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute()
                .item as usize
        })
        .collect())
}
