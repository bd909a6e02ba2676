//! `darts scale`: the command line of the SCALE plug-in ([`darts::nets::scale`]): inference on
//! the bundled body ([`darts::nets::scale::infer`]) and the training data
//! ([`darts::nets::scale::build_dataset`]).

use std::ops::Range;
use std::path::PathBuf;

use darts::io::atomic::check_files;
use darts::nets::scale::infer::{infer, write_inference, BodyFiles, PoseChoice, ScaleBody};
use darts::nets::scale::{build_dataset, DatasetOptions, ScaleDataset, Truth, UvLayout, UvRaster};
use darts::nets::scale::{
    evaluate, losses_csv, train, untrained_model, Basis, Sampling, ScaleModel,
};
use darts::nets::scale::{
    StepLoss, TrainOptions, SHIPPED_BASIS, SHIPPED_INIT_SEED, SHIPPED_RESOLUTION,
};
use darts::template::Category;

use super::args::RootArg;
use super::progress;

/// `darts scale` sub-commands (one variant per action; add more here).
#[derive(clap::Subcommand, Debug)]
pub enum ScaleAction {
    /// Predict the clothed body at a pose: an oriented PLY (with patch triangles for grid
    /// sampling, usable as `darts fit --scan`) and optionally a picture.
    Infer(InferArgs),
    /// Build SCALE's training data for a garment (posed, dressed, sampled frames of the clip).
    Data(DataArgs),
    /// Train a SCALE model on a dataset (resumes from the output file of an interrupted run).
    Train(TrainArgs),
    /// Measure a model on a dataset's test frames, beside the undressed-body and skinned-garment
    /// baselines.
    Eval(EvalArgs),
}

