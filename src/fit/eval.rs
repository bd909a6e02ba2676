//! The synthetic fitting benchmark (`darts eval-fit`): every template is warped by a smooth
//! non-ARAP field into a ground truth ([`ground_truth_warps`]), pushed outside the body, and fitted
//! back from the ground truth's lines (randomly upsampled) twice: with the body prior alone, and
//! with a simulated range scan of the ground truth on the body ([`super::scanner::range_scan`]).
//! The figures are surface chamfer distances to the ground truth ([`evaluate`]).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use super::scanner::{range_scan, ScanOptions};
use super::synthetic::{push_outside, surface_chamfer, warp, Warp};
use super::{fit, Fit, FitInputs, FitOptions};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::template::{Category, Template};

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

/// Options of [`evaluate`].
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Surface samples per mesh for the chamfer distance.
    pub samples: usize,
    /// The options of both fits.
    pub fit: FitOptions,
    /// Include the random RBF field in the ground-truth warps; without it only the flare and
    /// lengthening warps remain, which the lines determine.
    pub rbf: bool,
    /// The simulated range scan (its `seed` is replaced by each category's seed).
    pub scan: ScanOptions,
    /// Random seed of the warps, line upsampling, scan noise and samples.
    pub seed: u64,
}

impl Default for EvalOptions {
    /// 20000 samples, default fit and scan options, RBF warps on, seed 1.
    fn default() -> Self {
        Self {
            samples: 20000,
            fit: FitOptions::default(),
            rbf: true,
            scan: ScanOptions::default(),
            seed: 1,
        }
    }
}

/// One row of the benchmark (a category).
#[derive(Clone, Debug, Serialize)]
pub struct EvalRow {
    /// The category's name.
    pub category: String,
    /// Template vertices.
    pub vertices: usize,
    /// The unfitted template against the ground truth.
    pub start_chamfer_mm: f64,
    /// Fitted with the body prior only.
    pub body: ModeRow,
    /// Fitted to a simulated range scan of the dressed body (the body keeps it out).
    pub scan: ModeRow,
    /// Vertices of that scan.
    pub scan_vertices: usize,
    /// Worst Hausdorff distance of a fitted line to its ground-truth line (body mode).
    pub line_hausdorff_mm: f64,
}

/// The figures of one fitting mode.
#[derive(Clone, Debug, Serialize)]
pub struct ModeRow {
    /// Mean surface chamfer distance to the ground truth, mm.
    pub chamfer_mm: f64,
    /// Largest sample distance, mm.
    pub max_mm: f64,
    /// Iterations of the fit.
    pub iterations: usize,
    /// Wall time of the whole fit call.
    pub milliseconds: f64,
    /// Of which set-up (correspondence, factorization), from the fit's report.
    pub setup_ms: f64,
    /// And iterations, from the fit's report.
    pub solve_ms: f64,
}

/// One category of the benchmark: its row and the meshes behind it.
#[derive(Clone, Debug)]
pub struct EvalCase {
    /// The figures.
    pub row: EvalRow,
    /// The ground truth.
    pub truth: TriMesh,
    /// The simulated scan of the ground truth on the body.
    pub scan: TriMesh,
    /// The fit with the body prior only.
    pub body_fit: TriMesh,
    /// The fit to the scan.
    pub scan_fit: TriMesh,
}

