//! `darts fit` (the command line of [`darts::fit::fit_files`]), the fitting part of `darts demo`
//! ([`darts::fit::demo_fits`]) and `darts eval-fit` ([`darts::fit::evaluate`]): arguments,
//! progress bars, tables and the files of the benchmark.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::args::{StopArgs, StopDefaults};
use super::ranges;
use darts::fit::scanner::ScanOptions;
use darts::fit::{
    demo_fits, eval_picture, evaluate, fit_files, EvalOptions, Fit, FitFiles, FitOptions,
    FitSettings, SolverKind,
};
use darts::io::atomic::Transaction;
use darts::io::FileError;
use darts::render::encode_png;
use darts::template::Category;
use indicatif::ProgressBar;

/// Parses `--category`: a garment category's name, refused while the command line is read (so
/// an unknown name is said before any input path is looked up).
fn category_name(s: &str) -> Result<String, <Category as FromStr>::Err> {
    Category::from_str(s).map(|_| s.to_string())
}

/// `darts fit` options.
#[derive(clap::Args, Debug, Clone)]
pub struct FitArgs {
    /// Garment category (e.g. skirt, long-pants, short-sleeve-upper).
    #[arg(long, value_parser = category_name)]
    pub category: String,
    /// Target lines (JSON: {"lines": [{"name", "points", "closed"}]}).
    #[arg(long, value_parser = super::InputPath)]
    pub lines: PathBuf,
    /// Shape prior (body or registered scan), OBJ/OFF/PLY: the bundled A-pose body by default.
    #[arg(
        long,
        default_value = "data/makehuman/body_apose.obj",
        value_parser = super::InputPath,
        conflicts_with = "no_prior"
    )]
    pub prior: PathBuf,
    /// Fit without a body prior (nothing keeps the garment outside a body).
    #[arg(long)]
    pub no_prior: bool,
    /// A registered scan to fit onto (any surface); the prior then only keeps the garment out.
    #[arg(long, value_parser = super::InputPath)]
    pub scan: Option<PathBuf>,
    /// Silhouette mask (PNG); needs --camera.
    #[arg(long, value_parser = super::InputPath)]
    pub mask: Option<PathBuf>,
    /// Camera of the mask (JSON).
    #[arg(long, value_parser = super::InputPath)]
    pub camera: Option<PathBuf>,
    /// Template library folder.
    #[arg(long, default_value = "data/templates", value_parser = super::InputPath)]
    pub library: PathBuf,
    /// Solver.
    #[arg(long, default_value = "local-global", value_parser = super::names::named::<SolverKind>())]
    pub solver: SolverKind,
    #[command(flatten)]
    pub stop: StopArgs<FitStop>,
    /// Anderson window for local/global (0: off); L-BFGS history for lbfgs.
    #[arg(long, default_value_t = 5, value_parser = ranges::history_or_off)]
    pub anderson: usize,
    /// Soft line handles with this weight (default: hard handles).
    #[arg(long, value_parser = ranges::positive)]
    pub handle_weight: Option<f64>,
    /// Weight of the fit to the body prior.
    #[arg(long, default_value_t = FitOptions::default().fit_weight, value_parser = ranges::non_negative)]
    pub fit_weight: f64,
    /// Weight of the fit to a scan (--scan).
    #[arg(long, default_value_t = FitOptions::default().scan_weight, value_parser = ranges::non_negative)]
    pub scan_weight: f64,
    /// Plain ARAP: no per-cell stretch.
    #[arg(long)]
    pub rigid: bool,
    /// Weight of the penetration term.
    #[arg(long, default_value_t = FitOptions::default().penetration_weight, value_parser = ranges::non_negative)]
    pub penetration_weight: f64,
    /// Clearance from the prior (template units, dm).
    #[arg(long, default_value_t = FitOptions::default().clearance, value_parser = ranges::non_negative)]
    pub clearance: f64,
    /// Vertices within this distance of the prior are drawn to the clearance.
    #[arg(long, default_value_t = FitOptions::default().fit_radius, value_parser = ranges::non_negative)]
    pub fit_radius: f64,
    /// Weight of the silhouette term.
    #[arg(long, default_value_t = FitOptions::default().silhouette_weight, value_parser = ranges::non_negative)]
    pub silhouette_weight: f64,
    /// Output folder (created when missing): `<category>.obj/.json`, `report.json`, `fit.png`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
}

