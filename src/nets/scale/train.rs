//! Training SCALE on a [`ScaleDataset`] (S1.2 scaled to a small CPU): Adam, the chamfer terms
//! (`s2m`, point-to-plane `m2s`) and the residual regularizer from the start, the normal and
//! color terms added once the points have roughly settled, seeded batches, and checkpoints that
//! resume exactly (weights, running statistics, Adam's moments, the step and the generator). The
//! learning rate is S1.2's constant by default; [`TrainOptions::warmup_steps`] and
//! [`TrainOptions::final_learning_rate`] give it a linear warmup and a half-cosine decay, which a
//! model started at the body ([`untrained_model`] with [`Basis::Surface`]) needs: millimetres
//! matter there, and Adam's steps at a constant 3e-4 move the points by more.
//!
//! Loss (official code's weights; lengths in metres):
//! `w_s2m s2m + w_m2s m2s + w_rgl mean |T r|^2 + w_tangent mean |T r_t|^2 + w_normal L_n +
//! w_color L_c`, with `r_t` the residual's tangential part (its local `x, y`: in either frame
//! convention `T (x, y, 0)` lies in the face's plane and `T (0, 0, z)` along its normal; darts'
//! addition, 1e4 by default and 0 in S1.2, for the surface basis, where the point-to-plane `m2s`
//! leaves a point free to slide along the surface), `L_n` the
//! mean absolute difference between each predicted unit normal and its nearest ground-truth
//! point's normal, `L_c` the same for colors. Each step draws `points_per_patch` `(p, q)` in
//! `[0, 1]^2`, shared by the patches of the step (the decoder is continuous in `(p, q)`, so the
//! 4 x 4 grid of inference is a subset of what it learns).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, D};

use super::metrics::nearest;
use super::model::{ScaleConfig, ScaleNet};
use super::predictor::{Basis, ModelInputs, ScaleModel, BASIS_KEY};
use crate::math::Vec3;
use crate::mesh::FaceId;
use crate::names::Named;
use crate::nets::scale::{face_frames, FrameConvention, ScaleDataset, UvRaster};
use crate::nets::shared::adam::{check_common_options, Adam};
use crate::nets::shared::checkpoint::{write_checkpoint, Checkpoint};
use crate::nets::shared::layers::normalize_last;
use crate::nets::shared::Split;
use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// Options of [`train`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainOptions {
    /// Optimizer steps in all.
    pub steps: usize,
    /// Frames per batch.
    pub batch: usize,
    /// `(p, q)` points per patch in a step.
    pub points_per_patch: usize,
    /// Adam's learning rate (S1.2: 3e-4).
    pub learning_rate: f64,
    /// Steps over which the learning rate rises linearly from `learning_rate / warmup_steps` to
    /// `learning_rate` (0: none). Adam's first steps move every weight by about the learning
    /// rate whatever its gradient, which at 3e-4 throws the points centimetres off.
    pub warmup_steps: usize,
    /// The learning rate at the last step as a fraction of `learning_rate`: after the warmup it
    /// follows a half cosine down to it (1: constant, as S1.2).
    pub final_learning_rate: f64,
    /// Weight of `s2m` (m²).
    pub w_s2m: f64,
    /// Weight of `m2s` (m²).
    pub w_m2s: f64,
    /// Weight of the residual length term (m²).
    pub w_rgl: f64,
    /// Weight of the tangential residual term (m²; 0 in S1.2, and for a checkpoint whose options
    /// predate it). 1e4 by default: without it the points on bare skin slide millimetres along
    /// the body, which the point-to-plane `m2s` does not see and the normals suffer from.
    #[serde(default)]
    pub w_tangent: f64,
    /// Weight of the normal term once it is on.
    pub w_normal: f64,
    /// Weight of the color term once it is on.
    pub w_color: f64,
    /// Fraction of the steps after which the normal and color terms are on (S1.2: 200 of 800
    /// epochs).
    pub late_terms_from: f64,
    /// Steps between checkpoints (0: only at the end).
    pub checkpoint_every: usize,
    /// Seed of the batches and the `(p, q)` draws.
    pub seed: u64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            steps: 300,
            batch: 4,
            points_per_patch: 4,
            learning_rate: 3e-4,
            warmup_steps: 0,
            final_learning_rate: 1.0,
            w_s2m: 1e4,
            w_m2s: 1e4,
            w_rgl: 1e2,
            w_tangent: 1e4,
            w_normal: 1.0,
            w_color: 1.0,
            late_terms_from: 0.25,
            checkpoint_every: 50,
            seed: 2021,
        }
    }
}

