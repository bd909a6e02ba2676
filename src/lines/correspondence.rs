//! Point correspondences between lines: the best cyclic shift and direction of two loops, and the
//! per-point targets of a template line on a target line of any point count.

use super::error::{check_points, LinesError};
use super::polyline::FeatureLine;
use crate::math::Vec3;

/// The best cyclic correspondence of two loops with the same point count `m`.
///
/// Point `k` of the first loop `a` corresponds to point `sigma(k)` of the second loop `b`, with
/// `sigma(k) = (k + shift) mod m` when not `reversed` and `sigma(k) = (shift - k) mod m` when
/// `reversed`. `cost = sum_k ||a[k] - b[sigma(k)]||²` (squared caller's units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CyclicMatch {
    /// The cyclic shift, in `0..m`.
    pub shift: usize,
    /// Whether `b` runs the other way round.
    pub reversed: bool,
    /// The summed squared distance of the matched pairs.
    pub cost: f64,
}

impl CyclicMatch {
    /// The index of `b` matched to index `k` of `a`, for loops of `m > 0` points.
    fn sigma(&self, k: usize, m: usize) -> usize {
        let s = self.shift % m;
        let k = k % m;
        if self.reversed {
            (s + m - k) % m
        } else {
            (k + s) % m
        }
    }

    /// `b` reordered so that element `k` corresponds to `a[k]`: `out[k] = b[sigma(k)]`, with `m =
    /// b.len()` (an empty `b` gives an empty result). O(m).
    pub fn apply<T: Clone>(&self, b: &[T]) -> Vec<T> {
        let m = b.len();
        (0..m).map(|k| b[self.sigma(k, m)].clone()).collect()
    }
}

/// The shift and direction minimising `sum_k ||a[k] - b[sigma(k)]||²` over all `2m` cyclic
/// correspondences of two loops of equal point count `m >= 3` (see [`CyclicMatch`]).
///
/// Ties go to the forward direction, then to the smaller shift. Brute force, O(m²) time, O(1)
/// extra memory.
///
/// # Errors
///
/// [`LinesError::TooFewPoints`] for a loop below 3 points and [`LinesError::NonFinite`] for a NaN
/// or infinite coordinate (roles `"first loop"`, `"second loop"`), [`LinesError::LengthMismatch`]
/// when the point counts differ.
pub fn best_cyclic_match(a: &[Vec3], b: &[Vec3]) -> Result<CyclicMatch, LinesError> {
    check_points("first loop", a, 3)?;
    check_points("second loop", b, 3)?;
    if a.len() != b.len() {
        return Err(LinesError::LengthMismatch {
            name: "second loop".into(),
            what: "points",
            got: b.len(),
            expected: a.len(),
        });
    }
    let m = a.len();
    let mut best = CyclicMatch {
        shift: 0,
        reversed: false,
        cost: f64::INFINITY,
    };
    for reversed in [false, true] {
        for shift in 0..m {
            let candidate = CyclicMatch {
                shift,
                reversed,
                cost: 0.0,
            };
            let cost: f64 = (0..m)
                .map(|k| (a[k] - b[candidate.sigma(k, m)]).norm_squared())
                .sum();
            if cost < best.cost {
                best = CyclicMatch { cost, ..candidate };
            }
        }
    }
    Ok(best)
}

/// One target point per point of `template`, taken from `target` (any point count).
///
/// Both lines are parametrised by normalised arc length (`s_k` for template point `k`, starting at
/// its point 0). Template point `k` is sent to the target point at parameter `s_k + phi` (or
/// `phi - s_k` when the target runs the other way), so the template's own spacing is kept. For
/// loops, the direction and the continuous offset `phi` minimise `sum_k ||a_k - target(.)||²`: a
/// grid of `4 m` offsets per direction, refined by golden-section search around the best (kept only
/// if it lowers the cost, so identical lines map exactly onto themselves). Open lines keep their
/// ends (`phi = 0`) and take the better direction. O(m² log n) for loops of `m` template and `n`
/// target points.
///
/// # Errors
///
/// The [`FeatureLine::validate`] errors of either line, [`LinesError::ClosureMismatch`] unless
/// both are open or both closed, [`LinesError::Degenerate`] for a line of zero arc length.
pub fn line_targets(template: &FeatureLine, target: &FeatureLine) -> Result<Vec<Vec3>, LinesError> {
    template.validate()?;
    target.validate()?;
    if template.closed != target.closed {
        return Err(LinesError::ClosureMismatch {
            template: template.name.clone(),
            target: target.name.clone(),
            template_closed: template.closed,
        });
    }
    let curve = ArcCurve::new(target)?;
    let a = &template.points;
    let s = ArcCurve::new(template)?.params();
    // The target's points at the template's parameters shifted by `phi` (reversed or not), swept
    // in order, each lookup starting from the previous one's segment.
    let (curve, s) = (&curve, &s);
    let placed = move |reversed: bool, phi: f64| {
        let mut hint = 0;
        s.iter()
            .map(move |&sk| curve.at_near(if reversed { phi - sk } else { phi + sk }, &mut hint))
    };
    let place = |reversed: bool, phi: f64| -> Vec<Vec3> { placed(reversed, phi).collect() };
    let cost = |reversed: bool, phi: f64| -> f64 {
        placed(reversed, phi)
            .zip(a)
            .map(|(p, ak)| (ak - p).norm_squared())
            .sum()
    };
    if !template.closed {
        // Open: ends stay ends; forward maps s to s, reversed maps s to 1 - s.
        let (f, b) = (cost(false, 0.0), cost(true, 1.0));
        return Ok(if b < f {
            place(true, 1.0)
        } else {
            place(false, 0.0)
        });
    }
    let m = a.len();
    let grid = 4 * m;
    let mut best = (f64::INFINITY, false, 0.0);
    for reversed in [false, true] {
        for j in 0..grid {
            let phi = j as f64 / grid as f64;
            let c = cost(reversed, phi);
            if c < best.0 {
                best = (c, reversed, phi);
            }
        }
    }
    let (c0, reversed, phi0) = best;
    // Golden-section refinement within one grid step either side.
    let h = 1.0 / grid as f64;
    let (mut lo, mut hi) = (phi0 - h, phi0 + h);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (cost(reversed, x1), cost(reversed, x2));
    for _ in 0..60 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = cost(reversed, x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = cost(reversed, x2);
        }
    }
    let (phi, c) = if f1 < f2 { (x1, f1) } else { (x2, f2) };
    Ok(if c < c0 {
        place(reversed, phi)
    } else {
        place(reversed, phi0)
    })
}

