//! `darts regress`: the command line of the feature-line regressor plug-in
//! ([`darts::nets::regress`]): its synthetic dataset ([`darts::nets::regress::dataset::generate`]),
//! training ([`darts::nets::regress::train`]), evaluation ([`darts::nets::regress::evaluate`]) and
//! prediction ([`darts::nets::regress::predict`]); and `darts reconstruct`
//! ([`darts::nets::regress::reconstruct`]).

use std::path::PathBuf;

use darts::nets::regress::dataset::{
    contact_sheet, generate, PoseSpec, RegressDataOptions, RegressDataset,
};
use darts::nets::regress::{
    category_index, category_of, evaluate, image_tensor, lines_picture, load_split, predict,
    reconstruct_benchmark, train, ConfigOverrides, LinesPanel, LossWeights, PredictInputs,
    RegressConfig, RegressNet, RegressTemplates, RegressTrainOptions, LINE_SLOTS,
};
use darts::nets::shared::Split;
use darts::template::Category;

use darts::io::atomic::{check_files, check_run_folder};

use super::args::RootArg;
use super::progress;
use super::ranges;

/// `darts regress` sub-commands.
#[derive(clap::Subcommand, Debug)]
pub enum RegressAction {
    /// Render the synthetic dataset (warped, posed garments from random viewpoints, with cameras
    /// and ground-truth feature lines) into a folder, with `contact_sheet.png` in it.
    Data(DataArgs),
    /// Train the regressor on a dataset's train split (resumes from --weights when it exists).
    Train(TrainArgs),
    /// Evaluate weights on a dataset split: per-line chamfer of the template, the STM output and
    /// the prediction, circularity, and the classifier's accuracy per category.
    Eval(EvalArgs),
    /// Predict one image's category and feature lines (dataset frame) into a lines JSON file.
    Predict(PredictArgs),
    /// Benchmark `darts reconstruct` on a dataset's A-pose test samples: surface chamfer (mm) to
    /// the ground truth of the fit to the predicted lines, to the true lines and to no moved line.
    EvalReconstruct(EvalReconstructArgs),
    /// Write one dataset sample as `darts reconstruct` input: image.png (RGBA, the mask as
    /// alpha), camera.json, lines.json (ground truth) and sample.json.
    Export(ExportArgs),
}

/// `darts regress data` options.
#[derive(clap::Args, Debug, Clone)]
pub struct DataArgs {
    /// Output folder (created; an existing dataset folder is replaced).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Samples in all.
    #[arg(long, default_value_t = RegressDataOptions::default().count, value_parser = ranges::dataset_count)]
    pub count: usize,
    /// Image width and height, pixels.
    #[arg(long, default_value_t = RegressDataOptions::default().size, value_parser = ranges::image_side)]
    pub size: u32,
    /// Seed of everything random.
    #[arg(long, default_value_t = RegressDataOptions::default().seed)]
    pub seed: u64,
    /// Poses, comma-separated: a-pose, t-pose, clip:N (N frames of the bundled clip).
    #[arg(long, value_delimiter = ',', default_value = "a-pose,t-pose,clip:6")]
    pub poses: Vec<PoseSpec>,
    /// Warps per category.
    #[arg(long, default_value_t = RegressDataOptions::default().warps, value_parser = ranges::parts)]
    pub warps: usize,
    /// Warps per category held out for the test split.
    #[arg(long, default_value_t = RegressDataOptions::default().held_out_warps, value_parser = ranges::parts)]
    pub held_out: usize,
    /// Draw the body too (the mask is then the visible garment).
    #[arg(long)]
    pub body: bool,
    /// Samples on the contact sheet.
    #[arg(long, default_value_t = 6, value_parser = ranges::parts)]
    pub sheet: usize,
    #[command(flatten)]
    pub root: RootArg,
}

/// Runs a `darts regress` action.
pub fn run(action: &RegressAction) -> darts::Result<()> {
    match action {
        RegressAction::Data(args) => run_data(args),
        RegressAction::Train(args) => run_train(args),
        RegressAction::Eval(args) => run_eval(args),
        RegressAction::Predict(args) => run_predict(args),
        RegressAction::EvalReconstruct(args) => run_eval_reconstruct(args),
        RegressAction::Export(args) => run_export(args),
    }
}

