//! Exact Euclidean distance transforms (Felzenszwalb-Huttenlocher 2012) of masks, and bilinear
//! sampling of the resulting fields.

use rayon::prelude::*;

use super::{CameraError, Grid, Mask};

/// A scalar field on the pixel [`Grid`] (the same as a [`Mask`]'s), in pixels: value `(i, j)`
/// belongs to the pixel centre `(u, v) = (i, j)`.
pub type DistanceField = Grid<f64>;

impl DistanceField {
    /// The bilinear interpolant of the pixel-centre values at `(u, v)` and its exact partial
    /// derivatives: `(value, d/du, d/dv)`. O(1).
    ///
    /// Positions outside `[0, width - 1] x [0, height - 1]` are clamped onto it (the field is
    /// continued constantly beyond the outermost pixel centres), and the derivative across a
    /// clamped direction is 0. On a cell boundary (integer `u` or `v`) the derivative is the one
    /// of the cell to the right / below (the left / upper one at the last centre).
    ///
    /// # Errors
    ///
    /// [`CameraError::NonFiniteSample`] for a NaN or infinite position.
    pub fn bilinear(&self, u: f64, v: f64) -> Result<(f64, f64, f64), CameraError> {
        if !u.is_finite() || !v.is_finite() {
            return Err(CameraError::NonFiniteSample { u, v });
        }
        let (i0, s, du_active) = cell(u, self.width);
        let (j0, t, dv_active) = cell(v, self.height);
        let i1 = (i0 + 1).min(self.width as usize - 1);
        let j1 = (j0 + 1).min(self.height as usize - 1);
        let w = self.width as usize;
        let f = |i: usize, j: usize| self.values[j * w + i];
        let (f00, f10, f01, f11) = (f(i0, j0), f(i1, j0), f(i0, j1), f(i1, j1));
        let value = (1.0 - t) * ((1.0 - s) * f00 + s * f10) + t * ((1.0 - s) * f01 + s * f11);
        let du = if du_active {
            (1.0 - t) * (f10 - f00) + t * (f11 - f01)
        } else {
            0.0
        };
        let dv = if dv_active {
            (1.0 - s) * (f01 - f00) + s * (f11 - f10)
        } else {
            0.0
        };
        Ok((value, du, dv))
    }
}

/// The cell of coordinate `x` on a grid of `n >= 1` centres: first index, fraction in `[0, 1]`,
/// and whether `x` lies within `[0, n - 1]` (so the interpolant varies with it).
fn cell(x: f64, n: u32) -> (usize, f64, bool) {
    let last = f64::from(n - 1);
    let inside = (0.0..=last).contains(&x);
    let clamped = x.clamp(0.0, last);
    let i0 = (clamped.floor() as usize).min((n as usize).saturating_sub(2));
    (i0, clamped - i0 as f64, inside && n > 1)
}

impl Mask {
    /// Distance from each pixel centre to the nearest **foreground** pixel centre, in pixels; 0 on
    /// the foreground. Exact (Felzenszwalb-Huttenlocher: a 1D lower envelope of parabolas per row,
    /// then per column), O(width x height), parallel over rows and columns.
    ///
    /// # Errors
    ///
    /// [`CameraError::NoPixels`] when the mask has no foreground pixel.
    pub fn outside_distance(&self) -> Result<DistanceField, CameraError> {
        self.distance_to(true, "foreground")
    }

    /// Distance from each pixel centre to the nearest **background** pixel centre, in pixels; 0 on
    /// the background. As [`Self::outside_distance`] for the complement.
    ///
    /// # Errors
    ///
    /// [`CameraError::NoPixels`] when the mask has no background pixel.
    pub fn inside_distance(&self) -> Result<DistanceField, CameraError> {
        self.distance_to(false, "background")
    }

