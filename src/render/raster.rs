//! The rasterizer: a colour buffer with a depth buffer, filled triangles and anti-aliased strokes.
//!
//! Coordinates are pixels: x right, y down, pixel `(i, j)` covers `[i, i+1) x [j, j+1)` and is
//! sampled at its centre `(i + 0.5, j + 0.5)`. Depth is in scene units and grows toward the camera,
//! so the nearest surface has the largest depth.

/// A screen-space vertex: `[x px, y px, depth]`.
pub(super) type ScreenPoint = [f64; 3];

/// Colour and depth buffers of one image.
pub(super) struct Canvas {
    pub width: usize,
    pub height: usize,
    /// RGB bytes, row-major from the top-left, 3 per pixel.
    pub rgb: Vec<u8>,
    /// Depth of the nearest triangle per pixel; `-inf` where none was drawn.
    pub depth: Vec<f64>,
}

/// Signed double area of `(a, b, p)` in screen space.
#[inline(always)]
fn edge(a: &ScreenPoint, b: &ScreenPoint, p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// The pixel indices whose centres can lie in `[lo, hi]`, clipped to `0..n`; `None` when empty
/// (also for NaN bounds).
#[inline]
fn span(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
    let a = (lo - 0.5).ceil().max(0.0);
    let b = (hi - 0.5).floor().min(n as f64 - 1.0);
    (a <= b).then_some((a as usize, b as usize))
}

/// Rasterizes one triangle into a `width x height` depth buffer with the nearest-wins test: for
/// every pixel whose centre lies in the triangle (barycentric tolerance 1e-9, so shared edges leave
/// no pinholes) and whose interpolated depth beats `depth`, writes that depth and calls
/// `on_pixel(index, [w0, w1, w2])` with the pixel's row-major index and its screen-space
/// barycentric weights. Edge-on triangles (screen area below 1e-12 px²) and NaN corners draw
/// nothing.
pub(super) fn rasterize(
    width: usize,
    height: usize,
    depth: &mut [f64],
    v: &[ScreenPoint; 3],
    mut on_pixel: impl FnMut(usize, [f64; 3]),
) {
    let [a, b, c] = v;
    let area = edge(a, b, [c[0], c[1]]);
    // Also rejects NaN.
    if area.is_nan() || area.abs() <= 1e-12 {
        return;
    }
    let inv = 1.0 / area;
    let Some((x0, x1)) = span(a[0].min(b[0]).min(c[0]), a[0].max(b[0]).max(c[0]), width) else {
        return;
    };
    let Some((y0, y1)) = span(a[1].min(b[1]).min(c[1]), a[1].max(b[1]).max(c[1]), height) else {
        return;
    };
    // Tolerance on barycentric coordinates so that shared edges leave no pinholes.
    const EPS: f64 = -1e-9;
    for j in y0..=y1 {
        let py = j as f64 + 0.5;
        let row = j * width;
        for i in x0..=x1 {
            let p = [i as f64 + 0.5, py];
            let w0 = edge(b, c, p) * inv;
            let w1 = edge(c, a, p) * inv;
            let w2 = edge(a, b, p) * inv;
            if w0 < EPS || w1 < EPS || w2 < EPS {
                continue;
            }
            let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
            let k = row + i;
            if z <= depth[k] {
                continue;
            }
            depth[k] = z;
            on_pixel(k, [w0, w1, w2]);
        }
    }
}

impl Canvas {
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Self {
            width,
            height,
            rgb: background.repeat(width * height),
            depth: vec![f64::NEG_INFINITY; width * height],
        }
    }

    /// Fills a triangle with the nearest-wins depth test, interpolating the corner colours
    /// (`0.0..=255.0` per channel) linearly; edge-on triangles (screen area below 1e-12 px²) are
    /// skipped.
    pub fn fill_triangle(&mut self, v: &[ScreenPoint; 3], rgb: &[[f32; 3]; 3]) {
        let flat = rgb[0] == rgb[1] && rgb[1] == rgb[2];
        let out_rgb = &mut self.rgb;
        rasterize(
            self.width,
            self.height,
            &mut self.depth,
            v,
            |k, [w0, w1, w2]| {
                let out = &mut out_rgb[3 * k..3 * k + 3];
                if flat {
                    for ch in 0..3 {
                        out[ch] = rgb[0][ch].round().clamp(0.0, 255.0) as u8;
                    }
                } else {
                    let (w0, w1, w2) = (w0 as f32, w1 as f32, w2 as f32);
                    for ch in 0..3 {
                        let value = w0 * rgb[0][ch] + w1 * rgb[1][ch] + w2 * rgb[2][ch];
                        out[ch] = value.round().clamp(0.0, 255.0) as u8;
                    }
                }
            },
        );
    }

    /// Draws segments (a one-point segment `(p, p)` is a dot) of `width` pixels with round caps and a
    /// one-pixel anti-aliased rim, in `color`. A pixel is drawn where the depth at the closest point of
    /// the segment plus `bias` (scene units) reaches the depth buffer; strokes do not write depth.
    /// Where segments of one call overlap, the pixel gets the largest coverage once (no darker
    /// joints).
    pub fn stroke(
        &mut self,
        segments: impl Iterator<Item = (ScreenPoint, ScreenPoint)>,
        width: f64,
        bias: f64,
        color: [u8; 3],
    ) {
        let half = 0.5 * width;
        let reach = half + 0.5;
        let mut hits: Vec<(usize, f32)> = Vec::new();
        for (a, b) in segments {
            let Some((x0, x1)) = span(a[0].min(b[0]) - reach, a[0].max(b[0]) + reach, self.width)
            else {
                continue;
            };
            let Some((y0, y1)) = span(a[1].min(b[1]) - reach, a[1].max(b[1]) + reach, self.height)
            else {
                continue;
            };
            let d = [b[0] - a[0], b[1] - a[1]];
            let len2 = d[0] * d[0] + d[1] * d[1];
            for j in y0..=y1 {
                let py = j as f64 + 0.5;
                for i in x0..=x1 {
                    let px = i as f64 + 0.5;
                    let (rx, ry) = (px - a[0], py - a[1]);
                    let t = if len2 > 0.0 {
                        ((rx * d[0] + ry * d[1]) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (ex, ey) = (rx - t * d[0], ry - t * d[1]);
                    let coverage = (reach - (ex * ex + ey * ey).sqrt()).min(1.0);
                    if coverage.is_nan() || coverage <= 0.0 {
                        continue;
                    }
                    let k = j * self.width + i;
                    let z = a[2] + t * (b[2] - a[2]);
                    if z + bias >= self.depth[k] {
                        hits.push((k, coverage as f32));
                    }
                }
            }
        }
        hits.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(y.1.total_cmp(&x.1)));
        hits.dedup_by_key(|h| h.0);
        for (k, coverage) in hits {
            let out = &mut self.rgb[3 * k..3 * k + 3];
            for ch in 0..3 {
                let mixed = f32::from(out[ch]) * (1.0 - coverage) + f32::from(color[ch]) * coverage;
                out[ch] = mixed.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}