fn run_data(args: &DataArgs) -> darts::Result<()> {
    let options = RegressDataOptions {
        count: args.count,
        size: args.size,
        seed: args.seed,
        poses: args.poses.clone(),
        warps: args.warps,
        held_out_warps: args.held_out,
        body: args.body,
        ..RegressDataOptions::default()
    };
    options.check()?;
    check_files(&[("-o/--output", args.output.as_path())], &[])?;
    let bar = progress::bar(options.count, progress::REGRESS_DATA);
    let start = std::time::Instant::now();
    let tick = |done: usize, _total: usize| bar.set_position(done as u64);
    let manifest = generate(&args.root, &options, &args.output, Some(&tick));
    bar.finish_and_clear();
    let manifest = manifest?;
    let seconds = start.elapsed().as_secs_f64();
    let data = RegressDataset::load(&args.output)?;
    let n = data.len();
    let shown: Vec<usize> = (0..args.sheet.min(n))
        .map(|i| i * n / args.sheet.min(n))
        .collect();
    let sheet = contact_sheet(&data, &shown)?;
    let sheet_path = args.output.join("contact_sheet.png");
    darts::render::save_png(&sheet_path, &sheet)?;
    println!(
        "regress data: {n} samples ({} train, {} test) of {}x{} px, {} poses, {} warps; {:.1} s ({:.1} samples/s); wrote {} and {}",
        data.indices(Split::Train).len(),
        data.indices(Split::Test).len(),
        manifest.width,
        manifest.height,
        manifest.poses.len(),
        manifest.warps.len(),
        seconds,
        n as f64 / seconds.max(1e-9),
        args.output.display(),
        sheet_path.display()
    );
    Ok(())
}

/// The network sizes on the command line.
#[derive(clap::Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Network sizes: `small` (the CPU default), `seed` (ResNet-50, N_x = 6) or a JSON file of a
    /// configuration; the image size is the dataset's.
    #[arg(long, default_value = "small")]
    pub config: String,
    /// Crease regression blocks (N_y), instead of the configuration's.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub crbs: Option<u16>,
    /// GResNet blocks per crease regression block (N_x), instead of the configuration's.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=32))]
    pub gres_blocks: Option<u16>,
    /// Move the vertices by a graph convolution instead of the GCN-guided STM (Table 1 ablation).
    #[arg(long)]
    pub no_gcn_stm: bool,
}

impl ConfigArgs {
    /// The configuration asked for, for images of `width` x `height`.
    fn config(&self, width: u32, height: u32) -> darts::Result<RegressConfig> {
        let overrides = ConfigOverrides {
            crbs: self.crbs.map(usize::from),
            gres_blocks: self.gres_blocks.map(usize::from),
            no_gcn_stm: self.no_gcn_stm,
        };
        Ok(RegressConfig::named(
            &self.config,
            width,
            height,
            &overrides,
        )?)
    }
}

