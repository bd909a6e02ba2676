//! The template's feature lines as one graph: every line's vertices stacked, each line a cycle
//! (a closed loop) or a path (an open polyline), and the neighbour lists a graph convolution sums.

use std::ops::Range;

use candle_core::{Device, Tensor};

use super::error::RegressError;
use crate::lines::FeatureLine;

/// One line of the stacked graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LineSpan {
    /// Its slot (which image-guided STM moves it), in `0..slots`.
    pub slot: usize,
    /// Its vertices in the stacked order.
    pub range: Range<usize>,
    /// A loop (last vertex joined to the first) or an open polyline.
    pub closed: bool,
}

/// The template lines a forward pass moves: stacked positions, their spans and the graph.
#[derive(Clone, Debug)]
pub struct TemplateLines {
    /// The lines, in stacked order.
    pub spans: Vec<LineSpan>,
    /// Stacked vertex positions `[N, 3]` (f32).
    pub points: Tensor,
    /// Previous neighbour of each vertex `[N]` (u32; the vertex itself when it has none).
    pub prev: Tensor,
    /// Next neighbour of each vertex `[N]` (u32; the vertex itself when it has none).
    pub next: Tensor,
    /// `[N, 1]`: 1 where the vertex has a previous neighbour, 0 at an open line's start.
    pub has_prev: Tensor,
    /// `[N, 1]`: 1 where the vertex has a next neighbour, 0 at an open line's end.
    pub has_next: Tensor,
}

impl TemplateLines {
    /// The graph of `lines`, each `(slot, line)`, for a network of `slots` slots.
    ///
    /// # Errors
    /// [`RegressError::Lines`] when there is no line, a slot is out of range or used twice, or a
    /// line is invalid (too few points, a non-finite coordinate).
    pub fn new(lines: &[(usize, &FeatureLine)], slots: usize) -> Result<Self, RegressError> {
        let bad = |m: String| RegressError::Lines(m);
        if lines.is_empty() {
            return Err(bad("no line given".into()));
        }
        let mut spans = Vec::with_capacity(lines.len());
        let mut points: Vec<f32> = Vec::new();
        let mut used = vec![false; slots];
        for &(slot, line) in lines {
            line.validate()
                .map_err(|e| bad(format!("line `{}`: {e}", line.name)))?;
            match used.get_mut(slot) {
                None => {
                    return Err(bad(format!(
                        "line `{}`: slot {slot} is not in 0..{slots}",
                        line.name
                    )))
                }
                Some(true) => {
                    return Err(bad(format!(
                        "line `{}`: slot {slot} is given twice",
                        line.name
                    )))
                }
                Some(u) => *u = true,
            }
            let start = points.len() / 3;
            points.extend(
                line.points
                    .iter()
                    .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]),
            );
            spans.push(LineSpan {
                slot,
                range: start..start + line.points.len(),
                closed: line.closed,
            });
        }
        Self::from_parts(spans, points)
    }

    /// The graph of `spans` over the stacked positions `points` (`3 N` values, row major).
    fn from_parts(spans: Vec<LineSpan>, points: Vec<f32>) -> Result<Self, RegressError> {
        let n = points.len() / 3;
        let (mut prev, mut next) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut has_prev, mut has_next) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for s in &spans {
            let (a, b) = (s.range.start, s.range.end);
            for i in a..b {
                let (p, hp) = match (i > a, s.closed) {
                    (true, _) => (i - 1, 1.0),
                    (false, true) => (b - 1, 1.0),
                    (false, false) => (i, 0.0),
                };
                let (q, hq) = match (i + 1 < b, s.closed) {
                    (true, _) => (i + 1, 1.0),
                    (false, true) => (a, 1.0),
                    (false, false) => (i, 0.0),
                };
                prev.push(p as u32);
                next.push(q as u32);
                has_prev.push(hp as f32);
                has_next.push(hq as f32);
            }
        }
        let cpu = &Device::Cpu;
        Ok(Self {
            spans,
            points: Tensor::from_vec(points, (n, 3), cpu)?,
            prev: Tensor::from_vec(prev, n, cpu)?,
            next: Tensor::from_vec(next, n, cpu)?,
            has_prev: Tensor::from_vec(has_prev, (n, 1), cpu)?,
            has_next: Tensor::from_vec(has_next, (n, 1), cpu)?,
        })
    }

    /// The number of stacked vertices.
    pub fn n_vertices(&self) -> usize {
        self.spans.last().map_or(0, |s| s.range.end)
    }

    /// `Σ_{j ∈ N(i)} x_j` for `x` `[B, N, C]`: the sum over each vertex's line neighbours.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `x` does not have `N` rows on axis 1.
    pub fn neighbour_sum(&self, x: &Tensor) -> Result<Tensor, RegressError> {
        let p = x
            .index_select(&self.prev, 1)?
            .broadcast_mul(&self.has_prev)?;
        let q = x
            .index_select(&self.next, 1)?
            .broadcast_mul(&self.has_next)?;
        Ok((p + q)?)
    }

    /// Each line's rows of `x` `[B, N, C]`, with its span.
    pub fn per_line<'a>(
        &'a self,
        x: &'a Tensor,
    ) -> impl Iterator<Item = Result<(&'a LineSpan, Tensor), RegressError>> + 'a {
        self.spans
            .iter()
            .map(move |s| Ok((s, x.narrow(1, s.range.start, s.range.len())?)))
    }
}
