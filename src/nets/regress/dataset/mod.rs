//! The regressor's synthetic dataset (DARTs paper section 1, scaled to a CPU): ground-truth
//! garments rendered from random viewpoints with random point lights, each image saved with its
//! camera, its category and its ground-truth feature lines ([`generate`], [`RegressDataset`]).
//!
//! **Ground-truth garments.** For each category, [`RegressDataOptions::warps`] smooth non-ARAP
//! warps of its library template ([`warped_garment`]): the warps of the fitting benchmark
//! ([`crate::fit::ground_truth_warps`]: flare, lengthening, random RBF bumps) with each warp's
//! amount scaled by a seeded random factor in `0.2..1.8`, the result pushed outside the rest body to
//! the fit's default clearance ([`crate::fit::synthetic::push_outside`]). Each warp is posed by
//! linear blend skinning with the template's skin weights ([`crate::anim::pose_frame`], no
//! collision correction) in every pose of [`RegressDataOptions::poses`]: the rig's rest pose (the
//! A-pose), its T-pose ([`crate::io::bundled::TPOSE_PATH`]) and frames of the bundled CMU clip, each
//! normalized as SCALE's data is ([`crate::anim::normalized_pose`]).
//!
//! **World frame** (every position saved, cameras included): the body frame (decimetres, Y up, the
//! body facing +Z, its left at +X) of the *root bone*: the root bone's global rotation and
//! translation are removed from every pose and positions are shifted by minus the root bone's rest
//! head, so the body's root sits at the origin facing +Z in every sample, whatever the pose.
//!
//! **Viewpoints** ([`crate::nets::regress::dataset::views`]): the camera looks at the centre of the
//! posed garment's bounding box (jittered by up to 5% of its radius) from azimuth uniform in
//! `[0, 360)` degrees (0: in front of the body, on +Z; 90: on its left, +X), elevation uniform in
//! [`RegressDataOptions::elevation_degrees`], with image up along world +Y (no roll); horizontal
//! field of view 40 degrees; the distance is set so that the garment's projection reaches a random
//! fraction in [`RegressDataOptions::fill`] of the half-frame in its larger direction. 1 to 3
//! point lights around the camera side, a random ambient term and a random garment albedo.
//!
//! **Rendering** ([`crate::render::render_gbuffer`]): the garment alone by default, as the seed
//! renders it; with [`RegressDataOptions::body`] the posed body is drawn too (skin albedo), hiding
//! the garment behind it, and the mask is then the *visible* garment.
//!
//! **Split** by garment warp: of each category's warps, the last
//! [`RegressDataOptions::held_out_warps`] are `test`, the others `train`; a sample's split is its
//! warp's. Viewpoints, lights and albedos are drawn afresh (continuously) for every sample, so no
//! two samples share a viewpoint either, and no test sample shares a warp with a training one.
//!
//! **Reproducible** from [`RegressDataOptions::seed`]: sample `k` draws everything from its own
//! generator (seeded from the seed and `k`), so the files are byte-identical for the same options
//! whatever the thread count.
//!
//! # The folder ([`DATASET_FORMAT`])
//! Written atomically as a whole ([`crate::io::atomic::write_atomic_dir`]: the complete folder
//! appears or none does; an existing folder is replaced only when it is empty or its
//! `manifest.json` is one darts wrote, [`is_dataset_folder`]: its `format` is [`DATASET_FORMAT`]):
//! - `manifest.json` ([`Manifest`]): `format`, `units`, `frame`, `options` (the
//!   [`RegressDataOptions`]), `width`, `height`, `lines` (each category's line names, in template
//!   order), `warps` (one [`WarpRecord`] per category and warp: split, seed, factors), `poses` (the
//!   resolved pose names: `a-pose`, `t-pose`, `clip-NNNN`), `samples` (one [`SampleRecord`] each:
//!   category, warp, pose index, split, and its [`ViewRecord`]: azimuth, elevation, distance,
//!   albedo, ambient, lights).
//! - `samples/NNNNNN/` for sample `NNNNNN` (0-based, six digits): `shaded.png` (RGB, the final
//!   render), `albedo.png` (RGB), `normal.png` (RGB, the encoded camera-space normal, see
//!   [`crate::render::render_gbuffer`]), `mask.png` (8-bit gray, 255 on the garment), `camera.json`
//!   (the [`crate::camera::CameraFile`] form, readable by [`crate::camera::Camera::from_json_file`]
//!   and `darts fit --camera`) and `lines.json` (the ground-truth lines, world frame: compact JSON
//!   of the target-line form of [`crate::fit::files::read_target_lines`] and `darts fit
//!   --targets`, template vertex ids kept).
//!
//! [`RegressDataset::load`] reads the manifest back and checks it (typed [`NetsError`]s naming the
//! file and the entry; at most [`MAX_SAMPLES`] samples); [`RegressDataset::sample`] reads one
//! sample and checks its files against the manifest.

