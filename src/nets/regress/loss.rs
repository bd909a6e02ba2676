//! The training losses of the feature-line regressor (DARTs supplementary section 3.1) inside
//! candle's autograd.
//!
//! The line losses are the [`crate::lines`] module's, with their analytic gradients; they are not
//! re-implemented in tensor operations. [`line_losses`] reads the predicted points, calls
//! [`chamfer()`], [`edge_loss`] and [`circularity_loss`] for each requested term, and returns a
//! scalar tensor made by a custom op ([`candle_core::CustomOp1`]) on the points: its forward value
//! is the weighted sum of the terms, its backward hands the weighted sum of their gradients
//! (scaled by the incoming gradient) to the points. Both are computed once, when the op is built.
//!
//! [`regress_loss`] assembles the objective of a batch (Eq. 3-5):
//! `w_ce Σ_X (L_chamfer(F_g, X) + λ L_edge(X)) + w_circ Σ_X L_circ(X) + w_class CE(logits, y)`
//! over the outputs `X` of the image-guided STM and of every crease regression block, averaged
//! over the batch.

use std::ops::Range;

use candle_core::{CpuStorage, DType, Device, Layout, Shape, Tensor};

use super::error::RegressError;
use super::graph::TemplateLines;
use super::model::RegressOutput;
use crate::lines::{chamfer, circularity_loss, edge_loss, ChamferOptions, LinesError, Reduction};
use crate::math::Vec3;

/// One loss of one predicted line.
#[derive(Clone, Debug, PartialEq)]
pub enum LineTerm {
    /// The squared, per-direction-averaged chamfer distance to these target points (the
    /// [`ChamferOptions`] default, Pixel2Mesh's training loss); squared data units.
    Chamfer(Vec<Vec3>),
    /// The mean squared segment length ([`edge_loss`] with [`Reduction::Mean`]); squared data
    /// units.
    Edge {
        /// Whether the line is a loop (its closing segment counts).
        closed: bool,
    },
    /// The circularity loss of a loop (Eq. 4, [`circularity_loss`]); radians².
    Circularity,
}

/// A [`LineTerm`] of the rows `range` of batch item `batch`, with its weight.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightedTerm {
    /// The batch item.
    pub batch: usize,
    /// The line's vertices in the stacked order.
    pub range: Range<usize>,
    /// The loss.
    pub term: LineTerm,
    /// Its weight in the sum.
    pub weight: f64,
}

/// The result of [`line_losses`].
#[derive(Debug)]
pub struct LineLosses {
    /// The scalar `Σ weight · value` (of the points' dtype: f64 for f64 points, f32 otherwise),
    /// differentiable in the points.
    pub loss: Tensor,
    /// Each term's unweighted value, in the order given.
    pub values: Vec<f64>,
}

/// The custom op carrying the `lines` module's value and gradient into candle's graph.
struct AnalyticLoss {
    value: f64,
    /// `d value / d points`, the points' shape and dtype.
    grad: Tensor,
}

impl candle_core::CustomOp1 for AnalyticLoss {
    fn name(&self) -> &'static str {
        "darts-line-losses"
    }

    fn cpu_fwd(
        &self,
        storage: &CpuStorage,
        _layout: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let value = match storage {
            CpuStorage::F64(_) => CpuStorage::F64(vec![self.value]),
            _ => CpuStorage::F32(vec![self.value as f32]),
        };
        Ok((value, Shape::from(())))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(self.grad.broadcast_mul(grad_res)?))
    }
}

/// The weighted sum of `terms` on `points` `[B, N, 3]` (f32 or f64), as a scalar tensor whose gradient
/// in `points` is the `lines` module's analytic gradient.
///
/// # Errors
/// [`RegressError::Loss`] when a term's rows are outside `points` or a loss rejects its line
/// (too few points, non-finite, a degenerate loop for the circularity), [`RegressError::Nets`]
/// when `points` is not `[B, N, 3]`.
pub fn line_losses(points: &Tensor, terms: &[WeightedTerm]) -> Result<LineLosses, RegressError> {
    let (b, n, three) = points.dims3()?;
    if three != 3 {
        return Err(RegressError::Loss(format!(
            "points are {:?}, not [B, N, 3]",
            points.dims()
        )));
    }
    let flat = points
        .to_dtype(DType::F64)?
        .flatten_all()?
        .to_vec1::<f64>()?;
    let all: Vec<Vec3> = flat
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    let mut grad = vec![0f64; b * n * 3];
    let mut values = Vec::with_capacity(terms.len());
    let mut total = 0.0;
    for (k, t) in terms.iter().enumerate() {
        if t.batch >= b || t.range.end > n || t.range.is_empty() {
            return Err(RegressError::Loss(format!(
                "term {k}: rows {:?} of item {} are outside [{b}, {n}, 3]",
                t.range, t.batch
            )));
        }
        let offset = t.batch * n + t.range.start;
        let line = &all[offset..offset + t.range.len()];
        let lines_error = |e: LinesError| RegressError::Loss(format!("term {k}: {e}"));
        let (value, g) = match &t.term {
            LineTerm::Chamfer(target) => {
                let c = chamfer(line, target, &ChamferOptions::default()).map_err(lines_error)?;
                (c.value, c.grad_a)
            }
            LineTerm::Edge { closed } => {
                let e = edge_loss(line, *closed, Reduction::Mean).map_err(lines_error)?;
                (e.value, e.grad)
            }
            LineTerm::Circularity => {
                let c = circularity_loss(line).map_err(lines_error)?;
                (c.value, c.grad)
            }
        };
        values.push(value);
        total += t.weight * value;
        for (i, gi) in g.iter().enumerate() {
            for (d, x) in gi.iter().enumerate() {
                grad[(offset + i) * 3 + d] += t.weight * x;
            }
        }
    }
    let grad = Tensor::from_vec(grad, (b, n, 3), &Device::Cpu)?.to_dtype(points.dtype())?;
    let op = AnalyticLoss { value: total, grad };
    Ok(LineLosses {
        loss: points.apply_op1(op)?,
        values,
    })
}