impl TrainOptions {
    /// The recipe of the shipped models (`data/scale/*.safetensors`, and `darts scale train`'s
    /// defaults): [`TrainOptions::default`] with batches of 2 frames, a 15-step linear warmup and
    /// a half cosine down to 5% of the learning rate. Train it on an [`untrained_model`] of
    /// [`SHIPPED_RESOLUTION`], [`SHIPPED_BASIS`] and [`SHIPPED_INIT_SEED`].
    pub fn shipped() -> Self {
        Self {
            batch: 2,
            warmup_steps: 15,
            final_learning_rate: 0.05,
            ..Self::default()
        }
    }

    /// Checks every option.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] naming the option out of range.
    pub fn check(&self) -> Result<(), NetsError> {
        let bad = |m: String| Err(NetsError::Invalid(m));
        check_common_options(
            self.batch,
            self.learning_rate,
            &[
                ("w_s2m", self.w_s2m),
                ("w_m2s", self.w_m2s),
                ("w_rgl", self.w_rgl),
                ("w_tangent", self.w_tangent),
                ("w_normal", self.w_normal),
                ("w_color", self.w_color),
            ],
        )
        .map_err(NetsError::Invalid)?;
        if self.points_per_patch == 0 || self.points_per_patch > 1024 {
            return bad(format!(
                "points per patch {} is not in 1..=1024",
                self.points_per_patch
            ));
        }
        if !(self.final_learning_rate > 0.0 && self.final_learning_rate <= 1.0) {
            return bad(format!(
                "final learning rate fraction {} is not in (0, 1]",
                self.final_learning_rate
            ));
        }
        if !(0.0..=1.0).contains(&self.late_terms_from) {
            return bad(format!(
                "late_terms_from {} is not in [0, 1]",
                self.late_terms_from
            ));
        }
        Ok(())
    }
}

impl TrainOptions {
    /// The learning rate of step `step` (0-based) of the schedule: the warmup, then the half
    /// cosine from `learning_rate` to `final_learning_rate * learning_rate` at the last step.
    pub fn learning_rate_at(&self, step: usize) -> f64 {
        let lr = self.learning_rate;
        if step < self.warmup_steps {
            return lr * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let span = self.steps.saturating_sub(self.warmup_steps + 1);
        if span == 0 {
            return lr;
        }
        let t = (step - self.warmup_steps) as f64 / span as f64;
        let end = self.final_learning_rate;
        lr * (end + (1.0 - end) * 0.5 * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos()))
    }
}

/// One step's loss and its terms.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepLoss {
    /// The step (1-based).
    pub step: usize,
    /// The weighted total.
    pub total: f64,
    /// Scan to model, m².
    pub s2m: f64,
    /// Model to scan, m².
    pub m2s: f64,
    /// Normal term.
    pub normal: f64,
}

/// A frame ready for training: the network's inputs and the ground truth in metres.
struct Frame {
    inputs: ModelInputs,
    base_m: Tensor,
    frames: Tensor,
    truth: Vec<Vec3>,
    truth_points: Tensor,
    truth_normals: Tensor,
    truth_colors: Tensor,
    /// The frame's index in the dataset.
    index: usize,
}