/// `darts regress train` options.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainArgs {
    /// Dataset folder (`darts regress data`); its train split is used.
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// Weights file (safetensors) written at every checkpoint and at the end, with `NAME.adam`
    /// beside it; an existing one of the same configuration and seed is resumed.
    #[arg(long)]
    pub weights: PathBuf,
    #[command(flatten)]
    pub net: ConfigArgs,
    /// Passes over the train split.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().epochs, value_parser = ranges::parts)]
    pub epochs: usize,
    /// Stop after this many steps in all (a step is one batch).
    #[arg(long, value_parser = ranges::samples)]
    pub max_steps: Option<usize>,
    /// Images per step.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().batch, value_parser = ranges::parts)]
    pub batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().learning_rate, value_parser = ranges::positive)]
    pub lr: f64,
    /// Seed of the weights, the shuffles and the upsampling.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().seed)]
    pub seed: u64,
    /// Epochs with the circularity loss on (w_circ, then 0).
    #[arg(long, default_value_t = RegressTrainOptions::shipped().circularity_epochs, value_parser = ranges::parts_or_none)]
    pub circularity_epochs: usize,
    /// The circularity weight of those epochs.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().weights.w_circ, value_parser = ranges::non_negative)]
    pub w_circ: f64,
    /// Weight of the classifier's cross-entropy.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().weights.w_class, value_parser = ranges::non_negative)]
    pub w_class: f64,
    /// Smallest random upsampling factor of the lines per step.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().upsample_min, value_parser = ranges::upsampling)]
    pub upsample_min: usize,
    /// Largest random upsampling factor of the lines per step.
    #[arg(long, default_value_t = RegressTrainOptions::shipped().upsample_max, value_parser = ranges::upsampling)]
    pub upsample_max: usize,
    /// Steps between checkpoints (0: only at the end).
    #[arg(long, default_value_t = RegressTrainOptions::shipped().checkpoint_every, value_parser = ranges::parts_or_none)]
    pub checkpoint_every: usize,
    /// Write every step's losses to this JSON file at the end.
    #[arg(long)]
    pub log: Option<PathBuf>,
    #[command(flatten)]
    pub root: RootArg,
}

/// The samples of `split` of the dataset `dir`, with a progress bar.
fn load_samples(
    dir: &std::path::Path,
    split: Split,
) -> darts::Result<(RegressDataset, Vec<darts::nets::regress::TrainSample>)> {
    let data = RegressDataset::load(dir)?;
    let n = data.indices(split).len();
    let b = progress::bar(n, progress::READING_SAMPLES);
    let samples = load_split(&data, split, &|done, _| b.set_position(done as u64));
    b.finish_and_clear();
    Ok((data, samples?))
}

fn run_train(args: &TrainArgs) -> darts::Result<()> {
    // --weights is read too (the checkpoint a run resumes from): it is an output here.
    let mut outputs = vec![("--weights", args.weights.as_path())];
    outputs.extend(args.log.as_deref().map(|p| ("--log", p)));
    let config = std::path::Path::new(&args.net.config);
    let mut inputs = vec![("--data", args.data.as_path())];
    inputs.extend(config.is_file().then_some(("--config", config)));
    check_files(&outputs, &inputs)?;
    let options = RegressTrainOptions {
        epochs: args.epochs,
        max_steps: args.max_steps,
        batch: args.batch,
        learning_rate: args.lr,
        seed: args.seed,
        circularity_epochs: args.circularity_epochs,
        upsample_min: args.upsample_min,
        upsample_max: args.upsample_max,
        weights: LossWeights {
            w_circ: args.w_circ,
            w_class: args.w_class,
            ..RegressTrainOptions::shipped().weights
        },
        checkpoint_every: args.checkpoint_every,
    };
    options.check()?;
    let templates = RegressTemplates::load(&args.root)?;
    let (data, samples) = load_samples(&args.data, Split::Train)?;
    let config = args.net.config(data.manifest.width, data.manifest.height)?;
    let mut net = RegressNet::new(config, args.seed)?;
    let per_epoch = samples.len().div_ceil(options.batch);
    let total = args.max_steps.map_or(per_epoch * options.epochs, |m| {
        m.min(per_epoch * options.epochs)
    });
    let b = progress::bar(total, progress::REGRESS_TRAIN);
    let start = std::time::Instant::now();
    let mut images = 0usize;
    let mut first_step = None;
    let mut progress = |s: &darts::nets::regress::StepLoss| {
        first_step.get_or_insert(s.step);
        images += options.batch.min(samples.len());
        b.set_position(s.step as u64);
        b.set_message(format!(
            "epoch {} loss {:.4} (chamfer {:.4}, class {:.3})",
            s.epoch + 1,
            s.terms.total,
            s.terms.chamfer,
            s.terms.classification
        ));
    };
    let losses = train(
        &mut net,
        &samples,
        &templates.lines,
        &options,
        Some(&args.weights),
        &mut progress,
    );
    b.finish_and_clear();
    let losses = losses?;
    let seconds = start.elapsed().as_secs_f64();
    if let Some(path) = &args.log {
        darts::template::write_json(path, &losses)?;
    }
    match (losses.first(), losses.last()) {
        (Some(first), Some(last)) => println!(
            "regress train: steps {}..={} of {total} on {} images; loss {:.4} -> {:.4} (chamfer {:.4} -> {:.4}); {:.1} s, {:.2} images/s; wrote {}",
            first.step,
            last.step,
            samples.len(),
            first.terms.total,
            last.terms.total,
            first.terms.chamfer,
            last.terms.chamfer,
            seconds,
            images as f64 / seconds.max(1e-9),
            args.weights.display()
        ),
        _ => println!(
            "regress train: {} already holds all {total} steps; nothing to do",
            args.weights.display()
        ),
    }
    Ok(())
}

