//! `darts fit` (fit a template to target lines and a prior), the fitting part of `darts demo`, and
//! `darts eval-fit` (the synthetic benchmark with ground truth).

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

use darts::arap::Acceleration;
use darts::error::FileError;
use darts::fit::files::{read_target_lines, write_report, write_target_lines};
use darts::fit::scanner::{range_scan, ScanOptions};
use darts::fit::synthetic::{push_outside, surface_chamfer, warp, Warp};
use darts::fit::{fit, Fit, FitInputs, FitOptions, HandleMode, SilhouetteTerm, Solver};
use darts::lines::FeatureLine;
use darts::mesh::{TriMesh, Vec3};
use darts::query::SurfaceQuery;
use darts::render::{compose_panels, render_panels, save_png, Framing, Scene, View};
use darts::template::{Category, Template};
use indicatif::{ProgressBar, ProgressStyle};

/// The solver on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SolverArg {
    /// Prefactored local/global with Anderson acceleration (fast).
    LocalGlobal,
    /// L-BFGS on the energy and its exact gradient (differentiable path).
    Lbfgs,
}

/// `darts fit` options.
#[derive(clap::Args, Debug, Clone)]
pub struct FitArgs {
    /// Garment category (e.g. skirt, long-pants, short-sleeve-upper).
    #[arg(long)]
    pub category: String,
    /// Target lines (JSON: {"lines": [{"name", "points", "closed"}]}).
    #[arg(long)]
    pub lines: PathBuf,
    /// Shape prior (body or registered scan), OBJ/OFF/PLY.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// A registered scan to fit onto (any surface); the prior then only keeps the garment out.
    #[arg(long)]
    pub scan: Option<PathBuf>,
    /// Silhouette mask (PNG); needs --camera.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Camera of the mask (JSON).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Template library folder.
    #[arg(long, default_value = "data/templates")]
    pub library: PathBuf,
    /// Solver.
    #[arg(long, value_enum, default_value = "local-global")]
    pub solver: SolverArg,
    /// Iteration cap.
    #[arg(long, default_value_t = 200)]
    pub iters: usize,
    /// Relative energy change to stop at (0: run all iterations).
    #[arg(long, default_value_t = 1e-7)]
    pub tol: f64,
    /// Anderson window for local/global (0: off); L-BFGS history for lbfgs.
    #[arg(long, default_value_t = 5)]
    pub anderson: usize,
    /// Soft line handles with this weight (default: hard handles).
    #[arg(long)]
    pub handle_weight: Option<f64>,
    /// Weight of the fit to the body prior.
    #[arg(long, default_value_t = FitOptions::default().fit_weight)]
    pub fit_weight: f64,
    /// Weight of the fit to a scan (--scan).
    #[arg(long, default_value_t = FitOptions::default().scan_weight)]
    pub scan_weight: f64,
    /// Plain ARAP: no per-cell stretch.
    #[arg(long)]
    pub rigid: bool,
    /// Weight of the penetration term.
    #[arg(long, default_value_t = FitOptions::default().penetration_weight)]
    pub penetration_weight: f64,
    /// Clearance from the prior (template units, dm).
    #[arg(long, default_value_t = FitOptions::default().clearance)]
    pub clearance: f64,
    /// Vertices within this distance of the prior are drawn to the clearance.
    #[arg(long, default_value_t = FitOptions::default().fit_radius)]
    pub fit_radius: f64,
    /// Weight of the silhouette term.
    #[arg(long, default_value_t = FitOptions::default().silhouette_weight)]
    pub silhouette_weight: f64,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
}

impl FitArgs {
    fn options(&self) -> FitOptions {
        FitOptions {
            handles: self
                .handle_weight
                .map_or(HandleMode::Hard, HandleMode::Soft),
            fit_weight: self.fit_weight,
            scan_weight: self.scan_weight,
            stretch: if self.rigid {
                None
            } else {
                FitOptions::default().stretch
            },
            penetration_weight: self.penetration_weight,
            clearance: self.clearance,
            fit_radius: self.fit_radius,
            silhouette_weight: self.silhouette_weight,
            solver: match self.solver {
                SolverArg::LocalGlobal => Solver::LocalGlobal {
                    acceleration: anderson_or_plain(self.anderson),
                },
                SolverArg::Lbfgs => Solver::Lbfgs {
                    memory: self.anderson.max(1),
                },
            },
            max_iterations: self.iters,
            tolerance: self.tol,
            ..FitOptions::default()
        }
    }

