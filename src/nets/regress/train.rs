//! Training the feature-line regressor (DARTs supplementary section 3.2, scaled to a CPU): Adam,
//! the objective of [`regress_loss`] with the circularity term on for the first epochs only,
//! seeded shuffling, the template and ground-truth lines randomly upsampled every step, and
//! checkpoints that resume exactly (weights, running statistics, Adam's moments and the step; the
//! shuffles and the upsampling factors are functions of the seed and the epoch or step).

use std::collections::HashMap;
use std::path::Path;

use super::error::RegressError;
use super::loss::{regress_loss, LossTerms, LossWeights};
use super::model::RegressNet;
use super::pool::CameraBatch;
use super::training_set::{
    batch_of, by_category, check_samples, template_graph, upsampled_points, TemplatesByCategory,
    TrainSample,
};
use crate::nets::shared::adam::{check_common_options, Adam};
use crate::nets::shared::checkpoint::{write_checkpoint, Checkpoint};
use crate::rng::SplitMix64;
use candle_core::Tensor;

/// Options of [`train`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressTrainOptions {
    /// Passes over the samples (paper: 30).
    pub epochs: usize,
    /// Stop after this many steps in all, if given (a step is one batch).
    pub max_steps: Option<usize>,
    /// Samples per step.
    pub batch: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Seed of the shuffles and the upsampling factors.
    pub seed: u64,
    /// The epochs `0..circularity_epochs` use `weights.w_circ`, the later ones 0 (paper: 5).
    pub circularity_epochs: usize,
    /// Smallest random upsampling factor of the lines (paper: 8).
    pub upsample_min: usize,
    /// Largest random upsampling factor of the lines (paper: 18).
    pub upsample_max: usize,
    /// The loss weights (`w_circ` is the weight of the circularity epochs).
    pub weights: LossWeights,
    /// Steps between checkpoints (0: only at the end).
    pub checkpoint_every: usize,
}

impl Default for RegressTrainOptions {
    fn default() -> Self {
        Self {
            epochs: 30,
            max_steps: None,
            batch: 8,
            learning_rate: 1e-4,
            seed: 2024,
            circularity_epochs: 5,
            upsample_min: 8,
            upsample_max: 18,
            weights: LossWeights::default(),
            checkpoint_every: 100,
        }
    }
}

impl RegressTrainOptions {
    /// The recipe of the shipped weights (`data/regress/weights.safetensors`, and
    /// `darts regress train`'s defaults), for the CPU: 12 epochs at a learning rate of 1e-3, the
    /// circularity loss (weight 1) for the first 2, the lines upsampled 1 to 2 times.
    /// [`RegressTrainOptions::default`] is the paper's schedule (30 epochs at 1e-4, circularity
    /// for 5, upsampling 8 to 18), for a GPU's budget.
    pub fn shipped() -> Self {
        Self {
            epochs: 12,
            learning_rate: 1e-3,
            circularity_epochs: 2,
            upsample_min: 1,
            upsample_max: 2,
            weights: LossWeights {
                w_circ: 1.0,
                ..LossWeights::default()
            },
            ..Self::default()
        }
    }

    /// Checks every option.
    ///
    /// # Errors
    /// [`RegressError::Train`] naming the option out of range.
    pub fn check(&self) -> Result<(), RegressError> {
        let w = &self.weights;
        check_common_options(
            self.batch,
            self.learning_rate,
            &[
                ("lambda_edge", w.lambda_edge),
                ("w_ce", w.w_ce),
                ("w_circ", w.w_circ),
                ("w_class", w.w_class),
            ],
        )
        .map_err(RegressError::Train)?;
        if self.upsample_min == 0 || self.upsample_min > self.upsample_max || self.upsample_max > 64
        {
            return Err(RegressError::Train(format!(
                "upsampling {}..={} is not a range within 1..=64",
                self.upsample_min, self.upsample_max
            )));
        }
        Ok(())
    }

    /// The circularity weight of `epoch` (0-based).
    pub fn w_circ(&self, epoch: usize) -> f64 {
        if epoch < self.circularity_epochs {
            self.weights.w_circ
        } else {
            0.0
        }
    }
}

