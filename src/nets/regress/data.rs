//! What the regressor reads from a dataset folder or an image file: the line slots (the paper's 13
//! feature lines), every category's template lines in the dataset's world frame, images as
//! tensors, and [`TrainSample`]s made from [`Sample`]s.

use std::path::Path;

use candle_core::{Device, Tensor};
use image::RgbImage;

use super::dataset::{RegressDataset, Sample};
use super::error::RegressError;
use super::sample::TrainSample;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::nets::{root_bone, NetsError, Split, BODY_PATH, LIBRARY_PATH, RIG_PATH, WEIGHTS_PATH};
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