    /// Default options for a category and target file.
    fn new(
        category: Category,
        lines: PathBuf,
        prior: PathBuf,
        library: PathBuf,
        output: PathBuf,
    ) -> Self {
        let d = FitOptions::default();
        Self {
            category: category.name().into(),
            lines,
            prior: Some(prior),
            scan: None,
            mask: None,
            camera: None,
            library,
            solver: SolverArg::LocalGlobal,
            iters: d.max_iterations,
            tol: d.tolerance,
            anderson: 5,
            handle_weight: None,
            fit_weight: d.fit_weight,
            scan_weight: d.scan_weight,
            rigid: false,
            penetration_weight: d.penetration_weight,
            clearance: d.clearance,
            fit_radius: d.fit_radius,
            silhouette_weight: d.silhouette_weight,
            output,
        }
    }
}

/// Runs `darts fit`; returns the fit.
pub fn run(args: &FitArgs) -> darts::Result<Fit> {
    let category = Category::from_str(&args.category)?;
    let silhouette = SilhouetteTerm::from_files(
        args.mask.as_deref(),
        args.camera.as_deref(),
        args.silhouette_weight,
    )?;
    let template = Template::load(&args.library, category)?;
    let targets = read_target_lines(&args.lines)?;
    let prior_mesh = args
        .prior
        .as_deref()
        .map(darts::io::read_trimesh)
        .transpose()?;
    let query = prior_mesh.as_ref().map(SurfaceQuery::new).transpose()?;
    let scan_mesh = args
        .scan
        .as_deref()
        .map(darts::io::read_trimesh)
        .transpose()?;
    let scan_query = scan_mesh.as_ref().map(SurfaceQuery::new).transpose()?;
    let options = args.options();
    let bar = ProgressBar::new(options.max_iterations as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>20} [{bar:30}] {pos}/{len} evaluations  E = {msg}")
            .expect("the progress template is valid")
            .progress_chars("=> "),
    );
    bar.set_prefix(category.name());
    let tick = |k: usize, e: f64| {
        bar.set_position(k as u64);
        bar.set_message(format!("{e:.6e}"));
    };
    let result = fit(
        &template,
        FitInputs {
            targets: &targets,
            prior: query.as_ref(),
            scan: scan_query.as_ref(),
            silhouette,
            progress: Some(&tick),
        },
        &options,
    )?;
    bar.finish_and_clear();
    std::fs::create_dir_all(&args.output).map_err(|e| FileError::io(&args.output, e))?;
    result.template.save(&args.output)?;
    write_report(&args.output.join("report.json"), &result.report)?;
    let png = args.output.join("fit.png");
    save_png(
        &png,
        &fit_picture(&template, &result.template, prior_mesh.as_ref(), &targets),
    )?;
    let r = &result.report;
    println!(
        "{}: {} vertices, {} iterations ({}), energy {:.6e} -> {:.6e}, line error mean {:.2} mm max {:.2} mm, {} vertices inside the prior, {:.0} ms",
        category,
        template.mesh.n_vertices(),
        r.iterations,
        if r.converged { "converged" } else { "iteration cap" },
        r.energies.first().copied().unwrap_or(0.0),
        r.energies.last().copied().unwrap_or(0.0),
        100.0 * r.line_error_mean,
        100.0 * r.line_error_max,
        r.vertices_inside_prior,
        1000.0 * (r.setup_seconds + r.solve_seconds)
    );
    println!("  wrote {}", args.output.display());
    Ok(result)
}

/// Template (left), fit from the front and from the side, over the prior, with target lines in red
/// and the fitted lines in black.
fn fit_picture(
    before: &Template,
    after: &Template,
    prior: Option<&TriMesh>,
    targets: &[FeatureLine],
) -> image::RgbImage {
    let scene = |t: &Template, with_targets: bool| {
        let mut s = Scene::new();
        if let Some(p) = prior {
            s.add_mesh(p, [225, 222, 218]);
        }
        s.add_mesh(&t.mesh, [90, 140, 210]);
        for l in &t.lines {
            s.add_polyline(&l.points, true, [0, 0, 0], 2.5);
        }
        if with_targets {
            for l in targets {
                s.add_polyline(&l.points, l.closed, [220, 30, 30], 2.0);
            }
        }
        s
    };
    let view = View::front().with_size(360, 720);
    let front = render_panels(
        &[
            ("template".into(), scene(before, true)),
            ("fitted".into(), scene(after, true)),
        ],
        &view,
        2,
        Framing::Shared,
    );
    let side = scene(after, true).render(&View::side().with_size(360, 720));
    compose_panels(
        &[(String::new(), front), ("fitted, side".into(), side)],
        2,
        [255; 3],
    )
}