/// A polyline parametrised by normalised arc length `u` in `[0, 1]` (taken modulo 1 for loops).
struct ArcCurve<'a> {
    points: &'a [Vec3],
    closed: bool,
    /// Cumulative arc length at each point, normalised so the whole curve has length 1.
    cumulative: Vec<f64>,
}

impl<'a> ArcCurve<'a> {
    fn new(line: &'a FeatureLine) -> Result<Self, LinesError> {
        let n = line.points.len();
        let segments = if line.closed { n } else { n - 1 };
        let mut cumulative = Vec::with_capacity(segments + 1);
        cumulative.push(0.0);
        let mut total = 0.0;
        for k in 0..segments {
            total += (line.points[(k + 1) % n] - line.points[k]).norm();
            cumulative.push(total);
        }
        if total.is_nan() || total <= 0.0 {
            return Err(LinesError::Degenerate {
                name: line.name.clone(),
                reason: "the line has zero length".into(),
            });
        }
        cumulative.iter_mut().for_each(|c| *c /= total);
        Ok(Self {
            points: &line.points,
            closed: line.closed,
            cumulative,
        })
    }

    /// The normalised arc-length parameter of each point.
    fn params(&self) -> Vec<f64> {
        self.cumulative[..self.points.len()].to_vec()
    }

    /// The point at parameter `u`. O(log n).
    #[cfg(test)]
    fn at(&self, u: f64) -> Vec3 {
        self.at_near(u, &mut 0)
    }

    /// The point at parameter `u` (as [`ArcCurve::at`]) starting from the segment `hint` (updated to the segment found): O(1)
    /// when `u` lies in it or a neighbour, as along a sweep of sorted parameters, else O(log n).
    /// The same point as [`ArcCurve::at`] whatever the hint.
    fn at_near(&self, u: f64, hint: &mut usize) -> Vec3 {
        let u = if self.closed {
            u.rem_euclid(1.0)
        } else {
            u.clamp(0.0, 1.0)
        };
        let n = self.points.len();
        let c = &self.cumulative;
        // The segment `k` that `at` finds: the last with `c[k] <= u`, within `0..=c.len() - 2`.
        let holds = |k: usize| c[k] <= u && (u < c[k + 1] || k + 2 == c.len());
        let k = [*hint, *hint + 1, hint.wrapping_sub(1)]
            .into_iter()
            .find(|&k| k < c.len() - 1 && holds(k))
            .unwrap_or_else(|| c.partition_point(|&x| x <= u).clamp(1, c.len() - 1) - 1);
        *hint = k;
        let (c0, c1) = (self.cumulative[k], self.cumulative[k + 1]);
        let t = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.0 };
        let (p, q) = (self.points[k], self.points[(k + 1) % n]);
        p + (q - p) * t
    }
}

#[cfg(test)]
mod tests {
    use super::ArcCurve;
    use crate::lines::FeatureLine;
    use crate::math::Vec3;

    /// A lookup started from any segment finds the point the binary search finds, bit for bit,
    /// on open and closed curves with repeated points (zero-length segments), at the ends and
    /// beyond them.
    #[test]
    fn a_hinted_lookup_finds_the_point_of_the_binary_search() {
        let points = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::new(0.5, 2.5, 1.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        for closed in [false, true] {
            let line = FeatureLine {
                name: "test".into(),
                points: points.clone(),
                closed,
                vertices: None,
            };
            let curve = ArcCurve::new(&line).expect("the line has length");
            let mut us: Vec<f64> = (-40..=80).map(|k| k as f64 / 37.0).collect();
            us.extend(curve.params());
            us.extend([0.0, 1.0, -1e-17, 1.0 + 1e-16]);
            for &u in &us {
                let exact = curve.at(u);
                for start in 0..curve.cumulative.len() + 2 {
                    let mut hint = start;
                    let near = curve.at_near(u, &mut hint);
                    assert_eq!(near, exact, "u = {u}, closed = {closed}, hint = {start}");
                    assert!(
                        hint + 1 < curve.cumulative.len(),
                        "segment {hint} out of range"
                    );
                }
            }
        }
    }
}