/// One step's loss.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StepLoss {
    /// The step (1-based, counted from the start of training, also across a resume).
    pub step: usize,
    /// Its epoch (0-based).
    pub epoch: usize,
    /// The circularity weight it used.
    pub w_circ: f64,
    /// The loss and its terms, averaged over the step's samples.
    pub terms: LossTerms,
}

/// Metadata key of a checkpoint's step.
pub const STEP_KEY: &str = "darts.regress.step";
/// Metadata key of a checkpoint's training seed.
pub const SEED_KEY: &str = "darts.regress.seed";

/// Steps per epoch for `n` samples.
fn steps_per_epoch(n: usize, batch: usize) -> usize {
    n.div_ceil(batch)
}

/// The generator of item `index` of stream `stream` of `seed` (independent of every other draw,
/// so that a resumed run needs only the step).
fn stream(seed: u64, stream: u64, index: usize) -> SplitMix64 {
    let mut g = SplitMix64::new(
        seed.wrapping_add(stream.wrapping_mul(0x9e37_79b9_7f4a_7c15))
            .wrapping_add((index as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)),
    );
    SplitMix64::new(g.next_u64())
}

/// The sample order of `epoch`: a seeded Fisher-Yates shuffle of `0..n`.
fn permutation(seed: u64, epoch: usize, n: usize) -> Vec<usize> {
    let mut g = stream(seed, 1, epoch);
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = g.below(i as u64 + 1) as usize;
        p.swap(i, j);
    }
    p
}

