//! Where the points of each patch go (SCALE supplementary S1.5): the regular grid of training, the
//! patch areas of a decoded point set, the adaptive share of a point budget by area, and the
//! positions of a patch's points when it gets an arbitrary number of them.
//!
//! Patch positions `(p, q)` are in `[0, 1]^2`; `p` is the major index of a grid.

use crate::math::{first_non_finite, Vec3};
use crate::nets::NetsError;

/// The `g x g` regular grid of `[0, 1]^2` with its end points, `p` major: index `i * g + j` is
/// `(i / (g - 1), j / (g - 1))`. `g = 1` gives the centre `(0.5, 0.5)`, `g = 0` nothing.
pub fn regular_grid(g: usize) -> Vec<[f32; 2]> {
    if g == 1 {
        return vec![[0.5, 0.5]];
    }
    let d = g.saturating_sub(1) as f64;
    (0..g)
        .flat_map(|i| (0..g).map(move |j| [(i as f64 / d) as f32, (j as f64 / d) as f32]))
        .collect()
}

/// The area of each patch of a decoded point set: `points` holds `K` patches of `grid * grid`
/// points each, patch after patch, every patch in [`regular_grid`] order. A patch's area is the sum
/// of the areas of its grid's triangles: cell `(i, j)` with corners `a = (i, j)`, `b = (i, j + 1)`,
/// `c = (i + 1, j)`, `d = (i + 1, j + 1)` splits into `(a, b, d)` and `(a, d, c)`.
///
/// # Errors
///
/// [`NetsError::Invalid`] when `grid < 2` or a point has a NaN or infinite coordinate;
/// [`NetsError::Shape`] when `points` is not a whole number of patches.
pub fn patch_areas(points: &[Vec3], grid: usize) -> Result<Vec<f64>, NetsError> {
    areas_of(points, grid, None)
}

/// [`patch_areas`] counting only the grid triangles whose three corners carry the same label
/// in `labels` (one per point): with points that start on the body under their own UV, a label is
/// the chart of the face under the point ([`crate::nets::scale::UvRaster::chart`]), and a triangle
/// whose corners sit on two charts spans a seam of the layout, joining distant places of the body,
/// so its area is no area of the patch.
///
/// # Errors
///
/// Those of [`patch_areas`]; [`NetsError::Shape`] when `labels` is not one per point.
pub fn patch_areas_within_labels(
    points: &[Vec3],
    grid: usize,
    labels: &[u32],
) -> Result<Vec<f64>, NetsError> {
    if labels.len() != points.len() {
        return Err(NetsError::Shape {
            what: "point labels (one per patch point)".into(),
            expected: vec![points.len()],
            got: vec![labels.len()],
        });
    }
    areas_of(points, grid, Some(labels))
}

fn areas_of(points: &[Vec3], grid: usize, labels: Option<&[u32]>) -> Result<Vec<f64>, NetsError> {
    if grid < 2 {
        return Err(NetsError::Invalid(format!(
            "patch grid {grid}: at least 2 x 2 points are needed for an area"
        )));
    }
    let per = grid
        .checked_mul(grid)
        .ok_or_else(|| NetsError::Invalid(format!("patch grid {grid} is too large")))?;
    if points.len() % per != 0 {
        return Err(NetsError::Shape {
            what: format!("patch points ({grid} x {grid} per patch)"),
            expected: vec![points.len() / per + 1, per, 3],
            got: vec![points.len(), 3],
        });
    }
    if let Some((i, axis)) = first_non_finite(points) {
        return Err(NetsError::Invalid(format!(
            "patch point {i} has a non-finite coordinate on axis {axis}"
        )));
    }
    Ok(points
        .chunks_exact(per)
        .enumerate()
        .map(|(k, patch)| {
            let at = |i: usize, j: usize| i * grid + j;
            let tri = |a: usize, b: usize, c: usize| {
                let same = labels.is_none_or(|l| {
                    let l = &l[k * per..(k + 1) * per];
                    l[a] == l[b] && l[b] == l[c]
                });
                let (a, b, c) = (&patch[a], &patch[b], &patch[c]);
                if same {
                    0.5 * (b - a).cross(&(c - a)).norm()
                } else {
                    0.0
                }
            };
            let mut area = 0.0;
            for i in 0..grid - 1 {
                for j in 0..grid - 1 {
                    let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j), at(i + 1, j + 1));
                    area += tri(a, b, d) + tri(a, d, c);
                }
            }
            area
        })
        .collect())
}

