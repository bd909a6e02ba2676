//! `darts animate`: the command line of [`darts::anim::animate`] (pipeline and output files in
//! [`darts::anim`]), with a progress bar and a penetration table.

use std::ops::Range;
use std::path::PathBuf;
use std::str::FromStr;

use super::ranges;
use darts::anim::{
    animate_from, animate_simulated, motion_for, parse_frame_range, AnimateOptions, Animation, Bvh,
    CorrectionStart, Dressed, FrameReport, Penetration, CORRECTION_ITERATIONS,
};
use darts::template::{Category, Template};

/// `darts animate` options.
#[derive(clap::Args, Debug, Clone)]
pub struct AnimateArgs {
    /// Folder holding `<category>.obj/.json`: the template library or a `darts fit` output
    /// (`--garment` is an older name).
    #[arg(long, alias = "garment", default_value = "data/templates", value_parser = super::InputPath)]
    pub library: PathBuf,
    /// Garment category (e.g. long-sleeve-upper, long-pants, skirt).
    #[arg(long)]
    pub category: String,
    /// The BVH clip.
    #[arg(long, default_value = darts::io::bundled::MOTION_PATH, value_parser = super::InputPath)]
    pub motion: PathBuf,
    /// Source frames `A..B` (half-open BVH frame indices); default: the whole clip.
    #[arg(long, value_parser = parse_frame_range)]
    pub frames: Option<Range<usize>>,
    /// Output frame rate (frames per second); default: the clip's.
    #[arg(long, value_parser = ranges::positive)]
    pub fps: Option<f64>,
    /// Push the garment out of the body every frame with an ARAP pass (body as prior).
    #[arg(long)]
    pub correct: bool,
    /// Start each frame's correction from the previous frame's correction carried by the skinning
    /// rotations (a warm start) instead of from the skinned garment (a cold start, the default:
    /// on the bundled clip a warm start accumulates the correction and more than doubles the
    /// jitter).
    #[arg(long, requires = "correct")]
    pub warm: bool,
    /// Simulate the cloth (projective dynamics) with the skinned garment driving its pins and
    /// giving its first frame: the frames written are the simulated ones (see `darts simulate`).
    #[arg(long, conflicts_with = "correct")]
    pub simulate: bool,
    #[command(flatten)]
    pub sim: super::simulate::SimArgs,
    /// Iteration cap of each correction pass.
    #[arg(long, default_value_t = CORRECTION_ITERATIONS, value_parser = ranges::iterations)]
    pub correct_iters: usize,
    /// The body in the rig's rest pose (decimetres, Y up).
    #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
    pub body: PathBuf,
    /// The rig (MPFB JSON).
    #[arg(long, default_value = "data/makehuman/rig.cmu_mb.json", value_parser = super::InputPath)]
    pub rig: PathBuf,
    /// The body's skin weights for the rig (MPFB/Anny JSON).
    #[arg(long, default_value = "data/makehuman/weights.cmu_mb.json", value_parser = super::InputPath)]
    pub weights: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// Runs `darts animate` (see the module docs) and prints a penetration table.
pub fn run(args: &AnimateArgs) -> darts::Result<Option<Animation>> {
    darts::io::atomic::check_files(
        &[("-o/--output", args.output.as_path())],
        &[
            ("--library", args.library.as_path()),
            ("--motion", args.motion.as_path()),
            ("--body", args.body.as_path()),
            ("--rig", args.rig.as_path()),
            ("--weights", args.weights.as_path()),
        ],
    )?;
    darts::io::atomic::check_run_folder(
        "-o/--output",
        &args.output,
        darts::anim::ANIMATION_OUTPUTS,
        args.force,
    )?;
    let category = Category::from_str(&args.category)?;
    let garment = Template::load(&args.library, category)?;
    let d = Dressed::load(&args.body, &args.rig, &args.weights, garment)?;
    let clip = Bvh::from_file(&args.motion)?;
    let motion = motion_for(&clip, &args.motion, &d.rig, args.frames.clone(), args.fps)?;
    if args.simulate {
        let bar = super::simulate::progress_bar(motion.poses.len(), d.garment.category.name());
        let progress = |_: usize, s: &darts::sim::FrameStats| super::simulate::tick(&bar, s);
        let result = animate_simulated(
            &d,
            &motion,
            &args.sim.options(),
            Some(args.sim.material.name()),
            &args.output,
            Some(&progress),
        );
        bar.finish_and_clear();
        let result = result?;
        super::simulate::print_summary(category.name(), &result.report, &args.output);
        return Ok(None);
    }
    let bar = super::progress::bar(motion.poses.len(), super::progress::FRAMES)
        .with_prefix(d.garment.category.name());
    let tick = |r: &FrameReport| {
        bar.set_message(format!("max depth {:.3} dm", r.before.max));
        bar.inc(1);
    };
    let start = if args.warm {
        CorrectionStart::Warm
    } else {
        CorrectionStart::Cold
    };
    let options = if args.correct {
        AnimateOptions::corrected(args.correct_iters, start)
    } else {
        AnimateOptions::default()
    };
    let result = animate_from(
        &d,
        &motion,
        options.correct.as_ref(),
        start,
        &args.output,
        Some(&tick),
    );
    bar.finish_and_clear();
    let result = result?;
    print_table(&result);
    println!(
        "{category}: {} frames at {:.1} fps in {:.2} s ({:.0} ms per frame); wrote {}",
        result.frames.len(),
        1.0 / result.frame_time,
        result.seconds,
        1000.0 * result.seconds / result.frames.len() as f64,
        args.output.display()
    );
    Ok(Some(result))
}

/// Prints the penetration of the first, the last and the worst frame skinned and, with a
/// correction, the worst frame after it; then how the correction started, its mean and largest
/// jitter, its mean iterations and the frames that kept the skinned garment.
fn print_table(a: &Animation) {
    let (Some(first), Some(last)) = (a.frames.first(), a.frames.last()) else {
        return;
    };
    let deepest = |depth: &dyn Fn(&FrameReport) -> f64| {
        a.frames
            .iter()
            .max_by(|x, y| depth(x).total_cmp(&depth(y)))
            .unwrap_or(first)
    };
    let worst = deepest(&|r| r.before.max);
    let corrected = first.after.is_some();
    let worst_after = deepest(&|r| r.after.map_or(0.0, |p| p.max));
    println!(
        "{:<21} | {:^26} | {:^26}",
        "penetration", "skinned", "corrected"
    );
    println!(
        "{:<6} {:>6} {:>7} | {:>9} {:>9} {:>6} | {:>9} {:>9} {:>6}",
        "", "frame", "time s", "max mm", "mean mm", "inside", "max mm", "mean mm", "inside"
    );
    let cells = |p: Option<&Penetration>| match p {
        Some(p) => format!(
            "{:>9.2} {:>9.3} {:>6}",
            100.0 * p.max,
            100.0 * p.mean,
            p.inside
        ),
        None => format!("{:>9} {:>9} {:>6}", "-", "-", "-"),
    };
    let mut rows = vec![("first", first), ("last", last), ("worst", worst)];
    if corrected {
        rows.push(("worst*", worst_after));
    }
    for (label, r) in rows {
        println!(
            "{:<6} {:>6} {:>7.2} | {} | {}",
            label,
            r.frame,
            r.time,
            cells(Some(&r.before)),
            cells(r.after.as_ref())
        );
    }
    if corrected {
        let n = a.frames.len() as f64;
        let jitters = a.frames.iter().filter_map(|r| r.jitter);
        let jitter = jitters.clone().fold(0.0, f64::max);
        // Frame 0 has no previous frame: the mean is over the changes between frames.
        let mean_jitter = jitters.sum::<f64>() / (n - 1.0).max(1.0);
        let iterations = a.frames.iter().filter_map(|r| r.iterations).sum::<usize>() as f64 / n;
        let kept: usize = a.frames.iter().map(|r| r.kept_skinned).sum();
        let frames = a.frames.iter().filter(|r| r.kept_skinned > 0).count();
        let start = match a.correction_start {
            Some(CorrectionStart::Cold) => "cold start (from the skinned garment)",
            _ => "warm start (from the previous frame's correction)",
        };
        println!(
            "worst: deepest skinned; worst*: deepest corrected (no vertex deeper than skinned)\n\
             correction: {start}, {iterations:.1} iterations per frame; frame-to-frame change \
             of the correction {:.3} mm mean, {:.2} mm largest; {kept} vertices in {frames} \
             frames kept their skinned positions",
            100.0 * mean_jitter,
            100.0 * jitter
        );
        if let Some(fit) = &worst_after.fit {
            println!("correction of frame {} (worst*): {fit}", worst_after.frame);
        }
    }
}
