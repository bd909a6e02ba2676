//! Evaluating the feature-line regressor: per-line chamfer distance (plain distances, in the
//! data's units) of the STM output, of the final prediction and of the untranslated template
//! (the baseline), per slot and overall, and the classifier's accuracy per category.
//!
//! The lines are those of each sample's true category (so the line metrics measure regression,
//! not classification); the template lines enter the network upsampled by a fixed factor.

use candle_core::{DType, Tensor};

use super::error::RegressError;
use super::model::RegressNet;
use super::training_set::{batch_of, by_category, check_samples, template_graph};
use super::training_set::{TemplatesByCategory, TrainSample};
use crate::lines::{chamfer, ChamferDistance, ChamferOptions};
use crate::math::Vec3;

/// The mean chamfer distance of one slot's lines.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SlotChamfer {
    /// The slot.
    pub slot: usize,
    /// Lines evaluated.
    pub lines: usize,
    /// The untranslated template's (the baseline).
    pub template: f64,
    /// The image-guided STM's output.
    pub stm: f64,
    /// The final prediction (the last crease regression block).
    pub prediction: f64,
    /// The mean circularity loss (Eq. 4, [`crate::lines::circularity_loss`]) of the predicted
    /// lines (NaN when none could be measured).
    pub circularity: f64,
    /// Predicted lines that do not wind exactly once about their centroid (the spiraling of the
    /// paper's Fig. 6), or whose plane is degenerate.
    pub not_single_loops: usize,
}

/// The classifier's accuracy on one category.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CategoryAccuracy {
    /// The category.
    pub category: usize,
    /// Its samples.
    pub samples: usize,
    /// Those classified as it.
    pub correct: usize,
}

impl CategoryAccuracy {
    /// `correct / samples`.
    pub fn accuracy(&self) -> f64 {
        self.correct as f64 / self.samples.max(1) as f64
    }
}

/// What [`evaluate`] measures. Chamfer distances are `mean_a d(a, B) + mean_b d(b, A)` with
/// plain (not squared) distances, in the data's units, averaged over lines.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RegressEval {
    /// Per slot, ascending.
    pub slots: Vec<SlotChamfer>,
    /// Lines evaluated in all.
    pub lines: usize,
    /// The untranslated template over all lines.
    pub template: f64,
    /// The STM output over all lines.
    pub stm: f64,
    /// The prediction over all lines.
    pub prediction: f64,
    /// The mean circularity loss of the predicted lines over all lines.
    pub circularity: f64,
    /// The predicted lines that do not wind exactly once (their count is `loops.len()`):
    /// `(sample, slot, winding)`, the sample's position in the samples given,
    /// the winding number NaN where the line's plane is degenerate.
    pub loops: Vec<(usize, usize, f64)>,
    /// Per category present in the samples, ascending.
    pub categories: Vec<CategoryAccuracy>,
}

fn points_of(t: &Tensor) -> Result<Vec<Vec3>, RegressError> {
    let v = t.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
    Ok(v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect())
}

/// Evaluates `net` on `samples` (batches of up to `batch` images of one category), the
/// template lines upsampled by `upsample` (1: as given).
///
/// # Errors
/// The sample errors of [`super::train::train`], [`RegressError::Train`] for a zero batch, and
/// the errors of [`RegressNet::forward`]; [`RegressError::Loss`] when a chamfer distance cannot
/// be computed.
pub fn evaluate(
    net: &RegressNet,
    samples: &[TrainSample],
    templates: &TemplatesByCategory,
    upsample: usize,
    batch: usize,
) -> Result<RegressEval, RegressError> {
    if batch == 0 {
        return Err(RegressError::Train("evaluation batch 0".into()));
    }
    let checked = check_samples(net, samples, templates)?;
    let all: Vec<usize> = (0..checked.len()).collect();
    let options = ChamferOptions {
        distance: ChamferDistance::Euclidean,
        ..ChamferOptions::default()
    };
    let dist = |a: &[Vec3], b: &[Vec3]| {
        chamfer(a, b, &options)
            .map(|c| c.value)
            .map_err(|e| RegressError::Loss(e.to_string()))
    };
    let mut slots: std::collections::BTreeMap<usize, SlotChamfer> = Default::default();
    let mut accuracy: std::collections::BTreeMap<usize, CategoryAccuracy> = Default::default();
    let mut loops = Vec::new();
    for (category, group) in by_category(&checked, &all) {
        let lines = template_graph(&templates[category], upsample, net.config.slots)?;
        let base = points_of(&lines.points)?;
        for chunk in group.chunks(batch) {
            let (images, cameras) = batch_of(&checked, chunk)?;
            let out = net.forward(&images, &cameras, &lines, false)?;
            let guesses = out.logits.argmax(1)?.to_vec1::<u32>()?;
            let acc = accuracy.entry(category).or_insert(CategoryAccuracy {
                category,
                samples: 0,
                correct: 0,
            });
            acc.samples += chunk.len();
            acc.correct += guesses.iter().filter(|&&g| g as usize == category).count();
            let stm = out.stm.to_dtype(DType::F32)?;
            let pred = out.prediction().to_dtype(DType::F32)?;
            for (j, &i) in chunk.iter().enumerate() {
                let (s, p) = (points_of(&stm.get(j)?)?, points_of(&pred.get(j)?)?);
                for (span, truth) in lines.spans.iter().zip(&checked[i].targets) {
                    let r = span.range.clone();
                    let e = slots.entry(span.slot).or_insert(SlotChamfer {
                        slot: span.slot,
                        lines: 0,
                        template: 0.0,
                        stm: 0.0,
                        prediction: 0.0,
                        circularity: 0.0,
                        not_single_loops: 0,
                    });
                    e.lines += 1;
                    match crate::lines::circularity_loss(&p[r.clone()]) {
                        Ok(c) if (c.winding() - 1.0).abs() < 0.5 => e.circularity += c.value,
                        Ok(c) => {
                            e.circularity += c.value;
                            e.not_single_loops += 1;
                            loops.push((i, span.slot, c.winding()));
                        }
                        Err(_) => {
                            e.circularity = f64::NAN;
                            e.not_single_loops += 1;
                            loops.push((i, span.slot, f64::NAN));
                        }
                    }
                    e.template += dist(&base[r.clone()], &truth.points)?;
                    e.stm += dist(&s[r.clone()], &truth.points)?;
                    e.prediction += dist(&p[r], &truth.points)?;
                }
            }
        }
    }
    let lines: usize = slots.values().map(|s| s.lines).sum();
    let sum = |f: fn(&SlotChamfer) -> f64| slots.values().map(f).sum::<f64>() / lines as f64;
    let (template, stm, prediction) = (sum(|s| s.template), sum(|s| s.stm), sum(|s| s.prediction));
    let circularity = sum(|s| s.circularity);
    let slots = slots
        .into_values()
        .map(|mut s| {
            let k = s.lines as f64;
            s.template /= k;
            s.stm /= k;
            s.prediction /= k;
            s.circularity /= k;
            s
        })
        .collect();
    Ok(RegressEval {
        slots,
        lines,
        template,
        stm,
        prediction,
        circularity,
        loops,
        categories: accuracy.into_values().collect(),
    })
}
