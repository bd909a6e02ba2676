//! A training or evaluation sample of the feature-line regressor (an image, its camera, its
//! category and its ground-truth lines) and its checks against a network and the templates.

use candle_core::{DType, Tensor};

use super::error::RegressError;
use super::graph::TemplateLines;
use super::model::RegressNet;
use crate::camera::Camera;
use crate::lines::FeatureLine;
use crate::math::Vec3;

/// One image with what the network should find in it.
#[derive(Clone, Debug)]
pub struct TrainSample {
    /// The image `[channels, height, width]`, f32 in `[0, 1]`.
    pub image: Tensor,
    /// The camera it was taken with.
    pub camera: Camera,
    /// The garment category (the classifier's target, and the template whose lines are moved).
    pub category: usize,
    /// The ground-truth lines, each with its slot: one for each line of the category's template.
    pub targets: Vec<(usize, FeatureLine)>,
}

/// The template lines of each category, `(slot, line)`: index = category; an empty list for a
/// category without a template.
pub type TemplatesByCategory = [Vec<(usize, FeatureLine)>];

/// A checked sample: its image as f32, its targets in its template's line order.
pub(crate) struct Checked<'a> {
    pub image: Tensor,
    pub camera: &'a Camera,
    pub category: usize,
    /// The ground-truth line of each template line, in the template's order.
    pub targets: Vec<&'a FeatureLine>,
}

/// `template` upsampled by `factor` (1: as given) as the network's graph.
///
/// # Errors
/// [`RegressError::Lines`] as [`TemplateLines::new`].
pub(crate) fn template_graph(
    template: &[(usize, FeatureLine)],
    factor: usize,
    slots: usize,
) -> Result<TemplateLines, RegressError> {
    let up: Vec<(usize, FeatureLine)> = template
        .iter()
        .map(|(s, l)| (*s, l.upsample(factor)))
        .collect();
    let refs: Vec<(usize, &FeatureLine)> = up.iter().map(|(s, l)| (*s, l)).collect();
    TemplateLines::new(&refs, slots)
}

/// The points of `line` upsampled by `factor`.
pub(crate) fn upsampled_points(line: &FeatureLine, factor: usize) -> Vec<Vec3> {
    line.upsample(factor).points
}

/// Checks every sample against `net` and `templates`.
///
/// # Errors
/// [`RegressError::NoSamples`] for no sample, [`RegressError::NoTemplate`] for a category
/// without template lines or outside the classifier's range, [`RegressError::Sample`] for an
/// image of another shape or with a value that is not finite or outside `[0, 1]`, or targets
/// that do not match the template's slots one to one, [`RegressError::Lines`] for an invalid
/// template.
pub(crate) fn check_samples<'a>(
    net: &RegressNet,
    samples: &'a [TrainSample],
    templates: &'a TemplatesByCategory,
) -> Result<Vec<Checked<'a>>, RegressError> {
    if samples.is_empty() {
        return Err(RegressError::NoSamples);
    }
    let c = &net.config;
    let mut checked_templates = vec![false; templates.len()];
    samples
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let bad = |why: String| RegressError::Sample { sample: index, why };
            let template = templates
                .get(s.category)
                .filter(|t| !t.is_empty() && s.category < c.categories)
                .ok_or(RegressError::NoTemplate {
                    sample: index,
                    category: s.category,
                })?;
            if !checked_templates[s.category] {
                template_graph(template, 1, c.slots)?;
                checked_templates[s.category] = true;
            }
            let want = [c.channels, c.height, c.width];
            if s.image.dims() != want {
                return Err(bad(format!(
                    "the image is {:?}, expected {want:?}",
                    s.image.dims()
                )));
            }
            let image = s.image.to_dtype(DType::F32)?;
            let values = image.flatten_all()?.to_vec1::<f32>()?;
            if let Some(v) = values
                .iter()
                .find(|v| !(v.is_finite() && (0.0..=1.0).contains(*v)))
            {
                return Err(bad(format!(
                    "the image has the value {v} (expected finite values in [0, 1])"
                )));
            }
            if s.targets.len() != template.len() {
                return Err(bad(format!(
                    "{} ground-truth lines for the {} lines of category {}'s template",
                    s.targets.len(),
                    template.len(),
                    s.category
                )));
            }
            let targets = template
                .iter()
                .map(|(slot, _)| {
                    let line = s
                        .targets
                        .iter()
                        .find(|(t, _)| t == slot)
                        .map(|(_, l)| l)
                        .ok_or_else(|| bad(format!("no ground-truth line for slot {slot}")))?;
                    line.validate()
                        .map_err(|e| bad(format!("ground truth of slot {slot}: {e}")))?;
                    Ok(line)
                })
                .collect::<Result<Vec<_>, RegressError>>()?;
            Ok(Checked {
                image,
                camera: &s.camera,
                category: s.category,
                targets,
            })
        })
        .collect()
}

/// The images of `picks` stacked `[B, C, H, W]` and their cameras.
///
/// # Errors
/// [`RegressError::Nets`] when the images cannot be stacked.
pub(crate) fn batch_of(
    samples: &[Checked<'_>],
    picks: &[usize],
) -> Result<(Tensor, Vec<Camera>), RegressError> {
    let images: Vec<&Tensor> = picks.iter().map(|&i| &samples[i].image).collect();
    let cameras = picks.iter().map(|&i| samples[i].camera.clone()).collect();
    Ok((Tensor::stack(&images, 0)?, cameras))
}

/// `picks` grouped by category (one forward pass each: a pass moves one template's lines),
/// categories ascending, each group in the order of `picks`.
pub(crate) fn by_category(samples: &[Checked<'_>], picks: &[usize]) -> Vec<(usize, Vec<usize>)> {
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for &i in picks {
        groups.entry(samples[i].category).or_default().push(i);
    }
    groups.into_iter().collect()
}