/// `darts scale infer` options.
#[derive(clap::Args, Debug, Clone)]
pub struct InferArgs {
    /// The model file (a darts SCALE safetensors, or with --latent an official SCALE checkpoint,
    /// `.pt` or safetensors); default: the shipped model of --garment.
    #[arg(long, value_parser = super::InputPath)]
    pub weights: Option<PathBuf>,
    /// The latent-code file of an official SCALE checkpoint given as --weights (`.pt`,
    /// `latent_codes`).
    #[arg(long, requires = "weights", value_parser = super::InputPath)]
    pub latent: Option<PathBuf>,
    /// The garment whose shipped model (`data/scale/<garment>.safetensors`) is used without
    /// --weights; the skirt's is shipped.
    #[arg(long, default_value = "skirt", conflicts_with = "weights")]
    pub garment: String,
    /// A frame of --motion (0-based) or a pose JSON; default: the rest pose.
    #[arg(long)]
    pub pose: Option<String>,
    /// The BVH clip of a frame --pose.
    #[arg(long, default_value = "data/motion/01_01.bvh", value_parser = super::InputPath)]
    pub motion: PathBuf,
    /// Points per patch: grid:G (G x G), uniform:N or adaptive:N (N in total).
    #[arg(long, default_value = "grid:4")]
    pub sampling: Sampling,
    /// The body in the rig's rest pose (decimetres, Y up).
    #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
    pub body: PathBuf,
    /// The rig (MPFB JSON).
    #[arg(long, default_value = "data/makehuman/rig.cmu_mb.json", value_parser = super::InputPath)]
    pub rig: PathBuf,
    /// The body's skin weights for the rig (MPFB/Anny JSON).
    #[arg(long, default_value = "data/makehuman/weights.cmu_mb.json", value_parser = super::InputPath)]
    pub weights_file: PathBuf,
    /// The body with its UV layout.
    #[arg(long, default_value = "data/makehuman/body_apose_uv.obj", value_parser = super::InputPath)]
    pub uv: PathBuf,
    /// Output PLY.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output PNG (front and side views of the points).
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// `darts scale data` options.
#[derive(clap::Args, Debug, Clone)]
pub struct DataArgs {
    /// Garment category (e.g. skirt, long-sleeve-upper, long-pants).
    #[arg(long, default_value = "skirt")]
    pub garment: String,
    /// Every stride-th frame is used.
    #[arg(long, default_value_t = DatasetOptions::default().stride, value_parser = super::ranges::parts)]
    pub stride: usize,
    /// Points per frame (at most `DatasetOptions::MAX_POINTS`, 1,048,576).
    #[arg(long, default_value_t = DatasetOptions::default().points, value_parser = super::ranges::scale_points)]
    pub points: usize,
    /// Source frames `A..B` (half-open, B at most `DatasetOptions::MAX_FRAMES`, 1,000,000);
    /// default: the whole clip (from frame 1 with --simulate: the bundled clip's frame 0 is a
    /// calibration pose far from the rest).
    #[arg(long, value_parser = super::ranges::scale_frames)]
    pub frames: Option<Range<usize>>,
    /// Take the truth from the cloth simulator over the clip (default material and options)
    /// instead of the skinned garment pushed out of the body.
    #[arg(long)]
    pub simulate: bool,
    #[command(flatten)]
    pub root: RootArg,
    /// Output dataset (safetensors).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs a `darts scale` action.
pub fn run(action: &ScaleAction) -> darts::Result<()> {
    match action {
        ScaleAction::Infer(args) => run_infer(args),
        ScaleAction::Data(args) => run_data(args),
        ScaleAction::Train(args) => train_cmd(args),
        ScaleAction::Eval(args) => eval_cmd(args),
    }
}

fn run_infer(args: &InferArgs) -> darts::Result<()> {
    let weights = match &args.weights {
        Some(w) => w.clone(),
        None => {
            let category: Category = args.garment.parse()?;
            darts::io::bundled::locate(
                &format!("--garment {category} (its shipped model)"),
                &darts::io::bundled::scale_model(category.name()),
            )?
        }
    };
    let mut outputs = vec![("-o/--output", args.output.as_path())];
    outputs.extend(args.png.as_deref().map(|p| ("--png", p)));
    let pose = args.pose.as_deref().map(std::path::Path::new);
    let mut inputs = vec![
        ("--motion", args.motion.as_path()),
        ("--body", args.body.as_path()),
        ("--rig", args.rig.as_path()),
        ("--weights-file", args.weights_file.as_path()),
        ("--uv", args.uv.as_path()),
    ];
    inputs.extend(pose.filter(|p| p.is_file()).map(|p| ("--pose", p)));
    inputs.push(("--weights", weights.as_path()));
    inputs.extend(args.latent.as_deref().map(|p| ("--latent", p)));
    check_files(&outputs, &inputs)?;
    let body = ScaleBody::load(&BodyFiles {
        body: args.body.clone(),
        rig: args.rig.clone(),
        weights: args.weights_file.clone(),
        uv: args.uv.clone(),
    })?;
    let pose = PoseChoice::parse(args.pose.as_deref(), &args.motion).pose(&body.rig)?;
    let model = ScaleModel::load_weights(&weights, args.latent.as_deref(), &body.layout)?;
    let result = infer(&model, &body, &pose, args.sampling)?;
    let points = &result.patches.points;
    darts::nets::check_finite_output(
        &weights,
        "points and normals",
        points
            .points
            .iter()
            .chain(&points.normals)
            .flat_map(|q| [q.x, q.y, q.z]),
    )?;
    write_inference(&result, &args.output, args.png.as_deref())?;
    let t = result.times;
    let dropped = match result.dropped_triangles {
        0 => String::new(),
        n => format!(" ({n} collapsed triangles left out)"),
    };
    println!(
        "scale infer: {} points on {} patches, {} triangles{dropped}; posmap {:.1} ms, UNet {:.1} ms, MLP {:.1} ms; wrote {}{}",
        result.patches.points.len(),
        result.patches.n_patches(),
        result.patches.triangles.len(),
        1e3 * t.posmap,
        1e3 * t.unet,
        1e3 * t.mlp,
        args.output.display(),
        args.png.as_deref().map(|p| format!(" and {}", p.display())).unwrap_or_default()
    );
    Ok(())
}

fn run_data(args: &DataArgs) -> darts::Result<()> {
    check_files(&[("-o/--output", args.output.as_path())], &[])?;
    let category: Category = args.garment.parse()?;
    let defaults = DatasetOptions::default();
    let (truth, first) = if args.simulate {
        (Truth::Simulated, 1)
    } else {
        (Truth::Corrected, defaults.frames.start)
    };
    let options = DatasetOptions {
        category,
        stride: args.stride,
        points: args.points,
        frames: args.frames.clone().unwrap_or(first..defaults.frames.end),
        truth,
        ..defaults
    };
    options.check()?;
    let bar =
        progress::bar(options.frame_indices().len(), progress::FRAMES).with_prefix(category.name());
    let tick = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let data = build_dataset(&args.root, &options, Some(&tick));
    bar.finish_and_clear();
    let data = data?;
    data.save(&args.output)?;
    println!(
        "scale data: {} frames ({} train, {} test) of {} points, {category}; wrote {}",
        data.len(),
        data.indices(darts::nets::shared::Split::Train).len(),
        data.indices(darts::nets::shared::Split::Test).len(),
        options.points,
        args.output.display()
    );
    Ok(())
}

/// `darts scale train` options.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainArgs {
    /// The training data (`darts scale data`).
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// The model file to write (also the checkpoint: an existing one of the same run resumes).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Optimizer steps in all.
    #[arg(long, default_value_t = TrainOptions::shipped().steps)]
    pub steps: usize,
    /// Frames per batch.
    #[arg(long, default_value_t = TrainOptions::shipped().batch)]
    pub batch: usize,
    /// (p, q) points per patch in a step.
    #[arg(long, default_value_t = TrainOptions::shipped().points_per_patch)]
    pub points_per_patch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = TrainOptions::shipped().learning_rate)]
    pub lr: f64,
    /// Seed of the batches and (p, q) draws.
    #[arg(long, default_value_t = TrainOptions::shipped().seed)]
    pub seed: u64,
    /// Seed of the initial weights.
    #[arg(long, default_value_t = SHIPPED_INIT_SEED)]
    pub init_seed: u64,
    /// UV map resolution (a power of two, 32..=512).
    #[arg(long, default_value_t = SHIPPED_RESOLUTION)]
    pub resolution: usize,
    /// Where a patch's points start: `surface` (each at the body point under its own (p, q) in
    /// the pixel's UV square) or `pixel` (all at the pixel's body point, as the official code).
    #[arg(long, default_value_t = SHIPPED_BASIS, value_parser = super::names::named::<Basis>())]
    pub basis: Basis,
    /// Steps of linear learning-rate warmup.
    #[arg(long, default_value_t = TrainOptions::shipped().warmup_steps)]
    pub warmup: usize,
    /// The last step's learning rate as a fraction of --lr (a half cosine after the warmup; 1
    /// keeps it constant).
    #[arg(long, default_value_t = TrainOptions::shipped().final_learning_rate)]
    pub lr_end: f64,
    /// Weight of the residual length term `|T r|^2` (m²).
    #[arg(long, default_value_t = TrainOptions::shipped().w_rgl)]
    pub w_rgl: f64,
    /// Weight of the residual's tangential part `|T (x, y, 0)|^2` (m²): restrains points from
    /// sliding along the surface, which the point-to-plane m2s does not.
    #[arg(long, default_value_t = TrainOptions::shipped().w_tangent)]
    pub w_tangent: f64,
    /// Weight of the normal term once it is on.
    #[arg(long, default_value_t = TrainOptions::shipped().w_normal)]
    pub w_normal: f64,
    /// Fraction of the steps after which the normal and color terms are on (1: never).
    #[arg(long, default_value_t = TrainOptions::shipped().late_terms_from)]
    pub late_from: f64,
    /// Also write every step's loss and terms here (CSV: step, total, s2m, m2s, normal): the steps
    /// this run trains (a resumed run's from its checkpoint on; none, and the file is left alone,
    /// when the model is already trained to `--steps`).
    #[arg(long)]
    pub losses: Option<PathBuf>,
    /// The body with its UV layout.
    #[arg(long, default_value = "data/makehuman/body_apose_uv.obj", value_parser = super::InputPath)]
    pub uv: PathBuf,
    /// The body in the rig's rest pose.
    #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
    pub body: PathBuf,
}

