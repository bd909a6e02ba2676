//! SCALE's training data, made by darts from the bundled data alone: the body posed over frames of
//! the bundled CMU clip, dressed in a fitted garment skinned to the rig, and the clothed surface
//! sampled to oriented, colored points ([`build_dataset`], [`ScaleDataset`]).
//!
//! **The garment** ([`fitted_garment`]) is the category's library template fitted (ARAP, the body as
//! prior, default [`FitOptions`]) to loosened target lines, so it stands off the body:
//! [`crate::fit::loosened_targets`] for the demo's categories (skirt, long-sleeve upper, long
//! pants; the skirt's hem [`SKIRT_HEM_WIDENING`] times as wide, its own constant so that a change
//! of the demo does not change SCALE's data), a seeded [`line_variation`] of the template's own lines (default
//! [`VariationOptions`], seed [`GARMENT_SEED`]) for the others.
//!
//! **Frames.** Source frames `frames.start, frames.start + stride, ...` (< `frames.end`) of the clip
//! at its own rate, retargeted onto the rig by [`motion_for`] over `frames`.
//!
//! **Pose normalization** (SCALE S1.3: no body translation, no global orientation). In a retargeted
//! [`crate::anim::Pose`] the whole global motion sits in the root bone (the rig's parentless bone
//! driven by the clip's root joint): its local translation carries the clip's root translation and
//! its local rotation the clip's global orientation; every other bone's local rotation is relative
//! to its parent. [`normalized_pose`] sets every parentless bone's local rotation to identity and
//! its translation to zero (the rest pose's), so the root bone's posed frame is its rest frame in
//! every frame. Positions are then shifted by `-origin`, `origin` the root bone's rest head, so the
//! root joint sits at the origin of every frame (rest body included).
//!
//! **Per frame** the normalized pose is applied by [`skin_frame`] (the *skinned* garment, the
//! baseline, and the body) and by [`pose_frame`] with the correction of `darts animate --correct` (default
//! [`FitOptions`] with `max_iterations` = [`DatasetOptions::correct_iterations`], 40 as the command
//! line's default) for the *truth*. Each is sampled by [`sample_clothed`] with the same per-frame
//! seed (so candidates coincide) into [`DatasetOptions::points`] points.
//!
//! **Simulated truth** ([`Truth::Simulated`]): the cloth simulator runs over the source frames from
//! `frames.start` to the last frame used, every [`simulation_stride`]-th (so that it steps at 24
//! frames a second or faster and passes through every frame used), in the clip's world frame (the
//! body moves and turns as captured, gravity along -Y), the skinned garment driving the pins. A
//! simulated frame is taken into the normalized frame by the inverse of the root bone's skinning
//! transform, which is exactly how the normalized pose differs from the captured one (every bone's
//! skinning transform is the root's times the normalized one's), so body and garment stay
//! together. The skinned baseline is unchanged.
//!
//! **Split by blocks** ([`block_split`]): the `F` frames are cut into `blocks` contiguous blocks
//! (frame `k` in block `floor(k blocks / F)`); block `b` (0-based) is test when `(b + 1)` is a
//! multiple of `test_every`. The defaults (10 blocks, every 3rd) make blocks 2, 5, 8 test: 30% of
//! the frames, each test block a run of neighbouring frames no training frame is among.
//!
//! **Units**: decimetres ([`DATASET_UNITS`]), the body's frame (Y up, looking towards +Z) shifted by
//! `-origin`. All stored values are rounded to `f32` when built, so a saved dataset loads back
//! exactly.

use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::anim::{
    motion_for, normalized_pose, pose_frame, root_bone, skin_frame, Bvh, Dressed, Motion,
    SimulationInputs,
};
use crate::fit::variations::{line_variation, VariationOptions};
use crate::fit::{fit, loosened_targets, FitInputs, FitOptions, DEMO_FITS};
use crate::io::bundled::{BODY_PATH, LIBRARY_PATH, MOTION_PATH, RIG_PATH, WEIGHTS_PATH};
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::nets::scale::{sample_clothed, CoverOptions, OrientedPoints};
use crate::nets::shared::{block_split, Split, DATASET_UNITS};
use crate::nets::NetsError;
use crate::query::SurfaceQuery;
use crate::sim::SimOptions;
use crate::template::{Category, Template};