fn prepare(model: &ScaleModel, data: &ScaleDataset, k: usize) -> Result<Frame, NetsError> {
    let inputs = model.inputs(&data.bodies[k])?;
    let s = model.meters_per_unit;
    let dev = Device::Cpu;
    let flat3 = |v: &[Vec3], scale: f64| -> Result<Tensor, NetsError> {
        let f: Vec<f32> = v
            .iter()
            .flat_map(|p| {
                [
                    (p.x * scale) as f32,
                    (p.y * scale) as f32,
                    (p.z * scale) as f32,
                ]
            })
            .collect();
        Ok(Tensor::from_vec(f, (v.len(), 3), &dev)?)
    };
    let base_m = flat3(&inputs.base, s)?;
    let fr: Vec<f32> = inputs
        .frames
        .iter()
        .flat_map(|t| (0..3).flat_map(move |r| (0..3).map(move |c| t[(r, c)] as f32)))
        .collect();
    let frames = Tensor::from_vec(fr, (inputs.frames.len(), 3, 3), &dev)?;
    let t = &data.truth[k];
    let truth: Vec<Vec3> = t.points.iter().map(|p| p * s).collect();
    let colors: Vec<f32> = t.colors.iter().flatten().copied().collect();
    Ok(Frame {
        base_m,
        frames,
        truth_points: flat3(&truth, 1.0)?,
        truth,
        truth_normals: flat3(&t.normals, 1.0)?,
        truth_colors: Tensor::from_vec(colors, (t.len(), 3), &dev)?,
        index: k,
        inputs,
    })
}

fn to_points(t: &Tensor) -> Result<Vec<Vec3>, NetsError> {
    let v = t.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
    Ok(v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect())
}

fn index_tensor(idx: &[usize]) -> Result<Tensor, NetsError> {
    Ok(Tensor::from_vec(
        idx.iter().map(|&i| i as u32).collect::<Vec<_>>(),
        idx.len(),
        &Device::Cpu,
    )?)
}

/// A model to train on the datasets of [`crate::nets::scale::build_dataset`] (decimetres, the seed's unit
/// frames): the default network sizes with PyTorch's initialization drawn from `init_seed`, on
/// `raster`, with `basis`. With [`Basis::Surface`] the network starts by predicting the body
/// itself, points and normals ([`ScaleNet::start_at_body`]), so training starts from the undressed
/// body.
///
/// # Errors
/// [`NetsError::Tensor`] when a tensor cannot be made.
pub fn untrained_model(
    raster: UvRaster,
    basis: Basis,
    init_seed: u64,
) -> Result<ScaleModel, NetsError> {
    let net = ScaleNet::new(ScaleConfig::default(), init_seed)?;
    if basis == Basis::Surface {
        net.start_at_body()?;
    }
    let mut model = ScaleModel::new(net, raster, FrameConvention::UnitEdges, 0.1)?;
    model.basis = basis;
    Ok(model)
}

/// The UV map resolution of the shipped models.
pub const SHIPPED_RESOLUTION: usize = 32;
/// The patch basis of the shipped models.
pub const SHIPPED_BASIS: Basis = Basis::Surface;
/// The seed of the shipped models' initial weights.
pub const SHIPPED_INIT_SEED: u64 = 7;

/// The losses of a run as CSV (header `step,total,s2m,m2s,normal`, a row a step), as
/// `darts scale train --losses` writes them.
pub fn losses_csv(losses: &[StepLoss]) -> String {
    let mut text = String::from("step,total,s2m,m2s,normal\n");
    for l in losses {
        text += &format!("{},{},{},{},{}\n", l.step, l.total, l.s2m, l.m2s, l.normal);
    }
    text
}

/// Metadata key of a checkpoint's step.
pub const STEP_KEY: &str = "darts.scale.step";
/// Metadata key of a checkpoint's generator state.
pub const RNG_KEY: &str = "darts.scale.rng";

