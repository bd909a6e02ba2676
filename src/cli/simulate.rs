//! `darts simulate` and the simulator options that `darts animate --simulate` shares: the command
//! line of [`darts::anim::simulate_file`] and [`darts::sim`], with a progress bar and a summary.

use std::path::PathBuf;

use super::ranges;
use darts::anim::{simulate_file, SimReport, Simulated};
use darts::sim::{FrameStats, MaterialName, SimOptions};
use indicatif::ProgressBar;

/// The simulator's options on the command line (SI units).
#[derive(clap::Args, Debug, Clone)]
pub struct SimArgs {
    /// Cloth material preset: cotton, silk, denim or jersey.
    #[arg(long, default_value = "cotton")]
    pub material: MaterialName,
    /// Implicit Euler substeps per output frame.
    #[arg(long, default_value_t = SimOptions::default().substeps, value_parser = ranges::substeps)]
    pub substeps: usize,
    /// Local/global iterations per substep at most.
    #[arg(long, default_value_t = SimOptions::default().max_iterations, value_parser = ranges::iterations)]
    pub sim_iters: usize,
    /// Distance kept from the body, mm.
    #[arg(long, default_value_t = 1000.0 * SimOptions::default().clearance, value_parser = ranges::non_negative)]
    pub clearance_mm: f64,
}

impl SimArgs {
    /// The library options these arguments stand for.
    pub fn options(&self) -> SimOptions {
        SimOptions {
            material: self.material.material(),
            substeps: self.substeps,
            max_iterations: self.sim_iters,
            clearance: self.clearance_mm / 1000.0,
            ..SimOptions::default()
        }
    }
}

/// `darts simulate` options.
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    /// A `simulation.json` (from `darts animate`): its garment, body frames, pins and springs.
    #[arg(value_parser = super::InputPath)]
    pub setup: PathBuf,
    #[command(flatten)]
    pub sim: SimArgs,
    /// Output folder (not the set-up's own).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// A progress bar over `frames` frames showing each frame's worst stretch and depth.
pub fn progress_bar(frames: usize, prefix: &str) -> ProgressBar {
    super::progress::bar(frames, super::progress::FRAMES).with_prefix(prefix.to_string())
}

/// The bar's message for a simulated frame.
pub fn tick(bar: &ProgressBar, s: &FrameStats) {
    bar.set_message(format!(
        "{} iterations, stretch {:.3}, {} inside",
        s.iterations, s.worst_stretch, s.inside
    ));
    bar.inc(1);
}

/// Prints the clip's summary.
pub fn print_summary(name: &str, r: &SimReport, out: &std::path::Path) {
    let s = &r.summary;
    println!(
        "{name}: simulated {} frames at {:.1} fps, {:.1} ms per frame (median; max {:.1}); longest edge {:.1}% \
         of its rest length, at most {} vertices inside the body, deepest {:.2} mm; wrote {}",
        s.frames,
        1.0 / r.frame_time,
        s.median_ms,
        s.max_ms,
        100.0 * s.worst_stretch,
        s.max_inside,
        s.max_depth_mm,
        out.display()
    );
}

/// Runs `darts simulate`.
pub fn run(args: &SimulateArgs) -> darts::Result<Simulated> {
    darts::io::atomic::check_files(
        &[("-o/--output", args.output.as_path())],
        &[("SETUP", args.setup.as_path())],
    )?;
    darts::io::atomic::check_run_folder(
        "-o/--output",
        &args.output,
        darts::anim::ANIMATION_OUTPUTS,
        args.force,
    )?;
    let options = args.sim.options();
    let bar = progress_bar(0, "simulate");
    let progress = |_: usize, s: &FrameStats| tick(&bar, s);
    let result = simulate_file(
        &args.setup,
        &options,
        Some(args.sim.material.name()),
        &args.output,
        Some(&progress),
    );
    bar.finish_and_clear();
    let result = result?;
    print_summary("simulate", &result.report, &args.output);
    Ok(result)
}