/// The seed of the line variation of the categories the demo does not fit.
pub const GARMENT_SEED: u64 = 2021;
/// How much wider the skirt's hem target is than the template's, for SCALE's skirt (the shipped
/// model's data).
pub const SKIRT_HEM_WIDENING: f64 = 1.3;

/// Where a dataset's truth, the clothed body the model learns, comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Truth {
    /// The skinned garment with the correction of `darts animate --correct` (an ARAP pass out of
    /// the body).
    #[default]
    Corrected,
    /// The cloth simulator ([`crate::sim`], default [`SimOptions`]) over the clip in the body's
    /// world frame, the skinned garment driving its pins, each frame then taken into the
    /// normalized frame of the module docs.
    Simulated,
}

/// What [`build_dataset`] makes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetOptions {
    /// The garment category.
    pub category: Category,
    /// Source frames of the clip (half-open).
    pub frames: Range<usize>,
    /// Every `stride`-th frame of `frames` is used (>= 1).
    pub stride: usize,
    /// Points per frame, for the truth and the baseline alike (>= 1).
    pub points: usize,
    /// The number of contiguous blocks the frames are cut into for the split (>= 1).
    pub blocks: usize,
    /// Every `test_every`-th block is test (>= 1; see the module docs).
    pub test_every: usize,
    /// Iteration cap of each frame's correction pass (as `darts animate --correct-iters`).
    pub correct_iterations: usize,
    /// When a body point counts as covered by the garment.
    pub cover: CoverOptions,
    /// The seed of the samples (each frame's seed is derived from it and the frame index).
    pub seed: u64,
    /// Where the truth comes from (a dataset file without the field: [`Truth::Corrected`]).
    #[serde(default)]
    pub truth: Truth,
}

impl Default for DatasetOptions {
    /// A skirt over the whole bundled clip (2,752 frames) at stride 12 (230 frames, 10 a second),
    /// 16,384 points per frame, 10 blocks with every 3rd test, 40 correction iterations, seed 2021.
    fn default() -> Self {
        Self {
            category: Category::Skirt,
            frames: 0..2752,
            stride: 12,
            points: 16384,
            blocks: 10,
            test_every: 3,
            correct_iterations: 40,
            cover: CoverOptions::default(),
            seed: 2021,
            truth: Truth::Corrected,
        }
    }
}

impl DatasetOptions {
    /// The source frame indices the options select.
    pub fn frame_indices(&self) -> Vec<usize> {
        self.frames.clone().step_by(self.stride.max(1)).collect()
    }

    /// The most points per frame ([`DatasetOptions::points`]).
    pub const MAX_POINTS: usize = 1 << 20;
    /// The largest end of [`DatasetOptions::frames`] (a clip of more frames is not read).
    pub const MAX_FRAMES: usize = 1_000_000;

    /// Checks the options: every count at least 1, the points at most [`Self::MAX_POINTS`], the
    /// frames a non-empty range ending at most at [`Self::MAX_FRAMES`].
    ///
    /// # Errors
    /// [`NetsError::Invalid`] naming the option out of range.
    pub fn check(&self) -> Result<(), NetsError> {
        if self.points > Self::MAX_POINTS {
            return Err(NetsError::Invalid(format!(
                "dataset option points = {} is more than {}",
                self.points,
                Self::MAX_POINTS
            )));
        }
        if self.frames.end > Self::MAX_FRAMES {
            return Err(NetsError::Invalid(format!(
                "dataset frames {}..{} end beyond frame {}",
                self.frames.start,
                self.frames.end,
                Self::MAX_FRAMES
            )));
        }
        for (name, v) in [
            ("stride", self.stride),
            ("points", self.points),
            ("blocks", self.blocks),
            ("test_every", self.test_every),
        ] {
            if v == 0 {
                return Err(NetsError::Invalid(format!(
                    "dataset option {name} must be at least 1"
                )));
            }
        }
        if self.frames.is_empty() {
            return Err(NetsError::Invalid(format!(
                "dataset frames {}..{} is empty",
                self.frames.start, self.frames.end
            )));
        }
        Ok(())
    }
}