impl EvalCase {
    /// The meshes with their names (`truth`, `scan`, `body_fit`, `scan_fit`).
    pub fn meshes(&self) -> [(&'static str, &TriMesh); 4] {
        [
            ("truth", &self.truth),
            ("scan", &self.scan),
            ("body_fit", &self.body_fit),
            ("scan_fit", &self.scan_fit),
        ]
    }
}

/// Runs the benchmark on every template of the library folder `library` (in [`Category::ALL`]
/// order) with `body` as the prior. `progress`, when given, is called before each category with
/// its index.
///
/// # Errors
/// A [`crate::template::TemplateError`] when a template cannot be loaded; the errors of the scan,
/// the fits and the distance queries.
pub fn evaluate(
    library: &Path,
    body: &TriMesh,
    options: &EvalOptions,
    progress: Option<&dyn Fn(usize, Category)>,
) -> crate::Result<Vec<EvalCase>> {
    let query = SurfaceQuery::new(body)?;
    let mut cases = Vec::with_capacity(Category::ALL.len());
    for (k, category) in Category::ALL.into_iter().enumerate() {
        if let Some(p) = progress {
            p(k, category);
        }
        let t = Template::load(library, category)?;
        let seed = options.seed.wrapping_mul(31).wrapping_add(k as u64);
        cases.push(evaluate_template(&t, body, &query, options, seed)?);
    }
    Ok(cases)
}

/// A synthetic ground truth for `t` and its target lines: the template warped by
/// [`ground_truth_warps`] (without the RBF bumps unless `rbf`), pushed outside the body to
/// `clearance`, and its lines randomly upsampled (another point count, no vertex ids) as the
/// DARTs paper augments them. Deterministic in `seed`.
///
/// # Errors
/// A [`crate::query::QueryError`] when the body cannot be queried, a
/// [`crate::template::TemplateError`] when the warped positions are invalid.
pub fn synthetic_case(
    t: &Template,
    query: &SurfaceQuery,
    clearance: f64,
    rbf: bool,
    seed: u64,
) -> crate::Result<(Template, Vec<FeatureLine>)> {
    let mut warps = ground_truth_warps(t.category, seed);
    if !rbf {
        warps.retain(|w| !matches!(w, Warp::Rbf { .. }));
    }
    let mut gt_pos = warp(t.mesh.positions.as_slice(), Vec3::y(), &warps);
    push_outside(&mut gt_pos, query, clearance)?;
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
    Ok((gt, targets))
}

/// One category of [`evaluate`], with its seed.
fn evaluate_template(
    t: &Template,
    body: &TriMesh,
    query: &SurfaceQuery,
    options: &EvalOptions,
    seed: u64,
) -> crate::Result<EvalCase> {
    let (gt, targets) = synthetic_case(t, query, options.fit.clearance, options.rbf, seed)?;
    // The scan: range images of the ground truth on the body, skin removed (segmented).
    let scan = range_scan(
        &[&gt.mesh],
        &[body],
        &ScanOptions {
            seed,
            ..options.scan.clone()
        },
    )?;
    let scan_query = SurfaceQuery::new(&scan)?;
    let run_mode = |scan: Option<&SurfaceQuery>| -> crate::Result<(Fit, f64)> {
        let start = Instant::now();
        let result = fit(
            t,
            FitInputs {
                targets: &targets,
                prior: Some(query),
                scan,
                silhouette: None,
                progress: None,
                interrupt: None,
                initial: None,
            },
            &options.fit,
        )?;
        Ok((result, 1000.0 * start.elapsed().as_secs_f64()))
    };
    let (result, ms) = run_mode(None)?;
    let (scan_result, scan_ms) = run_mode(Some(&scan_query))?;
    let samples = options.samples;
    let (chamfer, max) = surface_chamfer(&result.template.mesh, &gt.mesh, samples, seed)?;
    let (scan_chamfer, scan_max) =
        surface_chamfer(&scan_result.template.mesh, &gt.mesh, samples, seed)?;
    let (start_chamfer, _) = surface_chamfer(&t.mesh, &gt.mesh, samples, seed)?;
    let line_h = result
        .template
        .lines
        .iter()
        .zip(&gt.lines)
        .map(|(a, b)| a.hausdorff(b))
        .fold(0.0, f64::max);
    let mode = |fitted: &Fit, chamfer: f64, max: f64, ms: f64| ModeRow {
        chamfer_mm: 100.0 * chamfer,
        max_mm: 100.0 * max,
        iterations: fitted.report.iterations,
        milliseconds: ms,
        setup_ms: 1000.0 * fitted.report.setup_seconds,
        solve_ms: 1000.0 * fitted.report.solve_seconds,
    };
    let row = EvalRow {
        category: t.category.name().into(),
        vertices: t.mesh.n_vertices(),
        start_chamfer_mm: 100.0 * start_chamfer,
        body: mode(&result, chamfer, max, ms),
        scan: mode(&scan_result, scan_chamfer, scan_max, scan_ms),
        scan_vertices: scan.n_vertices(),
        line_hausdorff_mm: 100.0 * line_h,
    };
    Ok(EvalCase {
        row,
        truth: gt.mesh,
        scan,
        body_fit: result.template.mesh,
        scan_fit: scan_result.template.mesh,
    })
}