/// Scales a closed line about its centroid in the plane perpendicular to `up` and moves it.
fn reshape(line: &FeatureLine, up: Vec3, scale: f64, shift: Vec3) -> FeatureLine {
    let c = line.centroid();
    let points = line
        .points
        .iter()
        .map(|p| {
            let d = p - c;
            let along = up * up.dot(&d);
            c + along + (d - along) * scale + shift
        })
        .collect();
    FeatureLine {
        name: line.name.clone(),
        points,
        closed: line.closed,
        vertices: None,
    }
}

/// The fits of `darts demo`: a longer flared skirt, a top with three-quarter sleeves and a lower
/// neckline, wide-leg trousers. Writes one folder per fit and an overview picture; returns its path.
pub fn demo(root: &Path, dir: &Path) -> darts::Result<PathBuf> {
    let library = root.join("data/templates");
    let body_path = root.join("data/makehuman/body_apose.obj");
    let body = darts::io::read_trimesh(&body_path)?;
    let up = Vec3::y();
    let mut panels = Vec::new();
    let cases: [(&str, Category); 3] = [
        ("flared-skirt", Category::Skirt),
        ("three-quarter-sleeve-top", Category::LongSleeveUpper),
        ("wide-leg-trousers", Category::LongPants),
    ];
    for (name, category) in cases {
        let t = Template::load(&library, category)?;
        let line = |n: &str| {
            t.line(n).cloned().ok_or_else(|| {
                darts::template::TemplateError::Invalid(format!("{category} has no line {n}"))
            })
        };
        let targets: Vec<FeatureLine> = match category {
            Category::Skirt => vec![
                line("waist")?,
                reshape(&line("hem")?, up, 1.3, Vec3::new(0.0, -1.5, 0.0)),
            ],
            Category::LongSleeveUpper => {
                let lines = darts::template::load_body_lines(&library)?;
                let mut out = vec![
                    reshape(&line("neck")?, up, 1.12, Vec3::new(0.0, -0.25, 0.1)),
                    reshape(&line("waist")?, up, 1.08, Vec3::new(0.0, -0.8, 0.0)),
                ];
                for side in ["L", "R"] {
                    let wrist = line(&format!("wrist_{side}"))?;
                    let upper = &lines[&format!("short_sleeve_{side}")].line;
                    let shift = (upper.centroid() - wrist.centroid()) * 0.3;
                    out.push(reshape(&wrist, up, 1.35, shift));
                }
                out
            }
            _ => vec![
                line("waist")?,
                reshape(&line("ankle_L")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
                reshape(&line("ankle_R")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
            ],
        };
        let out = dir.join(name);
        std::fs::create_dir_all(&out).map_err(|e| FileError::io(&out, e))?;
        let lines_path = out.join("targets.json");
        write_target_lines(&lines_path, &targets)?;
        let result = run(&FitArgs::new(
            category,
            lines_path,
            body_path.clone(),
            library.clone(),
            out,
        ))?;
        let mut scene = Scene::new();
        scene.add_mesh(&body, [225, 222, 218]);
        scene.add_mesh(&result.template.mesh, [90, 140, 210]);
        for l in &targets {
            scene.add_polyline(&l.points, true, [220, 30, 30], 2.0);
        }
        panels.push((name.to_string(), scene));
    }
    let overview = dir.join("fits.png");
    let img = render_panels(
        &panels,
        &View::front().with_size(360, 720),
        3,
        Framing::Shared,
    );
    save_png(&overview, &img)?;
    Ok(overview)
}

/// `darts eval-fit` options.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Template library folder.
    #[arg(long, default_value = "data/templates")]
    pub library: PathBuf,
    /// The body prior.
    #[arg(long, default_value = "data/makehuman/body_apose.obj")]
    pub prior: PathBuf,
    /// Surface samples per mesh for the chamfer distance.
    #[arg(long, default_value_t = 20000)]
    pub samples: usize,
    /// Weight of the fit to the body prior.
    #[arg(long, default_value_t = FitOptions::default().fit_weight)]
    pub fit_weight: f64,
    /// Weight of the fit to a scan prior.
    #[arg(long, default_value_t = FitOptions::default().scan_weight)]
    pub scan_weight: f64,
    /// Reach of the fit term.
    #[arg(long, default_value_t = FitOptions::default().fit_radius)]
    pub fit_radius: f64,
    /// Iteration cap per fit.
    #[arg(long, default_value_t = FitOptions::default().max_iterations)]
    pub iters: usize,
    /// Relative energy change to stop at.
    #[arg(long, default_value_t = FitOptions::default().tolerance)]
    pub tol: f64,
    /// Anderson window (0: plain local/global).
    #[arg(long, default_value_t = 5)]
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
    #[arg(long, default_value_t = ScanOptions::default().views)]
    pub scan_views: usize,
    /// Elevations (degrees) of the rings of views of the simulated scan, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub scan_elevations: Vec<f64>,
    /// Sample spacing of the simulated scan, in prior units (decimetres).
    #[arg(long, default_value_t = ScanOptions::default().pitch)]
    pub scan_pitch: f64,
    /// Depth noise (standard deviation) of the simulated scan, in prior units.
    #[arg(long, default_value_t = ScanOptions::default().noise)]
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
}

/// One row of the benchmark.
#[derive(serde::Serialize)]
struct EvalRow {
    category: String,
    vertices: usize,
    /// The unfitted template against the ground truth.
    start_chamfer_mm: f64,
    /// Fitted with the body prior only.
    body: ModeRow,
    /// Fitted to a simulated range scan of the dressed body (the body keeps it out).
    scan: ModeRow,
    /// Vertices of that scan.
    scan_vertices: usize,
    /// Worst Hausdorff distance of a fitted line to its ground-truth line (body mode).
    line_hausdorff_mm: f64,
}

/// The figures of one fitting mode.
#[derive(serde::Serialize)]
struct ModeRow {
    chamfer_mm: f64,
    max_mm: f64,
    iterations: usize,
    /// Wall time of the whole fit call.
    milliseconds: f64,
    /// Of which set-up (correspondence, factorization) and iterations, from the fit's report.
    setup_ms: f64,
    solve_ms: f64,
}

/// The warps applied to make a ground-truth garment of a category.
pub fn ground_truth_warps(category: Category, seed: u64) -> Vec<Warp> {
    let rbf = |amplitude, sigma, count| Warp::Rbf {
        amplitude,
        sigma,
        count,
        seed,
    };
    match category {
        Category::Skirt
        | Category::LongSleeveDress
        | Category::ShortSleeveDress
        | Category::NoSleeveDress => vec![
            Warp::Flare { amount: 0.3 },
            Warp::Lengthen { amount: 0.08 },
            rbf(0.2, 3.0, 4),
        ],
        Category::LongPants | Category::ShortPants => {
            vec![Warp::Flare { amount: 0.25 }, rbf(0.15, 3.0, 4)]
        }
        _ => vec![Warp::Flare { amount: 0.1 }, rbf(0.2, 3.0, 4)],
    }
}

/// Runs the synthetic benchmark and prints the table.
pub fn eval(args: &EvalArgs) -> darts::Result<()> {
    let body = darts::io::read_trimesh(&args.prior)?;
    let query = SurfaceQuery::new(&body)?;
    let options = FitOptions {
        fit_weight: args.fit_weight,
        scan_weight: args.scan_weight,
        max_iterations: args.iters,
        tolerance: args.tol,
        fit_radius: args.fit_radius,
        stretch: if args.rigid {
            None
        } else {
            FitOptions::default().stretch
        },
        solver: if args.lbfgs {
            Solver::Lbfgs { memory: 10 }
        } else {
            Solver::LocalGlobal {
                acceleration: anderson_or_plain(args.anderson),
            }
        },
        ..FitOptions::default()
    };
    std::fs::create_dir_all(&args.output).map_err(|e| FileError::io(&args.output, e))?;
    let mut rows = Vec::new();
    let mut panels = Vec::new();
    let bar = ProgressBar::new(Category::ALL.len() as u64);
    for (k, category) in Category::ALL.into_iter().enumerate() {
        bar.set_message(category.name());
        let t = Template::load(&args.library, category)?;
        let seed = args.seed.wrapping_mul(31).wrapping_add(k as u64);
        let mut warps = ground_truth_warps(category, seed);
        if args.no_rbf {
            warps.retain(|w| !matches!(w, Warp::Rbf { .. }));
        }
        let mut gt_pos = warp(t.mesh.positions.as_slice(), Vec3::y(), &warps);
        push_outside(&mut gt_pos, &query, options.clearance)?;
        let gt = t.with_positions(gt_pos)?;
        // Targets: the ground truth's lines, upsampled as the seed augments them (another count).
        let targets: Vec<FeatureLine> = gt
            .lines
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let mut u = l.random_upsample(seed ^ (i as u64) << 8);
                u.vertices = None;
                u
            })
            .collect();
        // The scan: range images of the ground truth on the body, skin removed (segmented).
        let scan = range_scan(
            &[&gt.mesh],
            &[&body],
            &ScanOptions {
                views: args.scan_views,
                elevations: args.scan_elevations.clone(),
                pitch: args.scan_pitch,
                noise: args.scan_noise,
                seed,
                ..ScanOptions::default()
            },
        )?;
        let scan_query = SurfaceQuery::new(&scan)?;
        let run_mode = |scan: Option<&SurfaceQuery>| -> darts::Result<(Fit, f64)> {
            let start = Instant::now();
            let result = fit(
                &t,
                FitInputs {
                    targets: &targets,
                    prior: Some(&query),
                    scan,
                    silhouette: None,
                    progress: None,
                },
                &options,
            )?;
            Ok((result, 1000.0 * start.elapsed().as_secs_f64()))
        };
        let (result, ms) = run_mode(None)?;
        let (scan_result, scan_ms) = run_mode(Some(&scan_query))?;
        let (chamfer, max) = surface_chamfer(&result.template.mesh, &gt.mesh, args.samples, seed)?;
        let (scan_chamfer, scan_max) =
            surface_chamfer(&scan_result.template.mesh, &gt.mesh, args.samples, seed)?;
        let (start_chamfer, _) = surface_chamfer(&t.mesh, &gt.mesh, args.samples, seed)?;
        let line_h = result
            .template
            .lines
            .iter()
            .zip(&gt.lines)
            .map(|(a, b)| a.hausdorff(b))
            .fold(0.0, f64::max);
        rows.push(EvalRow {
            category: category.name().into(),
            vertices: t.mesh.n_vertices(),
            start_chamfer_mm: 100.0 * start_chamfer,
            body: ModeRow {
                chamfer_mm: 100.0 * chamfer,
                max_mm: 100.0 * max,
                iterations: result.report.iterations,
                milliseconds: ms,
                setup_ms: 1000.0 * result.report.setup_seconds,
                solve_ms: 1000.0 * result.report.solve_seconds,
            },
            scan: ModeRow {
                chamfer_mm: 100.0 * scan_chamfer,
                max_mm: 100.0 * scan_max,
                iterations: scan_result.report.iterations,
                milliseconds: scan_ms,
                setup_ms: 1000.0 * scan_result.report.setup_seconds,
                solve_ms: 1000.0 * scan_result.report.solve_seconds,
            },
            scan_vertices: scan.n_vertices(),
            line_hausdorff_mm: 100.0 * line_h,
        });
        if args.save_meshes {
            let name = category.name();
            for (what, mesh) in [
                ("truth", &gt.mesh),
                ("scan", &scan),
                ("body_fit", &result.template.mesh),
                ("scan_fit", &scan_result.template.mesh),
            ] {
                let path = args.output.join(format!("{name}_{what}.obj"));
                darts::io::write_trimesh(&path, mesh)?;
            }
        }
        for (mode, fitted) in [("body", &result), ("scan", &scan_result)] {
            let mut scene = Scene::new();
            scene.add_mesh(&body, [225, 222, 218]);
            scene.add_mesh(&gt.mesh, [230, 150, 80]);
            scene.add_mesh(&fitted.template.mesh, [90, 140, 210]);
            panels.push((format!("{}/{mode}", category.name()), scene));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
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
    darts::template::garment::write_json(&args.output.join("eval.json"), &rows)?;
    let png = args.output.join("eval.png");
    save_png(
        &png,
        &render_panels(
            &panels,
            &View::front().with_size(300, 560),
            6,
            Framing::Shared,
        ),
    )?;
    println!(
        "wrote {} and {}",
        args.output.join("eval.json").display(),
        png.display()
    );
    Ok(())
}

/// `--anderson W`: a window of `W`, or plain iterations for 0.
fn anderson_or_plain(window: usize) -> Acceleration {
    if window > 0 {
        Acceleration::Anderson { window }
    } else {
        Acceleration::None
    }
}