/// The library template of `category` (from `library`) fitted over the rest `body` to loosened
/// target lines (see the module docs), so that it stands off the body.
///
/// # Errors
/// The errors of [`Template::load`], [`loosened_targets`], [`line_variation`] and [`fit`].
pub fn fitted_garment(
    library: &Path,
    body: &TriMesh,
    category: Category,
) -> crate::Result<Template> {
    let template = Template::load(library, category)?;
    let query = SurfaceQuery::new(body)?;
    let targets = if DEMO_FITS.iter().any(|&(_, c)| c == category) {
        loosened_targets(&template, library, SKIRT_HEM_WIDENING)?
    } else {
        line_variation(
            &template,
            &query,
            GARMENT_SEED,
            &VariationOptions::default(),
        )?
        .targets
    };
    let result = fit(
        &template,
        FitInputs {
            targets: &targets,
            prior: Some(&query),
            scan: None,
            silhouette: None,
            progress: None,
            interrupt: None,
            initial: None,
        },
        &FitOptions::default(),
    )?;
    Ok(result.template)
}

/// SCALE's data for one garment (see the module docs). Frame `k` of every per-frame list is source
/// frame `frames[k]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleDataset {
    /// The garment category.
    pub category: Category,
    /// The units of every position ([`DATASET_UNITS`]).
    pub units: String,
    /// The root bone's rest head in the body frame, subtracted from every position.
    pub origin: Vec3,
    /// The options the dataset was built with.
    pub options: DatasetOptions,
    /// Source frame of each frame, increasing.
    pub frames: Vec<usize>,
    /// Train or test, per frame.
    pub split: Vec<Split>,
    /// The body's triangles (vertex indices into each body).
    pub body_triangles: Vec<[u32; 3]>,
    /// The rest body's vertices (normalized).
    pub rest_body: Vec<Vec3>,
    /// The posed body's vertices (normalized), per frame.
    pub bodies: Vec<Vec<Vec3>>,
    /// The ground truth: samples of the body dressed in the corrected garment, per frame.
    pub truth: Vec<OrientedPoints>,
    /// The skinned-garment baseline: samples of the body dressed in the uncorrected garment.
    pub skinned: Vec<OrientedPoints>,
}

impl ScaleDataset {
    /// The number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there is no frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The indices of the frames of `split`.
    pub fn indices(&self, split: Split) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| self.split[k] == split)
            .collect()
    }

    /// The posed body of frame `k` as a mesh (for [`crate::nets::scale::sample_surface`], the undressed-body
    /// baseline).
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when `k` is not a frame; a [`crate::mesh::MeshError`] when the
    /// triangles do not make a valid mesh.
    pub fn body_mesh(&self, k: usize) -> crate::Result<TriMesh> {
        let body = self.bodies.get(k).ok_or_else(|| {
            NetsError::Invalid(format!("frame {k} of a {}-frame dataset", self.len()))
        })?;
        Ok(TriMesh::from_triangles(body.clone(), &self.body_triangles)?)
    }
}

/// Rounds every coordinate to the nearest `f32`.
fn to_f32_grid(v: Vec3) -> Vec3 {
    v.map(|x| f64::from(x as f32))
}

fn points_to_f32_grid(mut p: OrientedPoints) -> OrientedPoints {
    for v in p.points.iter_mut().chain(p.normals.iter_mut()) {
        *v = to_f32_grid(*v);
    }
    p
}

/// One frame's samples.
struct FrameData {
    body: Vec<Vec3>,
    truth: OrientedPoints,
    skinned: OrientedPoints,
}

