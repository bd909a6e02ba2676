//! How well `darts reconstruct` recovers held-out garments ([`reconstruct_benchmark`]): on the
//! A-pose test samples of a dataset, the surface chamfer distance (mm) to the ground-truth garment
//! of the template fitted to the *predicted* lines, to the *ground-truth* lines (the upper bound:
//! a perfect regressor) and to the *untranslated template* lines (no line moved: the fit then
//! only has the body and the silhouette), each with the silhouette of the sample's mask.
//!
//! The fit uses the sample's true category (the classifier's accuracy is reported beside it): the
//! figures measure the regressed lines, not the classification.

use std::path::Path;
use std::time::Instant;

use super::dataset::{Garments, RegressDataset};
use super::model::RegressNet;
use super::predict::predict;
use super::reconstruct::{camera_in_library_frame, lines_in_library_frame};
use super::training_set::{image_tensor, RegressTemplates};
use crate::camera::Mask;
use crate::fit::synthetic::surface_chamfer;
use crate::fit::{fit, FitInputs, FitOptions, SilhouetteTerm};
use crate::io::bundled::{BODY_PATH, LIBRARY_PATH};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::nets::shared::Split;
use crate::nets::NetsError;
use crate::query::SurfaceQuery;
use crate::template::{Category, Template};

/// Surface samples per mesh of the chamfer distance.
const CHAMFER_SAMPLES: usize = 4000;

/// Millimetres per data unit (decimetres).
const MM_PER_DM: f64 = 100.0;

/// One benchmarked sample.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ReconstructRow {
    /// The dataset sample.
    pub sample: usize,
    /// Its category.
    pub category: Category,
    /// Whether the classifier chose it.
    pub classified: bool,
    /// Surface chamfer (mm) of the template as it is (unfitted).
    pub template_mm: f64,
    /// Of the template fitted to the untranslated template lines (no line moved).
    pub no_lines_mm: f64,
    /// Of the template fitted to the predicted lines (`darts reconstruct`).
    pub predicted_mm: f64,
    /// Of the template fitted to the ground-truth lines (the upper bound).
    pub truth_mm: f64,
    /// Seconds to predict the lines.
    pub predict_seconds: f64,
    /// Seconds of the fit to the predicted lines.
    pub fit_seconds: f64,
}

/// Runs the benchmark of the network `net` read from `weights` on up to `per_category` A-pose
/// test samples of each category of `data`
/// (the first ones in index order), fitting with `options`; `progress(done, total)` after each.
///
/// # Errors
/// [`NetsError::Invalid`] when the dataset has no A-pose test sample; the errors of reading the
/// samples, rebuilding the ground-truth garments ([`Garments::build`] from the dataset's
/// options), [`predict`] (its lines checked finite, naming `weights`) and the fits.
pub fn reconstruct_benchmark(
    net: &RegressNet,
    weights: &Path,
    data: &RegressDataset,
    root: &Path,
    options: &FitOptions,
    per_category: usize,
    progress: &dyn Fn(usize, usize),
) -> crate::Result<Vec<ReconstructRow>> {
    let m = &data.manifest;
    let a_pose = m.poses.iter().position(|p| p == "a-pose");
    let mut picks: Vec<usize> = Vec::new();
    for c in &m.options.categories {
        picks.extend(
            data.indices(Split::Test)
                .into_iter()
                .filter(|&k| Some(m.samples[k].pose) == a_pose && m.samples[k].category == *c)
                .take(per_category),
        );
    }
    if picks.is_empty() {
        return Err(NetsError::Invalid(format!(
            "{}: no A-pose test sample to reconstruct",
            data.dir.display()
        ))
        .into());
    }
    let templates = RegressTemplates::load(root)?;
    let origin = templates.origin;
    let mut garments = Garments::build(root, &m.options)?;
    let cat_pos = |c: Category| m.options.categories.iter().position(|x| *x == c);
    let needed: Vec<(usize, usize, usize)> = picks
        .iter()
        .filter_map(|&k| {
            let s = &m.samples[k];
            cat_pos(s.category).map(|c| (c, s.warp, s.pose))
        })
        .collect();
    let (truth, _) = garments.pose(&needed, false)?;
    let body = crate::io::read_trimesh(&root.join(BODY_PATH))?;
    let query = SurfaceQuery::new(&body)?;
    // Each category's template, loaded once.
    let mut library: std::collections::BTreeMap<Category, Template> = Default::default();
    let mut rows = Vec::with_capacity(picks.len());
    for (done, (&k, key)) in picks.iter().zip(&needed).enumerate() {
        let sample = data.sample(k)?;
        let category = sample.record.category;
        let gt = &truth[key];
        let gt_mesh = gt.mesh.with_positions(
            gt.mesh
                .positions
                .as_slice()
                .iter()
                .map(|p| p + origin)
                .collect::<Vec<Vec3>>(),
        )?;
        let template = match library.entry(category) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                e.insert(Template::load(&root.join(LIBRARY_PATH), category)?)
            }
        };
        let template = &*template;
        let camera = camera_in_library_frame(&sample.camera, origin)?;
        let mask = Mask::new(
            sample.images.mask.width(),
            sample.images.mask.height(),
            sample.images.mask.pixels().map(|p| p.0[0] > 127).collect(),
        )?;
        let run = |targets: &[FeatureLine]| -> crate::Result<(f64, f64)> {
            let start = Instant::now();
            let silhouette = SilhouetteTerm::new(&mask, camera.clone(), options.silhouette_weight)?;
            let fitted = fit(
                template,
                FitInputs {
                    targets,
                    prior: Some(&query),
                    scan: None,
                    silhouette: Some(silhouette),
                    progress: None,
                    interrupt: None,
                    initial: None,
                },
                options,
            )?;
            let seconds = start.elapsed().as_secs_f64();
            let (d, _) = surface_chamfer(&fitted.template.mesh, &gt_mesh, CHAMFER_SAMPLES, 7)?;
            Ok((MM_PER_DM * d, seconds))
        };
        let start = Instant::now();
        let p = predict(
            net,
            &image_tensor(&sample.images.shaded)?,
            &sample.camera,
            &templates,
            Some(category),
        )?;
        let predict_seconds = start.elapsed().as_secs_f64();
        super::reconstruct::check_finite_lines(weights, &p.lines)?;
        let predicted = lines_in_library_frame(&p.lines, origin);
        let truth_lines = lines_in_library_frame(&sample.lines, origin);
        let (predicted_mm, fit_seconds) = run(&predicted)?;
        let (truth_mm, _) = run(&truth_lines)?;
        let (no_lines_mm, _) = run(&template.lines)?;
        let (t, _) = surface_chamfer(&template.mesh, &gt_mesh, CHAMFER_SAMPLES, 7)?;
        rows.push(ReconstructRow {
            sample: k,
            category,
            classified: p.classified == category,
            template_mm: MM_PER_DM * t,
            no_lines_mm,
            predicted_mm,
            truth_mm,
            predict_seconds,
            fit_seconds,
        });
        progress(done + 1, picks.len());
    }
    Ok(rows)
}