/// `darts scale eval` options.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// The dataset whose test frames are measured.
    #[arg(long, value_parser = super::InputPath)]
    pub data: PathBuf,
    /// The model file (a darts SCALE safetensors, or with --latent an official SCALE checkpoint).
    #[arg(long, value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// The latent-code file of an official SCALE checkpoint given as --weights.
    #[arg(long, value_parser = super::InputPath)]
    pub latent: Option<PathBuf>,
    /// At most this many test frames (spread evenly; 0 = all).
    #[arg(long, default_value_t = 0)]
    pub frames: usize,
    /// The model's points: grid:G per patch, uniform:N or adaptive:N in all.
    #[arg(long, default_value = "grid:4")]
    pub sampling: Sampling,
    /// The body with its UV layout.
    #[arg(long, default_value = "data/makehuman/body_apose_uv.obj", value_parser = super::InputPath)]
    pub uv: PathBuf,
    /// The body in the rig's rest pose.
    #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
    pub body: PathBuf,
    /// Also write the table as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

fn layout(uv: &std::path::Path, body: &std::path::Path) -> darts::Result<UvLayout> {
    let body = darts::io::read_trimesh(body)?;
    Ok(UvLayout::from_obj(uv, &body)?)
}

fn train_cmd(a: &TrainArgs) -> darts::Result<()> {
    // -o/--output is read too (the checkpoint a run resumes from): it is an output here.
    let mut outputs = vec![("-o/--output", a.output.as_path())];
    outputs.extend(a.losses.as_deref().map(|p| ("--losses", p)));
    check_files(
        &outputs,
        &[
            ("--data", a.data.as_path()),
            ("--uv", a.uv.as_path()),
            ("--body", a.body.as_path()),
        ],
    )?;
    let layout = layout(&a.uv, &a.body)?;
    let data = ScaleDataset::load_for(&a.data, &layout)?;
    let raster = UvRaster::new(&layout, a.resolution)?;
    let mut model = untrained_model(raster, a.basis, a.init_seed)?;
    let options = TrainOptions {
        steps: a.steps,
        batch: a.batch,
        points_per_patch: a.points_per_patch,
        learning_rate: a.lr,
        warmup_steps: a.warmup,
        final_learning_rate: a.lr_end,
        w_rgl: a.w_rgl,
        w_tangent: a.w_tangent,
        w_normal: a.w_normal,
        late_terms_from: a.late_from,
        seed: a.seed,
        ..TrainOptions::shipped()
    };
    let bar = progress::bar(a.steps, progress::SCALE_TRAIN)
        .with_prefix(format!("train {}", data.category.name()));
    let tick = |l: &StepLoss| {
        bar.set_position(l.step as u64);
        bar.set_message(format!(
            "loss {:.3} (s2m {:.2e} m2s {:.2e} m²)",
            l.total, l.s2m, l.m2s
        ));
    };
    let losses = train(&mut model, &data, &options, Some(&a.output), Some(&tick))?;
    bar.finish();
    // A run already at its last step trains nothing: the curve of the run that did is kept.
    if let Some(p) = a.losses.as_ref().filter(|_| !losses.is_empty()) {
        let text = losses_csv(&losses);
        darts::io::atomic::write_atomic(p, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    }
    match (losses.first(), losses.last()) {
        (Some(f), Some(l)) => println!(
            "{}: steps {}..{}: loss {:.4} -> {:.4}; model in {}",
            data.category.name(),
            f.step,
            l.step,
            f.total,
            l.total,
            a.output.display()
        ),
        _ => println!(
            "{}: already trained to {} steps ({})",
            data.category.name(),
            a.steps,
            a.output.display()
        ),
    }
    Ok(())
}

fn eval_cmd(a: &EvalArgs) -> darts::Result<()> {
    let outputs: Vec<(&str, &std::path::Path)> = a
        .json
        .as_deref()
        .map(|p| ("--json", p))
        .into_iter()
        .collect();
    let mut inputs = vec![
        ("--data", a.data.as_path()),
        ("--weights", a.weights.as_path()),
        ("--uv", a.uv.as_path()),
        ("--body", a.body.as_path()),
    ];
    inputs.extend(a.latent.as_deref().map(|p| ("--latent", p)));
    check_files(&outputs, &inputs)?;
    let layout = layout(&a.uv, &a.body)?;
    let data = ScaleDataset::load_for(&a.data, &layout)?;
    let model = ScaleModel::load_weights(&a.weights, a.latent.as_deref(), &layout)?;
    let table = evaluate(&model, &data, a.frames, a.sampling, 1)?;
    print!("{}", table.markdown());
    println!("({} test frames: {:?})", table.frames.len(), table.frames);
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&table)
            .map_err(|e| darts::nets::NetsError::Invalid(e.to_string()))?;
        darts::io::atomic::write_atomic(p, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    }
    Ok(())
}