/// Trains `net` on `samples`, moving the lines `templates[category]` of each sample's category.
/// When `checkpoint` names an existing file of an earlier run with the same seed, training
/// resumes from it; checkpoints are written there every
/// [`RegressTrainOptions::checkpoint_every`] steps and at the end: the network's weights file
/// ([`RegressNet::save`]'s format, with the step) and beside it `NAME.adam` with Adam's
/// moments, both in one [`crate::io::atomic::Transaction`]. `progress` gets every step's loss.
/// Returns the losses of the steps run.
///
/// # Errors
/// [`RegressError::Train`] for bad options, a checkpoint of another seed or a loss that is not
/// finite; the sample errors ([`RegressError::NoSamples`], [`RegressError::NoTemplate`],
/// [`RegressError::Sample`]); the errors of [`RegressNet::forward`] and of
/// [`regress_loss`]; [`RegressError::ConfigMismatch`] for a checkpoint of another
/// configuration; [`RegressError::Nets`] when a checkpoint cannot be read or written.
pub fn train(
    net: &mut RegressNet,
    samples: &[TrainSample],
    templates: &TemplatesByCategory,
    options: &RegressTrainOptions,
    checkpoint: Option<&Path>,
    progress: &mut dyn FnMut(&StepLoss),
) -> Result<Vec<StepLoss>, RegressError> {
    options.check()?;
    let checked = check_samples(net, samples, templates)?;
    let n = checked.len();
    let per_epoch = steps_per_epoch(n, options.batch);
    let mut total = options.epochs * per_epoch;
    if let Some(m) = options.max_steps {
        total = total.min(m);
    }
    let mut adam = Adam::new(&net.params, options.learning_rate)?;
    let mut start = 0;
    if let Some(path) = checkpoint.filter(|p| p.is_file()) {
        start = resume(net, &mut adam, options.seed, path)?;
    }
    let span = (options.upsample_max - options.upsample_min + 1) as u64;
    let mut order: Option<(usize, Vec<usize>)> = None;
    let mut losses = Vec::with_capacity(total.saturating_sub(start));
    for step in start..total {
        let epoch = step / per_epoch;
        if order.as_ref().is_none_or(|(e, _)| *e != epoch) {
            order = Some((epoch, permutation(options.seed, epoch, n)));
        }
        let perm = order.as_ref().map(|(_, p)| p.as_slice()).unwrap_or(&[]);
        let first = (step % per_epoch) * options.batch;
        let picks = &perm[first..(first + options.batch).min(n)];
        let mut weights = options.weights;
        weights.w_circ = options.w_circ(epoch);
        let mut factors = stream(options.seed, 2, step);
        let mut loss = None;
        let mut terms = LossTerms::default();
        // The backbone runs once on the whole step's batch: its batch norms then see every
        // category of the batch (normalizing within one category's group would remove what tells
        // the categories apart); each group then moves its template's lines.
        let (images, cameras) = batch_of(&checked, picks)?;
        let features = net.backbone.forward(&images, true)?;
        for (category, group) in by_category(&checked, picks) {
            let factor = options.upsample_min + factors.below(span) as usize;
            let lines = template_graph(&templates[category], factor, net.config.slots)?;
            let rows: Vec<u32> = group
                .iter()
                .filter_map(|i| picks.iter().position(|p| p == i))
                .map(|r| r as u32)
                .collect();
            let index = Tensor::new(rows.as_slice(), images.device())?;
            let group_features = features
                .iter()
                .map(|f| f.index_select(&index, 0))
                .collect::<Result<Vec<_>, _>>()?;
            let group_cameras: Vec<_> = rows.iter().map(|&r| cameras[r as usize].clone()).collect();
            let cams = CameraBatch::new(
                &group_cameras,
                group.len(),
                (net.config.height, net.config.width),
            )?;
            let out = net.forward_features(group_features, &cams, &lines)?;
            let targets: Vec<Vec<_>> = group
                .iter()
                .map(|&i| {
                    let t = &checked[i].targets;
                    t.iter().map(|l| upsampled_points(l, factor)).collect()
                })
                .collect();
            let cats = vec![category; group.len()];
            let (l, t) = regress_loss(&out, &lines, &targets, &cats, &weights)?;
            let share = group.len() as f64 / picks.len() as f64;
            let l = (l * share)?;
            loss = Some(match loss {
                Some(acc) => (acc + l)?,
                None => l,
            });
            terms.total += t.total * share;
            terms.chamfer += t.chamfer * share;
            terms.edge += t.edge * share;
            terms.circularity += t.circularity * share;
            terms.classification += t.classification * share;
        }
        let loss = loss.ok_or_else(|| RegressError::Train("a step without samples".into()))?;
        if !terms.total.is_finite() {
            return Err(RegressError::Train(format!(
                "the loss became {} at step {}",
                terms.total,
                step + 1
            )));
        }
        let grads = loss.backward()?;
        adam.step(&grads)?;
        let record = StepLoss {
            step: step + 1,
            epoch,
            w_circ: weights.w_circ,
            terms,
        };
        progress(&record);
        losses.push(record);
        let due = options.checkpoint_every > 0 && (step + 1) % options.checkpoint_every == 0;
        if let Some(path) = checkpoint.filter(|_| due || step + 1 == total) {
            save_checkpoint(net, &adam, options.seed, step + 1, path)?;
        }
    }
    Ok(losses)
}

/// Writes the network and Adam's moments after `step` steps, together.
fn save_checkpoint(
    net: &RegressNet,
    adam: &Adam,
    seed: u64,
    step: usize,
    path: &Path,
) -> Result<(), RegressError> {
    let mut meta = HashMap::new();
    meta.insert(STEP_KEY.to_string(), step.to_string());
    meta.insert(SEED_KEY.to_string(), seed.to_string());
    Ok(write_checkpoint(path, &net.to_bytes(meta)?, adam)?)
}

/// Loads the checkpoint `path` into `net` and `adam`; returns its step.
fn resume(
    net: &RegressNet,
    adam: &mut Adam,
    seed: u64,
    path: &Path,
) -> Result<usize, RegressError> {
    let saved = Checkpoint::read(path)?;
    net.restore(&saved.tensors, &saved.metadata, path)?;
    let step: usize = saved.value(STEP_KEY)?;
    let run_seed: u64 = saved.value(SEED_KEY)?;
    if run_seed != seed {
        return Err(RegressError::Train(format!(
            "{}: the checkpoint is of a run with seed {run_seed}, not {seed}",
            path.display()
        )));
    }
    saved.restore_adam(adam, step)?;
    Ok(step)
}