/// Shares `total` points among the patches in proportion to their areas, by the largest-remainder
/// (Hamilton) method: patch `k` gets `floor(q_k)` or `floor(q_k) + 1` of its quota
/// `q_k = total * a_k / sum(a)`, the extra points going to the largest fractional parts (ties: the
/// larger area, then the lower index). The counts sum to `total` exactly, each is within one point
/// of its quota, and a larger area never gets fewer points. Deterministic.
///
/// # Errors
///
/// [`NetsError::PatchArea`] naming the first NaN, infinite or negative area;
/// [`NetsError::Invalid`] when the areas are empty or all zero.
pub fn adaptive_counts(areas: &[f64], total: usize) -> Result<Vec<usize>, NetsError> {
    if let Some(index) = areas.iter().position(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(NetsError::PatchArea {
            index,
            area: areas[index],
        });
    }
    let max = areas.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 {
        return Err(NetsError::Invalid(format!(
            "{} patches of zero area in all: no share of {total} points",
            areas.len()
        )));
    }
    // Relative to the largest so the sum cannot overflow.
    let sum: f64 = areas.iter().map(|a| a / max).sum();
    let quota: Vec<f64> = areas
        .iter()
        .map(|a| (a / max / sum * total as f64).min(total as f64))
        .collect();
    let mut counts: Vec<usize> = quota.iter().map(|q| q.floor() as usize).collect();
    let given: usize = counts.iter().sum();
    // Largest remainder first; the larger area first on equal remainders, then the lower index.
    let mut order: Vec<usize> = (0..areas.len()).collect();
    let frac = |k: usize| quota[k] - quota[k].floor();
    order.sort_by(|&i, &j| {
        frac(j)
            .total_cmp(&frac(i))
            .then(areas[j].total_cmp(&areas[i]))
            .then(i.cmp(&j))
    });
    if given <= total {
        for &k in order.iter().cycle().take(total - given) {
            counts[k] += 1;
        }
    } else {
        // Rounding pushed the floors over the budget: take back from the smallest remainders.
        let mut excess = given - total;
        for &k in order.iter().rev() {
            if excess == 0 {
                break;
            }
            if counts[k] > 0 {
                counts[k] -= 1;
                excess -= 1;
            }
        }
    }
    Ok(counts)
}

/// The radical inverse of `i` in base `b` (the Halton sequence's coordinate).
fn radical_inverse(mut i: usize, b: usize) -> f64 {
    let (mut x, mut scale) = (0.0, 1.0);
    while i > 0 {
        scale /= b as f64;
        x += (i % b) as f64 * scale;
        i /= b;
    }
    x
}

/// `n` deterministic, well-spread patch positions `(p, q)` in `[0, 1]^2` for a patch that gets `n`
/// points: the regular grid [`regular_grid`]`(k)` when `n = k * k` (so 16 points are the training
/// grid of the official code, and 1 point the centre), else the Halton sequence in bases 2 and 3
/// at indices `1..=n` (`(0.5, 1/3), (0.25, 2/3), (0.75, 1/9), ...`).
pub fn patch_samples(n: usize) -> Vec<[f32; 2]> {
    let k = (n as f64).sqrt().round() as usize;
    if k * k == n {
        return regular_grid(k);
    }
    (1..=n)
        .map(|i| [radical_inverse(i, 2) as f32, radical_inverse(i, 3) as f32])
        .collect()
}