/// `darts regress eval` options.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Dataset folder (`darts regress data`).
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// Weights file (`darts regress train`).
    #[arg(long, default_value = "data/regress/weights.safetensors", value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// The split evaluated.
    #[arg(long, default_value = "test", value_parser = super::names::named::<Split>())]
    pub split: Split,
    /// Upsampling factor of the template lines.
    #[arg(long, default_value_t = 1, value_parser = ranges::upsampling)]
    pub upsample: usize,
    /// Write the evaluation as JSON here too.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Draw images of the split with their template (gray), true (green) and predicted (red)
    /// lines into this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Images drawn into --png (spread over the split).
    #[arg(long, default_value_t = 8, value_parser = ranges::parts)]
    pub show: usize,
    /// Draw these dataset samples into --png instead (comma-separated indices).
    #[arg(long, value_delimiter = ',')]
    pub samples: Vec<usize>,
    #[command(flatten)]
    pub root: RootArg,
}

fn run_eval(args: &EvalArgs) -> darts::Result<()> {
    let mut outputs = Vec::new();
    outputs.extend(args.output.as_deref().map(|p| ("-o/--output", p)));
    outputs.extend(args.png.as_deref().map(|p| ("--png", p)));
    check_files(
        &outputs,
        &[
            ("--data", args.data.as_path()),
            ("--weights", args.weights.as_path()),
        ],
    )?;
    let net = RegressNet::load(&args.weights)?;
    let templates = RegressTemplates::load(&args.root)?;
    let (data, samples) = load_samples(&args.data, args.split)?;
    let start = std::time::Instant::now();
    let eval = evaluate(&net, &samples, &templates.lines, args.upsample, 8)?;
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "regress eval: {} images, {} lines ({:?} split), chamfer in dm (mean over lines):",
        samples.len(),
        eval.lines,
        args.split
    );
    println!(
        "{:<16} {:>6} {:>9} {:>9} {:>11} {:>11}",
        "line", "lines", "template", "stm", "prediction", "circularity"
    );
    for s in &eval.slots {
        println!(
            "{:<16} {:>6} {:>9.4} {:>9.4} {:>11.4} {:>11.4}",
            LINE_SLOTS.get(s.slot).copied().unwrap_or("?"),
            s.lines,
            s.template,
            s.stm,
            s.prediction,
            s.circularity
        );
    }
    println!(
        "{:<16} {:>6} {:>9.4} {:>9.4} {:>11.4} {:>11.4}",
        "all", eval.lines, eval.template, eval.stm, eval.prediction, eval.circularity
    );
    let picks = data.indices(args.split);
    let loops: Vec<String> = eval
        .loops
        .iter()
        .map(|&(i, slot, w)| {
            let line = LINE_SLOTS.get(slot).copied().unwrap_or("?");
            format!("sample {} {line} ({w:.2} turns)", picks[i])
        })
        .collect();
    println!(
        "predicted lines not winding once: {} of {}{}{}",
        eval.loops.len(),
        eval.lines,
        if loops.is_empty() { "" } else { ": " },
        loops.join(", ")
    );
    println!(
        "{:<20} {:>8} {:>8} {:>9}",
        "category", "images", "correct", "accuracy"
    );
    for c in &eval.categories {
        println!(
            "{:<20} {:>8} {:>8} {:>8.1}%",
            category_of(c.category)?.name(),
            c.samples,
            c.correct,
            100.0 * c.accuracy()
        );
    }
    println!(
        "{:.2} s, {:.1} ms per image",
        seconds,
        1000.0 * seconds / samples.len().max(1) as f64
    );
    let mut tx = darts::io::atomic::Transaction::new();
    if let Some(path) = &args.output {
        darts::template::stage_json(&mut tx, path, &eval)?;
    }
    if let Some(path) = &args.png {
        let n = args.show.min(picks.len());
        let shown: Vec<usize> = if args.samples.is_empty() {
            (0..n).map(|i| picks[i * picks.len() / n]).collect()
        } else {
            args.samples.clone()
        };
        let panels = shown
            .iter()
            .map(|&k| {
                let s = data.sample(k)?;
                let c = s.record.category;
                let image = image_tensor(&s.images.shaded)?;
                let p = predict(&net, &image, &s.camera, &templates, Some(c))?;
                Ok(LinesPanel {
                    title: format!("{} {}", s.index, c),
                    image: s.images.shaded,
                    camera: s.camera,
                    template: templates.of(c).iter().map(|(_, l)| l.clone()).collect(),
                    truth: s.lines,
                    prediction: p.lines,
                })
            })
            .collect::<darts::Result<Vec<_>>>()?;
        let png = darts::render::encode_png(&lines_picture(&panels, 4))
            .map_err(|e| darts::io::FileError::io(path, e))?;
        tx.write_bytes(path, &png)?;
    }
    tx.commit()?;
    Ok(())
}

