//! The regressor's training set: what it reads from a dataset folder or an image file (the line
//! slots, the paper's 13 feature lines; every category's template lines in the dataset's world
//! frame; images as tensors) and the [`TrainSample`]s made from a dataset's [`Sample`]s (an image,
//! its camera, its category and its ground-truth lines), with their checks against a network and
//! the templates.

use std::path::Path;

use candle_core::{DType, Device, Tensor};
use image::RgbImage;

use super::dataset::{RegressDataset, Sample};
use super::error::RegressError;
use super::graph::TemplateLines;
use super::model::RegressNet;
use crate::anim::root_bone;
use crate::camera::Camera;
use crate::io::bundled::{BODY_PATH, LIBRARY_PATH, RIG_PATH, WEIGHTS_PATH};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::nets::shared::Split;
use crate::nets::NetsError;
use crate::template::{Category, Template};

/// The line slots of the regressor, one image-guided STM each: the paper's 13 feature lines, in
/// the order of the template library's `spec.json`.
pub const LINE_SLOTS: [&str; 13] = [
    "neck",
    "wrist_L",
    "wrist_R",
    "short_sleeve_L",
    "short_sleeve_R",
    "armhole_L",
    "armhole_R",
    "waist",
    "hem",
    "thigh_L",
    "thigh_R",
    "ankle_L",
    "ankle_R",
];

/// The slot of the line named `name`, if it is one of [`LINE_SLOTS`].
pub fn slot_of(name: &str) -> Option<usize> {
    LINE_SLOTS.iter().position(|s| *s == name)
}

/// The classifier's index of `category` (its position in [`Category::ALL`]).
pub fn category_index(category: Category) -> usize {
    Category::ALL
        .iter()
        .position(|c| *c == category)
        .unwrap_or_default() // every category is in ALL
}

/// The category of classifier index `index`.
///
/// # Errors
/// [`RegressError::Config`] for an index outside [`Category::ALL`].
pub fn category_of(index: usize) -> Result<Category, RegressError> {
    Category::ALL.get(index).copied().ok_or_else(|| {
        RegressError::Config(format!(
            "classifier index {index} is not one of the {} categories",
            Category::ALL.len()
        ))
    })
}

/// Every category's template lines in the dataset's world frame (the library's frame shifted by
/// minus the rig's root-bone rest head, as [`super::dataset`] saves positions).
#[derive(Clone, Debug)]
pub struct RegressTemplates {
    /// The root bone's rest head: dataset frame = library frame - `origin`.
    pub origin: Vec3,
    /// `(slot, line)` of each category, index = [`category_index`].
    pub lines: Vec<Vec<(usize, FeatureLine)>>,
}

impl RegressTemplates {
    /// Reads the nine templates of the library under `root` ([`LIBRARY_PATH`]) and the rig
    /// ([`RIG_PATH`]) for its root bone.
    ///
    /// # Errors
    /// The errors of [`Template::load`] and of reading the rig; [`RegressError::Lines`] for a
    /// template line whose name is not a slot.
    pub fn load(root: &Path) -> crate::Result<Self> {
        let origin = dataset_origin(root)?;
        let library = root.join(LIBRARY_PATH);
        let lines = Category::ALL
            .iter()
            .map(|&c| {
                let t = Template::load(&library, c)?;
                Ok(template_slots(&t, origin)?)
            })
            .collect::<crate::Result<Vec<_>>>()?;
        Ok(Self { origin, lines })
    }

    /// The lines of `category`.
    pub fn of(&self, category: Category) -> &[(usize, FeatureLine)] {
        &self.lines[category_index(category)]
    }
}

/// The rig's root-bone rest head (the dataset frame's origin in the library frame), the joints
/// placed as [`super::dataset::Garments::build`] places them.
///
/// # Errors
/// The errors of reading the rig under `root`; [`NetsError::Invalid`] for a rig without a root
/// bone.
pub fn dataset_origin(root: &Path) -> crate::Result<Vec3> {
    // The rig as the dataset places its joints (on the bundled body's vertices).
    let (_, rig, _) = crate::anim::load_rigged_body(
        &root.join(BODY_PATH),
        &root.join(RIG_PATH),
        &root.join(WEIGHTS_PATH),
    )?;
    let b = root_bone(&rig)
        .ok_or_else(|| NetsError::Invalid(format!("{RIG_PATH} has no root bone")))?;
    Ok(rig.bones[b].head)
}

/// The lines of `template` shifted by `-origin`, each with its slot.
///
/// # Errors
/// [`RegressError::Lines`] for a line whose name is not one of [`LINE_SLOTS`].
pub fn template_slots(
    template: &Template,
    origin: Vec3,
) -> Result<Vec<(usize, FeatureLine)>, RegressError> {
    template
        .lines
        .iter()
        .map(|l| {
            let slot = slot_of(&l.name).ok_or_else(|| {
                RegressError::Lines(format!(
                    "the {} template's line `{}` is not one of the slots {LINE_SLOTS:?}",
                    template.category, l.name
                ))
            })?;
            let mut line = l.clone();
            line.points.iter_mut().for_each(|p| *p -= origin);
            Ok((slot, line))
        })
        .collect()
}

/// `image` as the network's input `[3, height, width]`, f32 in `[0, 1]`.
///
/// # Errors
/// [`RegressError::Nets`] when the tensor cannot be made.
pub fn image_tensor(image: &RgbImage) -> Result<Tensor, RegressError> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut data = vec![0f32; 3 * w * h];
    for (x, y, p) in image.enumerate_pixels() {
        for c in 0..3 {
            data[c * w * h + y as usize * w + x as usize] = f32::from(p.0[c]) / 255.0;
        }
    }
    Ok(Tensor::from_vec(data, (3, h, w), &Device::Cpu)?)
}

/// The training sample of a dataset sample: its shaded render, camera, category and lines (each
/// given the slot of its name).
///
/// # Errors
/// [`RegressError::Lines`] for a line whose name is not a slot; [`RegressError::Nets`] when the
/// image tensor cannot be made.
pub fn train_sample(sample: &Sample) -> Result<TrainSample, RegressError> {
    let targets = sample
        .lines
        .iter()
        .map(|l| {
            let slot = slot_of(&l.name).ok_or_else(|| {
                RegressError::Lines(format!(
                    "sample {}: line `{}` is not one of the slots",
                    sample.index, l.name
                ))
            })?;
            Ok((slot, l.clone()))
        })
        .collect::<Result<Vec<_>, RegressError>>()?;
    Ok(TrainSample {
        image: image_tensor(&sample.images.shaded)?,
        camera: sample.camera.clone(),
        category: category_index(sample.record.category),
        targets,
    })
}

/// The training samples of `split` of `data`, in index order; `progress(done, total)` after each.
///
/// # Errors
/// The errors of [`RegressDataset::sample`] and [`train_sample`];
/// [`RegressError::NoSamples`] when the split is empty.
pub fn load_split(
    data: &RegressDataset,
    split: Split,
    progress: &dyn Fn(usize, usize),
) -> crate::Result<Vec<TrainSample>> {
    let picks = data.indices(split);
    if picks.is_empty() {
        return Err(RegressError::NoSamples.into());
    }
    let mut out = Vec::with_capacity(picks.len());
    for (done, &k) in picks.iter().enumerate() {
        out.push(train_sample(&data.sample(k)?)?);
        progress(done + 1, picks.len());
    }
    Ok(out)
}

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