impl FitArgs {
    fn options(&self) -> FitOptions {
        FitSettings {
            iters: self.stop.iters,
            tol: self.stop.tol,
            solver: self.solver,
            anderson: self.anderson,
            handle_weight: self.handle_weight,
            fit_weight: self.fit_weight,
            scan_weight: self.scan_weight,
            rigid: self.rigid,
            penetration_weight: self.penetration_weight,
            clearance: self.clearance,
            fit_radius: self.fit_radius,
            silhouette_weight: self.silhouette_weight,
        }
        .options()
    }
}

/// When the fits of `darts fit` and `darts eval-fit` stop: by default as [`FitOptions::default`].
#[derive(Clone, Debug)]
pub struct FitStop;

impl StopDefaults for FitStop {
    fn options() -> FitOptions {
        FitOptions::default()
    }
    const ITERS_HELP: &'static str = "Iteration cap (per fit)";
    const TOL_HELP: &'static str = "Stop when the energy decreased by less than this, relatively, \
        over the last `FitOptions::window` iterations (0: run all iterations)";
}

/// A progress bar over `len` fit evaluations, `E = energy` as message.
fn fit_bar(len: usize) -> ProgressBar {
    super::progress::bar(len, super::progress::EVALUATIONS)
}

/// Shows iteration `k` with energy `e` on `bar`.
fn tick(bar: &ProgressBar, k: usize, e: f64) {
    bar.set_position(k as u64);
    bar.set_message(format!("{e:.6e}"));
}

/// Runs `darts fit`; returns the fit.
pub fn run(args: &FitArgs) -> darts::Result<Fit> {
    let mut inputs = vec![
        ("--lines", args.lines.as_path()),
        ("--library", args.library.as_path()),
    ];
    inputs.extend((!args.no_prior).then_some(("--prior", args.prior.as_path())));
    inputs.extend(args.scan.as_deref().map(|p| ("--scan", p)));
    inputs.extend(args.mask.as_deref().map(|p| ("--mask", p)));
    inputs.extend(args.camera.as_deref().map(|p| ("--camera", p)));
    darts::io::atomic::check_files(&[("-o/--output", args.output.as_path())], &inputs)?;
    let category = Category::from_str(&args.category)?;
    darts::io::atomic::check_run_folder(
        "-o/--output",
        &args.output,
        &darts::fit::fit_output_names(category),
        args.force,
    )?;
    let files = FitFiles {
        category,
        library: args.library.clone(),
        lines: args.lines.clone(),
        prior: (!args.no_prior).then(|| args.prior.clone()),
        scan: args.scan.clone(),
        mask: args.mask.clone(),
        camera: args.camera.clone(),
        output: args.output.clone(),
    };
    let options = args.options();
    let bar = fit_bar(options.max_iterations);
    bar.set_prefix(category.name());
    let result = fit_files(&files, &options, Some(&|k, e| tick(&bar, k, e)));
    bar.finish_and_clear();
    let result = result?;
    print_fit(category, &result, &args.output, !args.no_prior);
    Ok(result)
}

/// Prints the summary of a fit of `category` written into `output` (`with_prior`: whether a body
/// prior was given).
fn print_fit(category: Category, result: &Fit, output: &Path, with_prior: bool) {
    let r = &result.report;
    let inside = if with_prior {
        format!("{} vertices inside the prior", r.vertices_inside_prior)
    } else {
        "no prior (--no-prior)".to_string()
    };
    println!(
        "{}: {} vertices, {} iterations ({}), energy {:.6e} -> {:.6e}, line error mean {:.2} mm max {:.2} mm, {inside}, {:.0} ms",
        category,
        result.template.mesh.n_vertices(),
        r.iterations,
        if r.converged { "converged" } else { "iteration cap" },
        r.energies.first().copied().unwrap_or(0.0),
        r.energies.last().copied().unwrap_or(0.0),
        100.0 * r.line_error_mean,
        100.0 * r.line_error_max,
        1000.0 * (r.setup_seconds + r.solve_seconds)
    );
    println!("{r}");
    println!("  wrote {}", output.display());
}