/// `darts regress predict` options.
#[derive(clap::Args, Debug, Clone)]
pub struct PredictArgs {
    /// The garment image (PNG, RGB or RGBA, the network's size, black background).
    #[arg(long, value_parser = super::InputPath)]
    pub image: PathBuf,
    /// Its camera (JSON, dataset frame).
    #[arg(long, value_parser = super::InputPath)]
    pub camera: PathBuf,
    /// Weights file.
    #[arg(long, default_value = "data/regress/weights.safetensors", value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// Use this category's template instead of the classifier's choice.
    #[arg(long)]
    pub category: Option<String>,
    /// Output lines JSON (the form `darts fit --lines` reads), dataset frame.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub root: RootArg,
}

fn run_predict(args: &PredictArgs) -> darts::Result<()> {
    check_files(
        &[("-o/--output", args.output.as_path())],
        &[
            ("--image", args.image.as_path()),
            ("--camera", args.camera.as_path()),
            ("--weights", args.weights.as_path()),
        ],
    )?;
    let l = PredictInputs::load(
        &args.weights,
        &args.image,
        &args.camera,
        args.category.as_deref(),
        &args.root,
    )?;
    let start = std::time::Instant::now();
    let p = predict(
        &l.net,
        &image_tensor(&l.image)?,
        &l.camera,
        &l.templates,
        l.category,
    )?;
    let ms = 1000.0 * start.elapsed().as_secs_f64();
    darts::nets::regress::check_finite_lines(&args.weights, &p.lines)?;
    darts::fit::files::write_target_lines(&args.output, &p.lines)?;
    let prob = p.probabilities[category_index(p.classified)];
    println!(
        "regress predict: {} (classifier: {} at {:.1}%), {} lines; {:.0} ms; wrote {}",
        p.category,
        p.classified,
        100.0 * prob,
        p.lines.len(),
        ms,
        args.output.display()
    );
    Ok(())
}

/// `darts regress eval-reconstruct` options.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalReconstructArgs {
    /// Dataset folder (`darts regress data`, with the A-pose among its poses).
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// Weights file.
    #[arg(long, default_value = "data/regress/weights.safetensors", value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// A-pose test samples per category.
    #[arg(long, default_value_t = 3, value_parser = ranges::parts)]
    pub per_category: usize,
    #[command(flatten)]
    pub stop: super::reconstruct::ReconstructStopArgs,
    /// Soft line handles with this weight (default: hard handles, as `darts reconstruct`).
    #[arg(long, value_parser = ranges::positive)]
    pub handle_weight: Option<f64>,
    /// Write the rows as JSON here too.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub root: RootArg,
}

