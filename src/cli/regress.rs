//! `darts regress`: the command line of the feature-line regressor plug-in
//! ([`darts::nets::regress`]): its synthetic dataset ([`darts::nets::regress::dataset::generate`]).

use std::path::PathBuf;

use darts::nets::regress::dataset::{
    contact_sheet, generate, PoseSpec, RegressDataOptions, RegressDataset,
};
use darts::nets::Split;
use indicatif::{ProgressBar, ProgressStyle};

use super::ranges;

/// `darts regress` sub-commands.
#[derive(clap::Subcommand, Debug)]
pub enum RegressAction {
    /// Render the synthetic dataset (warped, posed garments from random viewpoints, with cameras
    /// and ground-truth feature lines) into a folder, with `contact_sheet.png` in it.
    Data(DataArgs),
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
    /// The repository root holding data/ (body, rig, weights, clip, templates).
    #[arg(long, default_value = ".")]
    pub root: PathBuf,
}

/// Runs a `darts regress` action.
pub fn run(action: &RegressAction) -> darts::Result<()> {
    match action {
        RegressAction::Data(args) => run_data(args),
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
    let bar = ProgressBar::new(options.count as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "regress data [{bar:30}] {pos}/{len} samples ({per_sec}, eta {eta})",
        )
        .map_err(|e| darts::nets::NetsError::Invalid(e.to_string()))?
        .progress_chars("=> "),
    );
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