mod garments;
mod generate;
mod poses;
mod sheet;
mod store;
pub mod views;

use serde::{Deserialize, Serialize};

use crate::nets::NetsError;
use crate::template::Category;

pub use garments::{warped_garment, Garments, PosedGarment, WARP_FACTOR_RANGE};
pub use generate::{generate, plan_sample, render_sample, PlannedSample};
pub use poses::PoseSpec;
pub use sheet::contact_sheet;
pub use store::{is_dataset_folder, DATASET_FORMAT, MANIFEST_NAME, MAX_SAMPLES, MAX_SIDE};
pub use store::{
    parse_manifest, ExportedSample, Manifest, RegressDataset, Sample, SampleRecord, WarpRecord,
};
pub use views::{View, ViewRecord};

/// What [`generate`] makes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressDataOptions {
    /// Samples in all (`1..=`[`MAX_SAMPLES`]).
    pub count: usize,
    /// Image width and height in pixels (`8..=`[`MAX_SIDE`]).
    pub size: u32,
    /// The seed of everything random.
    pub seed: u64,
    /// The garment categories, sample `k` of category `categories[k % len]` (at least one).
    pub categories: Vec<Category>,
    /// The poses (at least one; see [`PoseSpec`]).
    pub poses: Vec<PoseSpec>,
    /// Warps per category (`2..=1000`).
    pub warps: usize,
    /// Warps per category held out for the test split (`1..warps`).
    pub held_out_warps: usize,
    /// Draw the body too (see the module docs).
    pub body: bool,
    /// Camera elevation range, degrees (within `[-80, 80]`, low <= high).
    pub elevation_degrees: [f64; 2],
    /// Range of the fraction of the half-frame the garment reaches (within `[0.2, 1]`).
    pub fill: [f64; 2],
}

impl Default for RegressDataOptions {
    /// 2000 samples of 128 x 128 pixels, seed 2021, all nine categories, the A-pose, the T-pose and
    /// 6 clip frames, 12 warps per category with 2 held out, garment alone, elevation -10..30
    /// degrees, fill 0.7..0.9.
    fn default() -> Self {
        Self {
            count: 2000,
            size: 128,
            seed: 2021,
            categories: Category::ALL.to_vec(),
            poses: vec![
                PoseSpec::APose,
                PoseSpec::TPose,
                PoseSpec::Clip { count: 6 },
            ],
            warps: 12,
            held_out_warps: 2,
            body: false,
            elevation_degrees: [-10.0, 30.0],
            fill: [0.7, 0.9],
        }
    }
}

impl RegressDataOptions {
    /// Checks every option against its range.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] naming the first option out of range and its range.
    pub fn check(&self) -> Result<(), NetsError> {
        let bad = |what: &str, range: &str| {
            Err(NetsError::Invalid(format!(
                "regress dataset option {what} is out of range: use {range}"
            )))
        };
        if !(1..=MAX_SAMPLES).contains(&self.count) {
            return bad("count", &format!("1 to {MAX_SAMPLES}"));
        }
        if !(8..=MAX_SIDE).contains(&self.size) {
            return bad("size", &format!("8 to {MAX_SIDE} pixels"));
        }
        if self.categories.is_empty() {
            return bad("categories", "at least one category");
        }
        if self.poses.is_empty() || self.poses.len() > 1000 {
            return bad("poses", "1 to 1000 poses");
        }
        if let Some(p) = self.poses.iter().find(|p| !p.is_valid()) {
            return bad(&format!("poses ({p})"), "clip:N with N in 1..=1000");
        }
        if !(2..=1000).contains(&self.warps) {
            return bad("warps", "2 to 1000");
        }
        if !(1..self.warps).contains(&self.held_out_warps) {
            return bad("held_out_warps", "1 to warps - 1");
        }
        let [e0, e1] = self.elevation_degrees;
        if !(e0.is_finite() && e1.is_finite() && -80.0 <= e0 && e0 <= e1 && e1 <= 80.0) {
            return bad("elevation_degrees", "low <= high within [-80, 80]");
        }
        let [f0, f1] = self.fill;
        if !(f0.is_finite() && f1.is_finite() && 0.2 <= f0 && f0 <= f1 && f1 <= 1.0) {
            return bad("fill", "low <= high within [0.2, 1]");
        }
        Ok(())
    }
}