    /// The signed distance field `outside - inside`: positive on the background (distance to the
    /// silhouette), negative on the foreground. Its zero level is not sampled: background pixels
    /// have values >= 1 and foreground pixels <= -1, and compared with the distance to the
    /// continuous outline it is biased outward (inward) by at most ~0.71 px (half a pixel
    /// diagonal).
    ///
    /// # Errors
    ///
    /// [`CameraError::NoPixels`] unless the mask has both foreground and background pixels.
    pub fn signed_distance(&self) -> Result<DistanceField, CameraError> {
        let outside = self.outside_distance()?;
        let inside = self.inside_distance()?;
        Ok(DistanceField {
            width: self.width(),
            height: self.height(),
            values: outside
                .values
                .iter()
                .zip(&inside.values)
                .map(|(o, i)| o - i)
                .collect(),
        })
    }

    /// Euclidean distance to the nearest pixel whose value is `class`.
    fn distance_to(&self, class: bool, name: &'static str) -> Result<DistanceField, CameraError> {
        if !self.as_slice().contains(&class) {
            return Err(CameraError::NoPixels { class: name });
        }
        let (w, h) = (self.width() as usize, self.height() as usize);
        let mut squared: Vec<f64> = self
            .as_slice()
            .iter()
            .map(|&p| if p == class { 0.0 } else { f64::INFINITY })
            .collect();
        // Rows.
        squared
            .par_chunks_mut(w)
            .for_each_init(|| Envelope::new(w), |env, row| env.transform(row));
        // Columns, through a transposed copy. Every column now has a finite entry: a row holding
        // a site has finite values in every column.
        let mut columns: Vec<f64> = (0..w * h).map(|k| squared[(k % h) * w + k / h]).collect();
        columns
            .par_chunks_mut(h)
            .for_each_init(|| Envelope::new(h), |env, column| env.transform(column));
        let values = (0..w * h)
            .map(|k| columns[(k % w) * h + k / w].sqrt())
            .collect();
        Ok(DistanceField {
            width: self.width(),
            height: self.height(),
            values,
        })
    }
}

/// Scratch of the 1D squared distance transform `d(q) = min_p (q - p)^2 + f(p)`: the lower
/// envelope of the parabolas rooted at the finite entries of `f`.
struct Envelope {
    /// Output buffer.
    out: Vec<f64>,
    /// Roots of the parabolas of the envelope, left to right.
    roots: Vec<usize>,
    /// `bounds[k]` is where parabola `k` starts to be the lowest.
    bounds: Vec<f64>,
}

impl Envelope {
    fn new(n: usize) -> Self {
        Self {
            out: vec![0.0; n],
            roots: Vec::with_capacity(n),
            bounds: Vec::with_capacity(n),
        }
    }

    /// Replaces `f` by its 1D squared distance transform. Infinite entries are not sites; if all
    /// are infinite `f` is left as it is. O(n).
    fn transform(&mut self, f: &mut [f64]) {
        self.roots.clear();
        self.bounds.clear();
        for (q, &fq) in f.iter().enumerate() {
            if fq.is_infinite() {
                continue;
            }
            let qf = q as f64;
            loop {
                let Some(&p) = self.roots.last() else {
                    self.roots.push(q);
                    self.bounds.push(f64::NEG_INFINITY);
                    break;
                };
                let pf = p as f64;
                // Where the parabolas rooted at p and q intersect.
                let s = ((fq + qf * qf) - (f[p] + pf * pf)) / (2.0 * (qf - pf));
                if s <= *self.bounds.last().expect("bounds has one entry per root") {
                    self.roots.pop();
                    self.bounds.pop();
                } else {
                    self.roots.push(q);
                    self.bounds.push(s);
                    break;
                }
            }
        }
        if self.roots.is_empty() {
            return;
        }
        let mut k = 0;
        for (q, out) in self.out[..f.len()].iter_mut().enumerate() {
            let qf = q as f64;
            while k + 1 < self.roots.len() && self.bounds[k + 1] < qf {
                k += 1;
            }
            let p = self.roots[k];
            *out = (qf - p as f64).powi(2) + f[p];
        }
        f.copy_from_slice(&self.out[..f.len()]);
    }
}