/// The fits of `darts demo` ([`demo_fits`]) with a progress bar; prints each fit's summary and
/// returns the path of the overview picture.
pub fn demo(tx: &mut Transaction, root: &Path, dir: &Path) -> darts::Result<PathBuf> {
    let bar = fit_bar(FitOptions::default().max_iterations);
    let progress = |category: Category, k: usize, e: f64| {
        bar.set_prefix(category.name());
        tick(&bar, k, e);
    };
    let result = demo_fits(tx, root, dir, Some(&progress));
    bar.finish_and_clear();
    let (fits, overview) = result?;
    for f in &fits {
        print_fit(f.category, &f.fit, &f.output, true);
    }
    Ok(overview)
}

/// `darts eval-fit` options.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Template library folder.
    #[arg(long, default_value = "data/templates", value_parser = super::InputPath)]
    pub library: PathBuf,
    /// The body prior.
    #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
    pub prior: PathBuf,
    /// Surface samples per mesh for the chamfer distance.
    #[arg(long, default_value_t = 20000, value_parser = ranges::samples)]
    pub samples: usize,
    /// Weight of the fit to the body prior.
    #[arg(long, default_value_t = FitOptions::default().fit_weight, value_parser = ranges::non_negative)]
    pub fit_weight: f64,
    /// Weight of the fit to a scan prior.
    #[arg(long, default_value_t = FitOptions::default().scan_weight, value_parser = ranges::non_negative)]
    pub scan_weight: f64,
    /// Reach of the fit term.
    #[arg(long, default_value_t = FitOptions::default().fit_radius, value_parser = ranges::non_negative)]
    pub fit_radius: f64,
    #[command(flatten)]
    pub stop: StopArgs<FitStop>,
    /// Anderson window (0: plain local/global).
    #[arg(long, default_value_t = 5, value_parser = ranges::history_or_off)]
    pub anderson: usize,
    /// Use the L-BFGS solver instead of local/global.
    #[arg(long)]
    pub lbfgs: bool,
    /// Fit with plain ARAP (no per-cell stretch).
    #[arg(long)]
    pub rigid: bool,
    /// Ground truth from the flare and lengthening warps only (no random RBF field), which the lines
    /// determine.
    #[arg(long)]
    pub no_rbf: bool,
    /// Views of the simulated range scan (around the vertical axis).
    #[arg(long, default_value_t = ScanOptions::default().views, value_parser = ranges::parts)]
    pub scan_views: usize,
    /// Elevations (degrees) of the rings of views of the simulated scan, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0", value_parser = ranges::elevation)]
    pub scan_elevations: Vec<f64>,
    /// Sample spacing of the simulated scan, in prior units (decimetres).
    #[arg(long, default_value_t = ScanOptions::default().pitch, value_parser = ranges::positive)]
    pub scan_pitch: f64,
    /// Depth noise (standard deviation) of the simulated scan, in prior units.
    #[arg(long, default_value_t = ScanOptions::default().noise, value_parser = ranges::non_negative)]
    pub scan_noise: f64,
    /// Random seed of the warps, line upsampling, scan noise and samples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write each category's ground truth, scan and both fits as OBJ into the output folder.
    #[arg(long)]
    pub save_meshes: bool,
    /// Output folder (table and pictures).
    #[arg(short, long, default_value = "out/eval-fit")]
    pub output: PathBuf,
    /// Write into an output folder that holds another run's outputs (its files are replaced).
    #[arg(long)]
    pub force: bool,
}