/// The weights of the objective (Eq. 3-5).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossWeights {
    /// `λ`, the edge term's weight inside Eq. 3 (paper: 0.2).
    pub lambda_edge: f64,
    /// `w_ce`, the weight of Eq. 3's chamfer-and-edge sum in Eq. 5 (paper: 5).
    pub w_ce: f64,
    /// `w_circ`, the circularity weight (paper: 1 for the first five epochs, then 0).
    pub w_circ: f64,
    /// The weight of the classifier's cross-entropy. The paper does not state one; darts uses 20:
    /// the chamfer terms are squared decimetres summed over the STM, every block and every line,
    /// weighted 5, and with weight 1 the shared backbone barely learns to tell categories apart
    /// (33% held-out accuracy after 300 steps with 20, 14% with 1, on 64 x 64 images).
    pub w_class: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            lambda_edge: 0.2,
            w_ce: 5.0,
            w_circ: 1.0,
            w_class: 20.0,
        }
    }
}

/// The terms of one batch's objective, each averaged over the batch and summed over the
/// outputs (STM and every block) and lines, unweighted.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LossTerms {
    /// The weighted total (Eq. 5 plus the classification term).
    pub total: f64,
    /// `Σ_X L_chamfer`, squared data units.
    pub chamfer: f64,
    /// `Σ_X L_edge`, squared data units.
    pub edge: f64,
    /// `Σ_X L_circ` (0 when `w_circ` is 0: then it is not computed).
    pub circularity: f64,
    /// The classifier's cross-entropy.
    pub classification: f64,
}

/// The objective of a batch: `out` of a forward pass on `lines`, `targets[b][i]` the ground-truth
/// points of line `i` (in `lines.spans` order) of item `b`, `categories[b]` its category.
///
/// # Errors
/// [`RegressError::Loss`] when the targets do not match the batch and lines, or a line loss
/// rejects its input; [`RegressError::Nets`] when a tensor operation fails.
pub fn regress_loss(
    out: &RegressOutput,
    lines: &TemplateLines,
    targets: &[Vec<Vec<Vec3>>],
    categories: &[usize],
    weights: &LossWeights,
) -> Result<(Tensor, LossTerms), RegressError> {
    let b = out.stm.dim(0)?;
    if targets.len() != b || categories.len() != b {
        return Err(RegressError::Loss(format!(
            "{} target sets and {} categories for a batch of {b}",
            targets.len(),
            categories.len()
        )));
    }
    let per_item = 1.0 / b as f64;
    let mut terms = Vec::new();
    for (item, lines_of_item) in targets.iter().enumerate() {
        if lines_of_item.len() != lines.spans.len() {
            return Err(RegressError::Loss(format!(
                "item {item}: {} target lines for {} template lines",
                lines_of_item.len(),
                lines.spans.len()
            )));
        }
        for (span, target) in lines.spans.iter().zip(lines_of_item) {
            let at = |term, weight| WeightedTerm {
                batch: item,
                range: span.range.clone(),
                term,
                weight: weight * per_item,
            };
            terms.push(at(LineTerm::Chamfer(target.clone()), weights.w_ce));
            let edge = LineTerm::Edge {
                closed: span.closed,
            };
            terms.push(at(edge, weights.w_ce * weights.lambda_edge));
            if span.closed && weights.w_circ != 0.0 {
                terms.push(at(LineTerm::Circularity, weights.w_circ));
            }
        }
    }
    let mut sums = LossTerms::default();
    let mut loss: Option<Tensor> = None;
    for x in std::iter::once(&out.stm).chain(&out.blocks) {
        let l = line_losses(x, &terms)?;
        for (t, v) in terms.iter().zip(&l.values) {
            let slot = match t.term {
                LineTerm::Chamfer(_) => &mut sums.chamfer,
                LineTerm::Edge { .. } => &mut sums.edge,
                LineTerm::Circularity => &mut sums.circularity,
            };
            *slot += v * per_item;
        }
        loss = Some(match loss {
            Some(acc) => (acc + l.loss)?,
            None => l.loss,
        });
    }
    let labels: Vec<u32> = categories.iter().map(|&c| c as u32).collect();
    let labels = Tensor::from_vec(labels, b, &Device::Cpu)?;
    let ce = candle_nn::loss::cross_entropy(&out.logits, &labels)?;
    sums.classification = f64::from(ce.to_scalar::<f32>()?);
    let ce = (ce * weights.w_class)?;
    let loss = match loss {
        Some(l) => (l + ce)?,
        None => ce,
    };
    sums.total = f64::from(loss.to_scalar::<f32>()?);
    Ok((loss, sums))
}
