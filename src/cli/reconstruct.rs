//! `darts reconstruct`: the command line of [`darts::nets::regress::reconstruct`].

use std::path::PathBuf;

use darts::fit::{FitOptions, HandleMode};
use darts::io::atomic::{check_files, check_run_folder, Transaction};
use darts::nets::regress::{
    reconstruct, reconstruct_options, stage_reconstruction, PredictInputs, ReconstructInputs,
};

use super::args::{RootArg, StopArgs, StopDefaults};
use super::ranges;

/// When the fit of `darts reconstruct` (and `darts regress eval-reconstruct`) stops: by default
/// as [`reconstruct_options`] ([`darts::nets::regress::RECONSTRUCT_ITERATIONS`] iterations).
#[derive(Clone, Debug)]
pub struct ReconstructStop;

impl StopDefaults for ReconstructStop {
    fn options() -> FitOptions {
        reconstruct_options()
    }
    const ITERS_HELP: &'static str = "Iteration cap of the fit";
    const TOL_HELP: &'static str =
        "Stop when the energy decreased by less than this, relatively, over the fit's window";
}

/// The stop arguments of `darts reconstruct` and `darts regress eval-reconstruct`.
pub type ReconstructStopArgs = StopArgs<ReconstructStop>;

/// `darts reconstruct` options.
#[derive(clap::Args, Debug, Clone)]
pub struct ReconstructArgs {
    /// The garment image (PNG, RGB or RGBA, the network's size, black background); an alpha
    /// channel is the garment's mask unless --mask is given.
    #[arg(value_parser = super::InputPath)]
    pub image: PathBuf,
    /// Its camera (JSON, the dataset's frame: the body's root at the origin, facing +Z).
    #[arg(long, value_parser = super::InputPath)]
    pub camera: PathBuf,
    /// The garment's mask (PNG of the image's size, white on the garment) for the silhouette term.
    #[arg(long, value_parser = super::InputPath)]
    pub mask: Option<PathBuf>,
    /// Regressor weights.
    #[arg(long, default_value = "data/regress/weights.safetensors", value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// Use this category's template instead of the classifier's choice.
    #[arg(long)]
    pub category: Option<String>,
    #[command(flatten)]
    pub stop: ReconstructStopArgs,
    /// Soft line handles with this weight (default: hard handles on the predicted lines).
    #[arg(long, value_parser = ranges::positive)]
    pub handle_weight: Option<f64>,
    /// Weight of the silhouette term.
    #[arg(long, default_value_t = FitOptions::default().silhouette_weight, value_parser = ranges::non_negative)]
    pub silhouette_weight: f64,
    /// Output folder: `<category>.obj/.json`, `lines.json`, `camera.json`, `report.json`,
    /// `reconstruct.png`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub root: RootArg,
}

/// Runs `darts reconstruct`.
pub fn run(args: &ReconstructArgs) -> darts::Result<()> {
    let mut inputs = vec![
        ("IMAGE", args.image.as_path()),
        ("--camera", args.camera.as_path()),
        ("--weights", args.weights.as_path()),
    ];
    inputs.extend(args.mask.as_deref().map(|p| ("--mask", p)));
    check_files(&[("-o/--output", args.output.as_path())], &inputs)?;
    check_run_folder(
        "-o/--output",
        &args.output,
        darts::nets::regress::RECONSTRUCT_OUTPUTS,
        args.force,
    )?;
    let l = PredictInputs::load(
        &args.weights,
        &args.image,
        &args.camera,
        args.category.as_deref(),
        &args.root,
    )?;
    let mask = match &args.mask {
        Some(path) => Some(
            darts::camera::Mask::from_png_for_camera(path, &l.camera)
                .map_err(darts::nets::regress::RegressError::from)?,
        ),
        None => l.alpha.clone(),
    };
    let options = FitOptions {
        handles: args
            .handle_weight
            .map_or(HandleMode::Hard, HandleMode::Soft),
        silhouette_weight: args.silhouette_weight,
        ..args.stop.options()
    };
    let inputs = ReconstructInputs {
        image: &l.image,
        mask: mask.as_ref(),
        camera: &l.camera,
        category: l.category,
        weights: &args.weights,
        camera_file: &args.camera,
    };
    let r = reconstruct(&l.net, &l.templates, &args.root, &inputs, &options, None)?;
    let mut tx = Transaction::new();
    stage_reconstruction(&mut tx, &args.output, &r, mask.is_some())?;
    tx.commit()?;
    let p = &r.prediction;
    println!(
        "reconstruct: {} (classifier {:.1}%), {} lines predicted in {:.0} ms; fit {} iterations{} in {:.2} s{}; wrote {}",
        p.category,
        100.0 * p.probabilities[darts::nets::regress::category_index(p.classified)],
        p.lines.len(),
        1000.0 * r.seconds[0],
        r.fit.report.iterations,
        if r.fit.report.converged { " (converged)" } else { " (not converged)" },
        r.seconds[1],
        if mask.is_some() { ", silhouette on" } else { ", no mask: silhouette off" },
        args.output.display()
    );
    println!("{}", r.fit.report);
    Ok(())
}