impl EvalArgs {
    fn options(&self) -> EvalOptions {
        EvalOptions {
            samples: self.samples,
            fit: FitSettings {
                iters: self.stop.iters,
                tol: self.stop.tol,
                fit_weight: self.fit_weight,
                scan_weight: self.scan_weight,
                fit_radius: self.fit_radius,
                rigid: self.rigid,
                // The benchmark's L-BFGS keeps 10 pairs.
                solver: if self.lbfgs {
                    SolverKind::Lbfgs
                } else {
                    SolverKind::LocalGlobal
                },
                anderson: if self.lbfgs { 10 } else { self.anderson },
                ..FitSettings::default()
            }
            .options(),
            rbf: !self.no_rbf,
            scan: ScanOptions {
                views: self.scan_views,
                elevations: self.scan_elevations.clone(),
                pitch: self.scan_pitch,
                noise: self.scan_noise,
                ..ScanOptions::default()
            },
            seed: self.seed,
        }
    }
}

/// Runs the synthetic benchmark ([`evaluate`]), prints the table and writes `eval.json`,
/// `eval.png` and, with `--save-meshes`, the meshes.
pub fn eval(args: &EvalArgs) -> darts::Result<()> {
    darts::io::atomic::check_files(
        &[("-o/--output", args.output.as_path())],
        &[
            ("--library", args.library.as_path()),
            ("--prior", args.prior.as_path()),
        ],
    )?;
    darts::io::atomic::check_run_folder(
        "-o/--output",
        &args.output,
        &["eval.json", "eval.png"],
        args.force,
    )?;
    let body = darts::io::read_trimesh(&args.prior)?;
    // eval.json, eval.png and the meshes appear together at the end, or none does.
    let mut tx = Transaction::new();
    tx.create_dir_all(&args.output)?;
    let bar = super::progress::bar(Category::ALL.len(), super::progress::CATEGORIES)
        .with_prefix("eval-fit");
    let progress = |k: usize, category: Category| {
        bar.set_position(k as u64);
        bar.set_message(category.name());
    };
    let cases = evaluate(&args.library, &body, &args.options(), Some(&progress));
    bar.finish_and_clear();
    let cases = cases?;
    if args.save_meshes {
        for case in &cases {
            for (what, mesh) in case.meshes() {
                let path = args
                    .output
                    .join(format!("{}_{what}.obj", case.row.category));
                tx.write(&path, darts::io::trimesh_fill(&path, mesh)?)?;
            }
        }
    }
    println!(
        "mean surface chamfer to the ground truth (mm); body: body prior only; scan: a simulated \
         range scan of the dressed body ({} views, pitch {} mm, noise {} mm)",
        args.scan_views,
        100.0 * args.scan_pitch,
        100.0 * args.scan_noise
    );
    println!(
        "{:<20} {:>6} {:>9} | {:>8} {:>8} {:>5} {:>7} | {:>8} {:>8} {:>5} {:>7} | {:>8}",
        "category",
        "verts",
        "template",
        "body",
        "max",
        "its",
        "ms",
        "scan",
        "max",
        "its",
        "ms",
        "line mm"
    );
    let rows: Vec<_> = cases.iter().map(|c| &c.row).collect();
    for r in &rows {
        println!(
            "{:<20} {:>6} {:>9.2} | {:>8.2} {:>8.2} {:>5} {:>7.0} | {:>8.2} {:>8.2} {:>5} {:>7.0} | {:>8.2}",
            r.category,
            r.vertices,
            r.start_chamfer_mm,
            r.body.chamfer_mm,
            r.body.max_mm,
            r.body.iterations,
            r.body.milliseconds,
            r.scan.chamfer_mm,
            r.scan.max_mm,
            r.scan.iterations,
            r.scan.milliseconds,
            r.line_hausdorff_mm
        );
    }
    darts::template::stage_json(&mut tx, &args.output.join("eval.json"), &rows)?;
    let png = args.output.join("eval.png");
    let picture = encode_png(&eval_picture(&body, &cases)).map_err(|e| FileError::io(&png, e))?;
    tx.write_bytes(&png, &picture)?;
    tx.commit()?;
    println!(
        "wrote {} and {}",
        args.output.join("eval.json").display(),
        png.display()
    );
    Ok(())
}