/// The per-frame sample seed.
fn frame_seed(seed: u64, frame: usize) -> u64 {
    crate::rng::SplitMix64::new(seed ^ (frame as u64).wrapping_mul(0xd1b5_4a32_d192_ed03))
        .next_u64()
}

/// Builds the dataset of `options` from the bundled data under `root` (the paths of
/// [`BODY_PATH`], [`RIG_PATH`], [`WEIGHTS_PATH`], [`MOTION_PATH`], [`LIBRARY_PATH`]); frames in
/// parallel (rayon). `progress`, when given, is called with (frames done, frames) after each frame.
///
/// # Errors
/// [`NetsError::Invalid`] for an option of 0 or an empty frame range; an
/// [`crate::anim::AnimError`] when the range is beyond the clip; the errors of
/// [`fitted_garment`], [`Dressed::load`], [`pose_frame`] and [`sample_clothed`].
pub fn build_dataset(
    root: &Path,
    options: &DatasetOptions,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> crate::Result<ScaleDataset> {
    options.check()?;
    let body_path = root.join(BODY_PATH);
    let body = crate::io::read_trimesh(&body_path)?;
    let garment = fitted_garment(&root.join(LIBRARY_PATH), &body, options.category)?;
    let d = Dressed::load(
        &body_path,
        &root.join(RIG_PATH),
        &root.join(WEIGHTS_PATH),
        garment,
    )?;
    let motion_path = root.join(MOTION_PATH);
    let clip = Bvh::from_file(&motion_path)?;
    let motion = motion_for(
        &clip,
        &motion_path,
        &d.rig,
        Some(options.frames.clone()),
        None,
    )?;
    let root_b = root_bone(&d.rig)
        .ok_or_else(|| NetsError::Invalid(format!("{} has no root bone", RIG_PATH)))?;
    let origin = d.rig.bones[root_b].head;
    let frames = options.frame_indices();
    let correct = FitOptions {
        max_iterations: options.correct_iterations,
        ..FitOptions::default()
    };
    let shift = |positions: &[Vec3]| -> Vec<Vec3> {
        positions.iter().map(|p| to_f32_grid(p - origin)).collect()
    };
    let simulated = match options.truth {
        Truth::Corrected => None,
        Truth::Simulated => Some(simulated_frames(
            &d,
            &motion,
            options.frames.start,
            &frames,
            options.stride,
            progress,
        )?),
    };
    let n_sim = simulated.as_ref().map_or(0, |s| s.steps);
    let done = AtomicUsize::new(0);
    let data: Vec<FrameData> = frames
        .par_iter()
        .map(|&frame| -> crate::Result<FrameData> {
            let pose = motion
                .poses
                .get(frame - options.frames.start)
                .ok_or_else(|| NetsError::Invalid(format!("no pose for frame {frame}")))?;
            let pose = normalized_pose(pose, &d.rig);
            let seed = frame_seed(options.seed, frame);
            // The clothed surface of the shifted body in a garment (body units, unshifted).
            let clothed = |body: &TriMesh, garment: &[Vec3]| -> crate::Result<_> {
                let garment = d.garment.mesh.with_positions(shift(garment))?;
                let points = sample_clothed(body, &garment, options.points, seed, &options.cover)?;
                Ok(points_to_f32_grid(points))
            };
            // Skinning alone (no body query) for the body and the baseline.
            let (body_positions, skinned_garment) = skin_frame(&d, &pose)?;
            let body = d.body.with_positions(shift(&body_positions))?;
            let skinned = clothed(&body, &skinned_garment)?;
            let truth = match &simulated {
                None => clothed(&body, &pose_frame(&d, &pose, Some(&correct))?.garment)?,
                Some(sim) => clothed(&body, sim.garment(frame))?,
            };
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(p) = progress {
                p(n_sim + k, n_sim + frames.len());
            }
            Ok(FrameData {
                body: body.positions.as_slice().to_vec(),
                truth,
                skinned,
            })
        })
        .collect::<crate::Result<_>>()?;
    let mut bodies = Vec::with_capacity(data.len());
    let mut truth = Vec::with_capacity(data.len());
    let mut skinned = Vec::with_capacity(data.len());
    for f in data {
        bodies.push(f.body);
        truth.push(f.truth);
        skinned.push(f.skinned);
    }
    Ok(ScaleDataset {
        category: options.category,
        units: DATASET_UNITS.to_string(),
        origin: to_f32_grid(origin),
        options: options.clone(),
        split: block_split(frames.len(), options.blocks, options.test_every),
        frames,
        body_triangles: d.body.triangle_indices(),
        rest_body: shift(d.body.positions.as_slice()),
        bodies,
        truth,
        skinned,
    })
}

/// The simulation stride for frames `stride` source frames apart, `frame_time` seconds per source
/// frame: the largest divisor of `stride` that steps at least 24 times a second (1 for a clip
/// slower than that).
pub fn simulation_stride(stride: usize, frame_time: f64) -> usize {
    (1..=stride.max(1))
        .rev()
        .find(|k| stride % k == 0 && *k as f64 * frame_time <= 1.0 / 24.0 + 1e-12)
        .unwrap_or(1)
}

/// The simulated garment of every dataset frame, in the normalized frame (before the shift).
struct SimulatedFrames {
    /// The first dataset frame, and the source frames between two dataset frames.
    start: usize,
    stride: usize,
    /// The simulated garment of each dataset frame, in the normalized frame.
    garments: Vec<Vec<Vec3>>,
    /// Simulation frames (for the progress count).
    steps: usize,
}

impl SimulatedFrames {
    /// The garment at source frame `frame` (one of the dataset's).
    fn garment(&self, frame: usize) -> &[Vec3] {
        &self.garments[(frame - self.start) / self.stride]
    }
}

/// Simulates the garment of `d` over `motion` (the poses of source frames `first..`, at the clip's
/// rate) through the dataset frames `frames`, and takes each into the normalized frame.
fn simulated_frames(
    d: &Dressed,
    motion: &Motion,
    first: usize,
    frames: &[usize],
    stride: usize,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> crate::Result<SimulatedFrames> {
    let (Some(&start), Some(&last)) = (frames.first(), frames.last()) else {
        return Err(NetsError::Invalid("the dataset has no frames".into()).into());
    };
    let k = simulation_stride(stride, motion.frame_time);
    let pose = |frame: usize| {
        motion
            .poses
            .get(frame - first)
            .ok_or_else(|| NetsError::Invalid(format!("no pose for frame {frame}")))
    };
    let sim_frames: Vec<usize> = (start..=last).step_by(k).collect();
    let poses = sim_frames
        .iter()
        .map(|&f| pose(f).cloned())
        .collect::<Result<Vec<_>, _>>()?;
    let sim_motion = Motion {
        frame_time: motion.frame_time * k as f64,
        poses,
    };
    let inputs = SimulationInputs::of_dressed(d, &sim_motion)?;
    let total = sim_frames.len() + frames.len();
    let report = |f: usize, _: &crate::sim::FrameStats| {
        if let Some(p) = progress {
            p(f + 1, total);
        }
    };
    let simulated = inputs.simulate(&SimOptions::default(), None, Some(&report))?;
    let root_b = root_bone(&d.rig)
        .ok_or_else(|| NetsError::Invalid(format!("{} has no root bone", RIG_PATH)))?;
    let garments = frames
        .iter()
        .map(|&f| -> crate::Result<Vec<Vec3>> {
            let root = pose(f)?.skinning_transforms(&d.rig)?[root_b];
            let world = &simulated[(f - start) / k].positions;
            Ok(world
                .iter()
                .map(|p| root.inverse_transform_point(&(*p).into()).coords)
                .collect())
        })
        .collect::<crate::Result<_>>()?;
    Ok(SimulatedFrames {
        start,
        stride,
        garments,
        steps: sim_frames.len(),
    })
}