fn run_eval_reconstruct(args: &EvalReconstructArgs) -> darts::Result<()> {
    let outputs: Vec<(&str, &std::path::Path)> = args
        .output
        .as_deref()
        .map(|p| ("-o/--output", p))
        .into_iter()
        .collect();
    check_files(
        &outputs,
        &[
            ("--data", args.data.as_path()),
            ("--weights", args.weights.as_path()),
        ],
    )?;
    let net = RegressNet::load(&args.weights)?;
    let data = RegressDataset::load(&args.data)?;
    let options = darts::fit::FitOptions {
        handles: args
            .handle_weight
            .map_or(darts::fit::HandleMode::Hard, darts::fit::HandleMode::Soft),
        ..args.stop.options()
    };
    let b = progress::bar(0, progress::EVAL_RECONSTRUCT);
    let rows = reconstruct_benchmark(
        &net,
        &args.weights,
        &data,
        &args.root,
        &options,
        args.per_category,
        &|d, t| {
            b.set_length(t as u64);
            b.set_position(d as u64);
        },
    );
    b.finish_and_clear();
    let rows = rows?;
    println!(
        "eval-reconstruct: {} A-pose test samples, surface chamfer to the ground truth, mm (mean per category):",
        rows.len()
    );
    println!(
        "{:<20} {:>4} {:>9} {:>9} {:>10} {:>9} {:>11} {:>8}",
        "category", "n", "template", "no lines", "predicted", "true", "classified", "fit s"
    );
    let mut cats: Vec<Category> = rows.iter().map(|r| r.category).collect();
    cats.dedup();
    let mean = |rs: &[&darts::nets::regress::ReconstructRow],
                f: fn(&darts::nets::regress::ReconstructRow) -> f64| {
        rs.iter().map(|r| f(r)).sum::<f64>() / rs.len().max(1) as f64
    };
    let all: Vec<&_> = rows.iter().collect();
    for (name, rs) in cats
        .iter()
        .map(|c| {
            (
                c.name(),
                rows.iter().filter(|r| r.category == *c).collect::<Vec<_>>(),
            )
        })
        .chain(std::iter::once(("all", all)))
    {
        println!(
            "{:<20} {:>4} {:>9.1} {:>9.1} {:>10.1} {:>9.1} {:>8}/{:<2} {:>8.2}",
            name,
            rs.len(),
            mean(&rs, |r| r.template_mm),
            mean(&rs, |r| r.no_lines_mm),
            mean(&rs, |r| r.predicted_mm),
            mean(&rs, |r| r.truth_mm),
            rs.iter().filter(|r| r.classified).count(),
            rs.len(),
            mean(&rs, |r| r.fit_seconds),
        );
    }
    println!(
        "median prediction {:.0} ms per image",
        1000.0 * median(rows.iter().map(|r| r.predict_seconds).collect())
    );
    if let Some(path) = &args.output {
        darts::template::write_json(path, &rows)?;
    }
    Ok(())
}

/// The median of `v` (0 for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// `darts regress export` options.
#[derive(clap::Args, Debug, Clone)]
pub struct ExportArgs {
    /// Dataset folder.
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// The sample's index.
    #[arg(long)]
    pub sample: usize,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
}

fn run_export(args: &ExportArgs) -> darts::Result<()> {
    check_files(
        &[("-o/--output", args.output.as_path())],
        &[("--data", args.data.as_path())],
    )?;
    check_run_folder(
        "-o/--output",
        &args.output,
        &["image.png", "camera.json", "lines.json", "sample.json"],
        args.force,
    )?;
    let data = RegressDataset::load(&args.data)?;
    let mut tx = darts::io::atomic::Transaction::new();
    data.stage_export(args.sample, &mut tx, &args.output)?;
    tx.commit()?;
    let r = &data.manifest.samples[args.sample];
    println!(
        "regress export: sample {} ({}, {:?} split) into {}",
        args.sample,
        r.category,
        r.split,
        args.output.display()
    );
    Ok(())
}