/// Trains `model` on the training frames of `data`. When `checkpoint` names an existing file of
/// an earlier run with the same options, training resumes from it; checkpoints are written there
/// every [`TrainOptions::checkpoint_every`] steps and at the end (the model file and, beside it,
/// `NAME.adam` with Adam's moments). `progress` gets every step's loss. Returns the losses.
///
/// # Errors
/// [`NetsError::Invalid`] for bad options or a dataset without training frames or of another
/// body; the errors of [`ScaleModel::inputs`]; [`NetsError::File`] when a checkpoint cannot be
/// written; [`NetsError::Tensor`] when a tensor operation fails.
pub fn train(
    model: &mut ScaleModel,
    data: &ScaleDataset,
    options: &TrainOptions,
    checkpoint: Option<&Path>,
    progress: Option<&dyn Fn(&StepLoss)>,
) -> Result<Vec<StepLoss>, NetsError> {
    options.check()?;
    let train_frames = data.indices(Split::Train);
    if train_frames.is_empty() {
        return Err(NetsError::Invalid(
            "the dataset has no training frame".into(),
        ));
    }
    let frames = train_frames
        .iter()
        .map(|&k| prepare(model, data, k))
        .collect::<Result<Vec<_>, _>>()?;
    let mut adam = Adam::new(&model.net.params, options.learning_rate)?;
    let mut rng = SplitMix64::new(options.seed);
    let mut start = 0;
    if let Some(path) = checkpoint.filter(|p| p.is_file()) {
        let saved = Checkpoint::read(path)?;
        model.net.params.load(&saved.tensors, path)?;
        let basis = saved
            .metadata
            .get(BASIS_KEY)
            .map_or("pixel", String::as_str);
        if basis != model.basis.name() {
            return Err(NetsError::BadFile {
                path: path.to_path_buf(),
                message: format!(
                    "the checkpoint was trained with the {basis} basis, this run asks for {}",
                    model.basis.name()
                ),
            });
        }
        start = saved.value(STEP_KEY)?;
        rng = SplitMix64::new(saved.value(RNG_KEY)?);
        saved.restore_adam(&mut adam, start)?;
    }
    let k = model.raster.n_patches();
    let pixels = frames[0].inputs.pixels.clone();
    let uv = frames[0].inputs.uv.clone();
    let mut losses = Vec::with_capacity(options.steps.saturating_sub(start));
    for step in start..options.steps {
        adam.set_learning_rate(options.learning_rate_at(step));
        let late = step as f64 >= options.late_terms_from * options.steps as f64;
        let picks: Vec<usize> = (0..options.batch)
            .map(|_| rng.below(frames.len() as u64) as usize)
            .collect();
        let m = options.points_per_patch;
        let pq: Vec<f32> = (0..2 * m).map(|_| rng.unit() as f32).collect();
        let raster = &model.raster;
        let surface: Vec<_> = match model.basis {
            Basis::Surface => (0..k)
                .flat_map(|patch| {
                    pq.chunks_exact(2)
                        .map(move |c| raster.surface_point(patch, [c[0], c[1]]))
                })
                .collect(),
            _ => Vec::new(),
        };
        let pq = Tensor::from_vec(pq, (m, 2), &Device::Cpu)?;
        let posmap = Tensor::cat(
            &picks
                .iter()
                .map(|&i| &frames[i].inputs.posmap)
                .collect::<Vec<_>>(),
            0,
        )?;
        let out = model.net.forward(&posmap, &pixels, &uv, &pq, true)?;
        let b = picks.len();
        let per_point = !surface.is_empty();
        let tt = if per_point {
            // Each point in the frame of its own face, [B*K*M, 3, 3], transposed.
            let faces: Vec<FaceId> = surface.iter().map(|&(f, _)| f).collect();
            let to_m = model.frame_units();
            let mut all = Vec::with_capacity(b * k * m * 9);
            for &i in &picks {
                let body = &data.bodies[frames[i].index];
                for t in face_frames(&model.raster, body, &faces, model.convention)? {
                    let t = t * to_m;
                    all.extend((0..3).flat_map(|r| (0..3).map(move |c| t[(c, r)] as f32)));
                }
            }
            Tensor::from_vec(all, (b * k * m, 3, 3), &Device::Cpu)?
        } else {
            // [B*K, 3, 3]: the pixel's frame for all its points.
            let t = Tensor::cat(
                &picks.iter().map(|&i| &frames[i].frames).collect::<Vec<_>>(),
                0,
            )?;
            t.transpose(1, 2)?.contiguous()?
        };
        let local = |x: &Tensor| -> Result<Tensor, NetsError> {
            Ok(if per_point {
                x.reshape((b * k * m, 1, 3))?
                    .matmul(&tt)?
                    .reshape((b * k, m, 3))?
            } else {
                x.reshape((b * k, m, 3))?.matmul(&tt)?
            })
        };
        let offsets = local(&out.residuals)?; // [B*K, M, 3], metres
        let normals = normalize_last(&local(&out.normals)?)?;
        let mut terms = [0f64; 3];
        let mut loss = (offsets.sqr()?.mean_all()? * options.w_rgl)?;
        if options.w_tangent > 0.0 {
            let plane = Tensor::from_vec(vec![1f32, 1.0, 0.0], (1, 3), &Device::Cpu)?;
            let in_plane = out.residuals.reshape(((), 3))?.broadcast_mul(&plane)?;
            let tangent = local(&in_plane)?;
            loss = (loss + (tangent.sqr()?.mean_all()? * options.w_tangent)?)?;
        }
        for (j, &i) in picks.iter().enumerate() {
            let f = &frames[i];
            let basis = if surface.is_empty() {
                f.base_m.unsqueeze(1)? // [K, 1, 3]: the pixel's point for all its points
            } else {
                let s = model.meters_per_unit;
                let b: Vec<f32> = surface
                    .iter()
                    .flat_map(|&at| {
                        let p = model.raster.interpolate(&data.bodies[f.index], at) * s;
                        [p.x as f32, p.y as f32, p.z as f32]
                    })
                    .collect();
                Tensor::from_vec(b, (k, m, 3), &Device::Cpu)?
            };
            let pred = offsets
                .narrow(0, j * k, k)?
                .broadcast_add(&basis)?
                .reshape((k * m, 3))?;
            let pred_n = normals.narrow(0, j * k, k)?.reshape((k * m, 3))?;
            let pred_v = to_points(&pred)?;
            let to_pred = index_tensor(&nearest(&f.truth, &pred_v)?)?;
            let to_truth = index_tensor(&nearest(&pred_v, &f.truth)?)?;
            let s2m = (pred.index_select(&to_pred, 0)? - &f.truth_points)?
                .sqr()?
                .sum(D::Minus1)?
                .mean_all()?;
            let tn = f.truth_normals.index_select(&to_truth, 0)?;
            let gap = (f.truth_points.index_select(&to_truth, 0)? - &pred)?;
            let m2s = (gap * &tn)?.sum(D::Minus1)?.sqr()?.mean_all()?;
            let normal = (&pred_n - &tn)?.abs()?.mean_all()?;
            let mut sample = ((s2m.clone() * options.w_s2m)? + (m2s.clone() * options.w_m2s)?)?;
            if late {
                sample = (sample + (normal.clone() * options.w_normal)?)?;
                if let Some(c) = &out.colors {
                    let pc = c.narrow(0, j, 1)?.reshape((k * m, 3))?;
                    let lc = (pc - f.truth_colors.index_select(&to_truth, 0)?)?
                        .abs()?
                        .mean_all()?;
                    sample = (sample + (lc * options.w_color)?)?;
                }
            }
            loss = (loss + (sample / b as f64)?)?;
            for (acc, t) in terms.iter_mut().zip([&s2m, &m2s, &normal]) {
                *acc += f64::from(t.to_scalar::<f32>()?) / b as f64;
            }
        }
        let total = f64::from(loss.to_scalar::<f32>()?);
        if !total.is_finite() {
            return Err(NetsError::Invalid(format!(
                "the loss became {total} at step {}",
                step + 1
            )));
        }
        let grads = loss.backward()?;
        adam.step(&grads)?;
        let record = StepLoss {
            step: step + 1,
            total,
            s2m: terms[0],
            m2s: terms[1],
            normal: terms[2],
        };
        if let Some(p) = progress {
            p(&record);
        }
        losses.push(record);
        let due = options.checkpoint_every > 0 && (step + 1) % options.checkpoint_every == 0;
        if let Some(path) = checkpoint.filter(|_| due || step + 1 == options.steps) {
            let mut meta = HashMap::new();
            meta.insert(STEP_KEY.to_string(), (step + 1).to_string());
            meta.insert(RNG_KEY.to_string(), rng.state().to_string());
            write_checkpoint(path, &model.to_bytes(meta)?, &adam)?;
        }
    }
    model.refresh()?;
    Ok(losses)
}
