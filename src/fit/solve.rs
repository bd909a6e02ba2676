//! The fit (the DARTs paper's CRDL layer): a template deformed by ARAP so its feature lines follow target lines, drawn to a
//! prior and kept outside it, optionally matched to a silhouette. Two solvers minimise the same
//! energy (see [`super::terms`]): prefactored local/global with Anderson acceleration (default) and
//! L-BFGS on the energy and its exact gradient (the differentiable path).

use std::collections::HashSet;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::collision::{lines_inside, project_out, Depths};
use super::convergence::{gradient_norm, window_decrease};
use super::lbfgs::{minimize, LbfgsOptions};
use super::options::{FitOptions, HandleMode, Solver};
use super::terms::{CollisionTerm, NormalCheck, PriorTerm, SilhouetteTerm, TermValues, Terms};
use super::FitError;
use crate::arap::{Acceleration, Arap, ArapError, SolveOptions};
use crate::interrupt::Interrupt;
use crate::lines::{line_targets, FeatureLine};
use crate::math::Vec3;
use crate::mesh::VertexId;
use crate::mesh::{vertex_masses, MassKind};
use crate::query::SurfaceQuery;
use crate::template::Template;

/// The inputs of a fit besides the template and the options.
pub struct FitInputs<'a> {
    /// Target lines by name (any point count; each matched to the template line of that name).
    pub targets: &'a [FeatureLine],
    /// The body prior (closed), if any: the garment is drawn to sit at the clearance where it is
    /// near it, and kept outside it.
    pub prior: Option<&'a SurfaceQuery>,
    /// A registered scan (any surface, may be open), if any: the garment is drawn onto it (unsigned
    /// distance, no clearance) instead of onto the body; the body (if given) still keeps it out.
    pub scan: Option<&'a SurfaceQuery>,
    /// The silhouette, if any.
    pub silhouette: Option<SilhouetteTerm>,
    /// Called after every energy evaluation with the evaluation count and the energy (e.g. to tick
    /// a progress bar).
    pub progress: Option<&'a (dyn Fn(usize, f64) + Sync)>,
    /// Asked after every iteration; when it answers `true` the fit stops with
    /// [`FitError::Interrupted`].
    pub interrupt: Option<&'a Interrupt>,
    /// Where the solve starts (one position per template vertex), if given: a warm start, e.g.
    /// from a previous solution. Hard line vertices are still placed on their targets; the ARAP
    /// rest shape stays the template's. `None`: the template moved by the rigid motion that best
    /// takes its line vertices to their targets.
    pub initial: Option<&'a [Vec3]>,
}

/// What a solve reports to and asks of its caller while it runs.
#[derive(Clone, Copy)]
struct Watch<'a> {
    progress: Option<&'a (dyn Fn(usize, f64) + Sync)>,
    interrupt: Option<&'a Interrupt>,
}

/// What a fit did.
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    /// Total energy after each iteration (index 0: the start).
    pub energies: Vec<f64>,
    /// Iterations run (of the fit; the guarantee's are in `guarantee_iterations`).
    pub iterations: usize,
    /// Whether the stopping rule was met before the cap, by the fit and every guarantee round.
    pub converged: bool,
    /// The energy's relative decrease over the last [`FitOptions::window`] iterations of the fit
    /// (what [`FitOptions::tolerance`] bounds).
    pub window_decrease: f64,
    /// The norm of the energy's gradient over the free vertices at the result, relative to its
    /// norm at the start.
    pub gradient_ratio: f64,
    /// Target lines with points inside the body, by name, with their depth (prior units).
    pub lines_inside_prior: Vec<(String, f64)>,
    /// Deepest vertex inside the body (0 when none), over all vertices but those of the lines
    /// in `lines_inside_prior`: at most [`FitOptions::penetration_tolerance`] when it is set.
    pub max_depth: f64,
    /// Rounds of the penetration guarantee run (0: nothing was inside).
    pub guarantee_rounds: usize,
    /// Vertices the guarantee held on the clearance surface.
    pub guarantee_vertices: usize,
    /// Iterations of the guarantee's re-solves.
    pub guarantee_iterations: usize,
    /// Vertices the guarantee projected after its last round without a re-solve.
    pub projected_without_solve: usize,
    /// The energy terms at the result (ARAP and each added term).
    pub arap_energy: f64,
    /// The added terms at the result.
    pub terms: TermValues,
    /// Mean and max distance of line vertices from their targets.
    pub line_error_mean: f64,
    /// Max line-vertex error.
    pub line_error_max: f64,
    /// Per-line mean error, by name.
    pub line_errors: Vec<(String, f64)>,
    /// Vertices closer to the prior than the clearance / inside it, at the result (with a prior).
    pub vertices_inside_prior: usize,
    /// Deepest penetration below the clearance (0 when none), at the result.
    pub max_penetration: f64,
    /// Set-up time (correspondence, factorization), seconds.
    pub setup_seconds: f64,
    /// Iteration time, seconds.
    pub solve_seconds: f64,
}

impl FitReport {
    /// The console summary of the fit ([`FitReport`]'s `Display`, printed by `darts fit`,
    /// `darts reconstruct` and `darts demo`): converged or stopped at the iteration cap, the
    /// iterations, the target lines inside the body by name with their depth, the vertices inside
    /// the body and the deepest of them. Lengths in mm (the fit works in decimetres, the body's
    /// frame); without a body prior nothing is inside.
    pub fn summary(&self) -> String {
        self.to_string()
    }
}

impl std::fmt::Display for FitReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let guarantee = if self.guarantee_rounds > 0 {
            format!(
                " (+ {} iterations in {} round{} of the penetration guarantee)",
                self.guarantee_iterations,
                self.guarantee_rounds,
                if self.guarantee_rounds == 1 { "" } else { "s" }
            )
        } else {
            String::new()
        };
        if self.converged {
            writeln!(
                f,
                "fit converged after {} iterations{guarantee}",
                self.iterations
            )?;
        } else {
            writeln!(
                f,
                "fit NOT converged: stopped at its iteration cap after {} iterations{guarantee}",
                self.iterations
            )?;
        }
        if self.lines_inside_prior.is_empty() {
            writeln!(f, "  target lines inside the body: none")?;
        } else {
            let lines: Vec<String> = self
                .lines_inside_prior
                .iter()
                .map(|(name, depth)| format!("{name} {:.2} mm deep", 100.0 * depth))
                .collect();
            writeln!(
                f,
                "  target lines inside the body: {} (the garment follows them in)",
                lines.join(", ")
            )?;
        }
        let others = if self.lines_inside_prior.is_empty() {
            ""
        } else {
            " off those lines"
        };
        write!(
            f,
            "  vertices inside the body: {}, deepest{others} {:.2} mm (lengths in mm; the fit works \
             in decimetres)",
            self.vertices_inside_prior,
            100.0 * self.max_depth
        )
    }
}

/// The fitted template and its report.
pub struct Fit {
    /// The deformed template (same connectivity, lines, seams, springs, body map).
    pub template: Template,
    /// The report.
    pub report: FitReport,
}

/// Fits `template` to the inputs, starting from the template as it is.
///
/// # Errors
/// [`FitError::BadOption`] for an option out of its range; the errors of [`line_handles`]
/// ([`FitError::NoTargets`], [`FitError::UnknownLine`], [`FitError::DuplicateLine`], a line
/// error); [`FitError::Arap`] when the ARAP system cannot be set up or solved;
/// [`FitError::Query`] when a distance query fails; [`FitError::Diverged`] when the energy
/// becomes non-finite; [`FitError::TargetOutlier`] for a target point beyond
/// [`super::files::MAX_TARGET_DISTANCE`] template diagonals; [`FitError::TargetUnits`] and
/// [`FitError::TargetFrame`] for targets in other units or another frame
/// ([`super::files::check_target_frame`]); [`FitError::Interrupted`] when the
/// interrupt asks to stop; [`FitError::InitialLength`] and [`FitError::InitialNotFinite`] for
/// [`FitInputs::initial`] positions of the wrong count or with a non-finite coordinate.
pub fn fit(
    template: &Template,
    inputs: FitInputs<'_>,
    options: &FitOptions,
) -> Result<Fit, FitError> {
    options.check()?;
    let mesh = &template.mesh;
    let n = mesh.n_vertices();
    if let Some(initial) = inputs.initial {
        check_initial(initial, n)?;
    }
    super::files::check_targets(inputs.targets, template)?;
    let handles = line_handles(template, inputs.targets)?;
    let masses = vertex_masses(mesh, MassKind::Voronoi);
    let mean = masses.as_slice().iter().sum::<f64>() / n as f64;
    let area: Vec<f64> = masses.as_slice().iter().map(|a| a / mean).collect();
    let hard = options.handles == HandleMode::Hard;
    let mut terms = Terms {
        handles: if hard { Vec::new() } else { handles.clone() },
        handle_weight: match options.handles {
            HandleMode::Soft(w) => w,
            HandleMode::Hard => 0.0,
        },
        area,
        prior: match (inputs.scan, inputs.prior) {
            (Some(query), _) => Some(PriorTerm {
                query,
                signed: false,
                weight: options.scan_weight,
                clearance: 0.0,
                radius: options.scan_radius,
                normal_check: (options.scan_normal_cosine > -1.0).then(|| NormalCheck {
                    triangles: mesh.triangle_indices(),
                    min_cosine: options.scan_normal_cosine,
                }),
            }),
            (None, Some(query)) => Some(PriorTerm {
                query,
                signed: true,
                weight: options.fit_weight,
                clearance: options.clearance,
                radius: options.fit_radius,
                normal_check: None,
            }),
            (None, None) => None,
        },
        collision: inputs.prior.map(|query| CollisionTerm {
            query,
            weight: options.penetration_weight,
            clearance: options.clearance,
        }),
        silhouette: inputs.silhouette,
        requery: options.requery,
        prior_cache: Default::default(),
        collision_cache: Default::default(),
    };
    if let Some(s) = &mut terms.silhouette {
        s.weight = options.silhouette_weight;
        s.set_scale(mesh.positions.as_slice());
    }
    let mut hard_ids: Vec<VertexId> = if hard {
        handles.iter().map(|&(v, _)| VertexId(v as u32)).collect()
    } else {
        Vec::new()
    };
    let hard_targets: Vec<Vec3> = if hard {
        handles.iter().map(|&(_, t)| t).collect()
    } else {
        Vec::new()
    };
    // Start from the template moved by the rigid motion that best takes its line vertices to their
    // targets (Kabsch): rigid target motions are then solved exactly, and every fit starts aligned.
    let rigid = best_rigid_motion(
        &handles
            .iter()
            .map(|&(v, _)| mesh.positions.as_slice()[v])
            .collect::<Vec<_>>(),
        &handles.iter().map(|&(_, t)| t).collect::<Vec<_>>(),
    );
    let mut x: Vec<Vec3> = mesh
        .positions
        .as_slice()
        .iter()
        .map(|p| rigid.0 * p + rigid.1)
        .collect();
    // Unless the caller gives where to start (checked above).
    if let Some(initial) = inputs.initial {
        x.copy_from_slice(initial);
    }
    for (&v, &t) in hard_ids.iter().zip(&hard_targets) {
        x[v.idx()] = t;
    }
    // ARAP energies and gradients for L-BFGS and the report (they do not depend on which vertices
    // are handles, but a set-up needs every component anchored); set up once.
    let t = Instant::now();
    let mut evaluator = Arap::new(mesh, options.energy, &anchor(&hard_ids), &[])?;
    evaluator.set_scale_range(options.stretch)?;
    let evaluator_setup = t.elapsed();
    let mut scratch = vec![Vec3::zeros(); n];
    let watch = Watch {
        progress: inputs.progress,
        interrupt: inputs.interrupt,
    };
    let start_gradient = gradient_norm(&mut evaluator, &terms, &x, &hard_ids, &mut scratch)?;
    let (energies, iterations, mut converged, setup, mut solve_time) = solve_stage(
        template,
        &terms,
        &mut evaluator,
        &hard_ids,
        &hard_targets,
        &mut x,
        options,
        watch,
    )?;
    let setup = setup + evaluator_setup;
    // The penetration guarantee (see `super::collision`).
    let names: Vec<String> = inputs.targets.iter().map(|t| t.name.clone()).collect();
    let counts: Vec<usize> = names
        .iter()
        .map(|name| template.line(name).map_or(0, |l| l.n_points()))
        .collect();
    let lines_inside_prior = match inputs.prior {
        Some(body) => lines_inside(body, &names, &counts, &handles)?,
        None => Vec::new(),
    };
    let mut exempt = vec![false; n];
    let mut offset = 0;
    for (name, &count) in names.iter().zip(&counts) {
        if lines_inside_prior.iter().any(|(l, _)| l == name) {
            for &(v, _) in &handles[offset..offset + count] {
                exempt[v] = true;
            }
        }
        offset += count;
    }
    let mut held = exempt.clone();
    for v in &hard_ids {
        held[v.idx()] = true;
    }
    let mut guarantee = Guarantee::default();
    let guard = inputs
        .prior
        .zip(options.penetration_tolerance)
        .filter(|_| options.penetration_weight > 0.0);
    if let Some((body, tolerance)) = guard {
        let (mut ids, mut goals) = (hard_ids.clone(), hard_targets.clone());
        for _ in 0..options.guarantee_rounds {
            let depths = Depths::of(body, &x)?;
            if depths.max_depth(&exempt) <= tolerance {
                break;
            }
            for i in depths.deeper_than(0.0, &held) {
                held[i] = true;
                x[i] = depths.projected(i, x[i], options.clearance);
                ids.push(VertexId(i as u32));
                goals.push(x[i]);
            }
            guarantee.rounds += 1;
            let stage = solve_stage(
                template,
                &terms,
                &mut evaluator,
                &ids,
                &goals,
                &mut x,
                options,
                watch,
            )?;
            guarantee.iterations += stage.1;
            converged &= stage.2;
            solve_time += stage.3 + stage.4;
        }
        guarantee.vertices = ids.len() - hard_ids.len();
        let mut blocked = exempt.clone();
        for v in &hard_ids {
            blocked[v.idx()] = true;
        }
        guarantee.projected =
            project_out(body, &mut x, &blocked, tolerance, options.clearance, 4)?.len();
        hard_ids = ids;
    }
    // Final report.
    let arap_energy = evaluator.energy_gradient(&x, &mut scratch)?;
    let end_gradient = gradient_norm(&mut evaluator, &terms, &x, &hard_ids, &mut scratch)?;
    terms.requery = 0.0; // the report is exact
    let term_values = terms.evaluate(&x, &mut scratch)?;
    let (vertices_inside_prior, max_penetration, max_depth) = match inputs.prior {
        Some(q) => {
            let depths = Depths::of(q, &x)?;
            let below = depths
                .signed
                .iter()
                .map(|s| options.clearance - s)
                .filter(|&d| d > 1e-9)
                .fold(0.0, f64::max);
            (
                depths.signed.iter().filter(|&&s| s < 0.0).count(),
                below,
                depths.max_depth(&exempt),
            )
        }
        None => (0, 0.0, 0.0),
    };
    let mut line_errors = Vec::new();
    let mut all = Vec::new();
    let mut offset = 0;
    for (target, &n) in inputs.targets.iter().zip(&counts) {
        let errs: Vec<f64> = handles[offset..offset + n]
            .iter()
            .map(|&(v, t)| (x[v] - t).norm())
            .collect();
        offset += n;
        line_errors.push((
            target.name.clone(),
            errs.iter().sum::<f64>() / n.max(1) as f64,
        ));
        all.extend(errs);
    }
    let fitted = template.with_positions(x)?;
    let window_decrease = window_decrease(&energies, options.window);
    Ok(Fit {
        template: fitted,
        report: FitReport {
            energies,
            iterations,
            converged,
            window_decrease,
            gradient_ratio: end_gradient / start_gradient.max(1e-300),
            lines_inside_prior,
            max_depth,
            guarantee_rounds: guarantee.rounds,
            guarantee_vertices: guarantee.vertices,
            guarantee_iterations: guarantee.iterations,
            projected_without_solve: guarantee.projected,
            arap_energy,
            terms: term_values,
            line_error_mean: all.iter().sum::<f64>() / all.len().max(1) as f64,
            line_error_max: all.iter().copied().fold(0.0, f64::max),
            line_errors,
            vertices_inside_prior,
            max_penetration,
            setup_seconds: setup.as_secs_f64(),
            solve_seconds: solve_time.as_secs_f64(),
        },
    })
}

/// Per-vertex targets of the template's line vertices, from the best cyclic correspondence of
/// each template line to the target line of the same name.
///
/// Correspondence by proximity needs the lines roughly aligned, so it alternates with a rigid
/// alignment (an ICP on the lines): correspond, fit the rigid motion taking all template line
/// points to their targets, correspond again with the template lines so moved; until the targets
/// stop moving (1e-12 of the lines' extent) or 30 rounds.
///
/// # Errors
/// [`FitError::NoTargets`] for an empty `targets`; [`FitError::UnknownLine`] for a target whose
/// name is not a line of the template; [`FitError::DuplicateLine`] for a name given twice;
/// [`FitError::Lines`] for a target line with too few or non-finite points.
pub fn line_handles(
    template: &Template,
    targets: &[FeatureLine],
) -> Result<Vec<(usize, Vec3)>, FitError> {
    if targets.is_empty() {
        return Err(FitError::NoTargets);
    }
    let mut seen = HashSet::new();
    let mut pairs = Vec::new();
    for target in targets {
        target.validate()?;
        if !seen.insert(target.name.as_str()) {
            return Err(FitError::DuplicateLine(target.name.clone()));
        }
        let line = template
            .line(&target.name)
            .ok_or_else(|| FitError::UnknownLine {
                name: target.name.clone(),
                category: template.category.name().to_string(),
                known: template.line_names().join(", "),
            })?;
        let Some(ids) = line.vertices.as_ref() else {
            return Err(FitError::Template(crate::template::TemplateError::Invalid(
                format!("template line {:?} has no vertex ids", line.name),
            )));
        };
        pairs.push((line, ids, target));
    }
    let mut motion = (nalgebra::Matrix3::identity(), Vec3::zeros());
    let mut out: Vec<(usize, Vec3)> = Vec::new();
    let extent = pairs
        .iter()
        .flat_map(|(_, _, t)| t.points.iter())
        .map(|p| p.norm())
        .fold(0.0, f64::max)
        .max(1e-300);
    for _round in 0..30 {
        let previous = std::mem::take(&mut out);
        for (line, ids, target) in &pairs {
            let moved = FeatureLine {
                points: line
                    .points
                    .iter()
                    .map(|p| motion.0 * p + motion.1)
                    .collect(),
                ..(*line).clone()
            };
            let t = line_targets(&moved, target)?;
            out.extend(ids.iter().map(|v| v.idx()).zip(t));
        }
        let rest: Vec<Vec3> = out
            .iter()
            .map(|&(v, _)| template.mesh.positions.as_slice()[v])
            .collect();
        let goal: Vec<Vec3> = out.iter().map(|&(_, t)| t).collect();
        motion = best_rigid_motion(&rest, &goal);
        let change = previous
            .iter()
            .zip(&out)
            .map(|(a, b)| (a.1 - b.1).norm())
            .fold(
                if previous.is_empty() {
                    f64::INFINITY
                } else {
                    0.0
                },
                f64::max,
            );
        if change <= 1e-12 * extent {
            break;
        }
    }
    Ok(out)
}

/// Checks [`FitInputs::initial`]: one finite position per template vertex (`n`).
fn check_initial(initial: &[Vec3], n: usize) -> Result<(), FitError> {
    if initial.len() != n {
        return Err(FitError::InitialLength {
            expected: n,
            got: initial.len(),
        });
    }
    match initial
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        Some(vertex) => Err(FitError::InitialNotFinite { vertex }),
        None => Ok(()),
    }
}

type Outcome = (Vec<f64>, usize, bool, Duration, Duration);

/// What the penetration guarantee did.
#[derive(Default)]
struct Guarantee {
    rounds: usize,
    vertices: usize,
    iterations: usize,
    projected: usize,
}

/// One minimisation of the fit energy with `hard_ids` fixed at `hard_targets`, by the chosen
/// solver, from `x` (in place).
#[allow(clippy::too_many_arguments)] // the pieces of one solve, all needed, all distinct
fn solve_stage(
    template: &Template,
    terms: &Terms<'_>,
    evaluator: &mut Arap,
    hard_ids: &[VertexId],
    hard_targets: &[Vec3],
    x: &mut [Vec3],
    options: &FitOptions,
    watch: Watch<'_>,
) -> Result<Outcome, FitError> {
    match options.solver {
        Solver::LocalGlobal { acceleration } => local_global(
            template,
            terms,
            hard_ids,
            hard_targets,
            x,
            options,
            acceleration,
            watch,
        ),
        Solver::Lbfgs { memory } => {
            let fixed: HashSet<usize> = hard_ids.iter().map(|v| v.idx()).collect();
            for (v, t) in hard_ids.iter().zip(hard_targets) {
                x[v.idx()] = *t;
            }
            let mut grad_terms = vec![Vec3::zeros(); x.len()];
            let mut count = 0usize;
            let t = Instant::now();
            let result = minimize(
                x,
                |x: &[Vec3], g: &mut [Vec3]| -> Result<f64, FitError> {
                    let e = evaluator.energy_gradient(x, g)?;
                    let v = terms.evaluate(x, &mut grad_terms)?;
                    for (i, gi) in g.iter_mut().enumerate() {
                        *gi = if fixed.contains(&i) {
                            Vec3::zeros()
                        } else {
                            *gi + grad_terms[i]
                        };
                    }
                    count += 1;
                    if let Some(p) = watch.progress {
                        p(count, e + v.total());
                    }
                    if watch.interrupt.is_some_and(Interrupt::requested) {
                        return Err(FitError::Interrupted);
                    }
                    Ok(e + v.total())
                },
                &LbfgsOptions {
                    memory,
                    max_iterations: options.max_iterations,
                    tolerance: options.tolerance,
                },
            )?;
            Ok((
                result.energies,
                result.iterations,
                result.converged,
                Duration::ZERO,
                t.elapsed(),
            ))
        }
    }
}

/// The handle set for an ARAP instance used only to evaluate energies and gradients (those do not
/// depend on the handle set, but a set-up needs every component anchored): the hard handles, or
/// vertex 0 when there are none.
fn anchor(hard: &[VertexId]) -> Vec<VertexId> {
    if hard.is_empty() {
        vec![VertexId(0)]
    } else {
        hard.to_vec()
    }
}

/// The rotation and translation minimising `sum_k |R a_k + t - b_k|^2` (Kabsch, with the reflection
/// fixed so `det R = 1`). Identity for fewer than three points.
pub fn best_rigid_motion(a: &[Vec3], b: &[Vec3]) -> (nalgebra::Matrix3<f64>, Vec3) {
    let n = a.len().min(b.len());
    if n < 3 {
        return (nalgebra::Matrix3::identity(), Vec3::zeros());
    }
    let ca = a[..n].iter().sum::<Vec3>() / n as f64;
    let cb = b[..n].iter().sum::<Vec3>() / n as f64;
    let mut h = nalgebra::Matrix3::zeros();
    for (p, q) in a[..n].iter().zip(&b[..n]) {
        h += (q - cb) * (p - ca).transpose();
    }
    let r = crate::arap::fit_rotation(&h.transpose());
    (r, cb - r * ca)
}

/// The smallest power of two `>= x` (for finite `x > 0`).
fn power_of_two_above(x: f64) -> f64 {
    2f64.powi(x.log2().ceil() as i32)
}

/// The soft weight of a vertex no term is acting on (relative to cotangent weights of order 1):
/// small enough not to hold it back, large enough to keep the system well conditioned.
const WEIGHT_FLOOR: f64 = 1e-6;

/// Local/global: every non-handle vertex is a soft vertex with a constant weight `W_i`; before each
/// energy evaluation its target is set to `x_i - G_i / (2 W_i)` with `G` the gradient of the added
/// terms, so the global step minimises a quadratic model of them that matches their gradient.
#[allow(clippy::too_many_arguments)] // the pieces of one solve, all needed, all distinct
fn local_global(
    template: &Template,
    terms: &Terms<'_>,
    hard_ids: &[VertexId],
    hard_targets: &[Vec3],
    x: &mut [Vec3],
    options: &FitOptions,
    acceleration: Acceleration,
    watch: Watch<'_>,
) -> Result<Outcome, FitError> {
    let n = x.len();
    let t = Instant::now();
    let is_hard: HashSet<usize> = hard_ids.iter().map(|v| v.idx()).collect();
    // Every vertex a term can reach is a soft vertex; its weight is the largest weight of the terms
    // that have acted on it so far (a numeric refactorization when that grows), over a tiny floor
    // that keeps the system structure fixed.
    let reachable =
        terms.prior.is_some() || terms.collision.is_some() || terms.silhouette.is_some();
    let soft_handles: HashSet<usize> = terms.handles.iter().map(|&(v, _)| v).collect();
    let soft: Vec<(VertexId, f64)> = (0..n)
        .filter(|i| !is_hard.contains(i) && (reachable || soft_handles.contains(i)))
        .map(|i| (VertexId(i as u32), WEIGHT_FLOOR))
        .collect();
    let mut arap = Arap::new(&template.mesh, options.energy, hard_ids, &soft)?;
    arap.set_scale_range(options.stretch)?;
    arap.set_interrupt(watch.interrupt.cloned());
    let setup = t.elapsed();
    let mut grad = vec![Vec3::zeros(); n];
    let mut curvature = vec![0.0; n];
    let failure: std::cell::RefCell<Option<FitError>> = Default::default();
    let mut count = 0usize;
    let mut update = |pos: &[Vec3], targets: &mut [Vec3], weights: &mut [f64]| -> f64 {
        match terms.evaluate_with_curvature(pos, &mut grad, Some(&mut curvature)) {
            Ok(values) => {
                let mut model = 0.0;
                for (k, &(v, _)) in soft.iter().enumerate() {
                    // Weights only grow: a vertex that touched a term keeps its weight, so contact
                    // does not chatter (on, off, on) and the factorization settles.
                    // Rounded up to a power of two (still a majorizer), so the factorization is
                    // refreshed only when a weight at least doubles.
                    let w = weights[k].max(power_of_two_above(WEIGHT_FLOOR + curvature[v.idx()]));
                    let g = grad[v.idx()];
                    weights[k] = w;
                    targets[k] = pos[v.idx()] - g / (2.0 * w);
                    model += g.norm_squared() / (4.0 * w);
                }
                count += 1;
                if let Some(p) = watch.progress {
                    p(count, values.total());
                }
                values.total() - model
            }
            Err(e) => {
                failure.borrow_mut().get_or_insert(e);
                f64::NAN
            }
        }
    };
    // One solve, the windowed rule asked after every iteration: the acceleration keeps its
    // history over the whole fit.
    let t = Instant::now();
    let (tolerance, window) = (options.tolerance, options.window);
    let mut stop = |energies: &[f64]| {
        tolerance > 0.0
            && energies.len() > window
            && window_decrease(energies, window).abs() <= tolerance
    };
    let result = arap.solve_until(
        hard_targets,
        x,
        &SolveOptions {
            max_iterations: options.max_iterations,
            tolerance: 0.0,
            acceleration,
        },
        Some(&mut update),
        &mut stop,
    );
    if let Some(e) = failure.borrow_mut().take() {
        return Err(e);
    }
    let report = result.map_err(|e| match e {
        ArapError::Interrupted { .. } => FitError::Interrupted,
        e => FitError::Arap(e),
    })?;
    let (energies, iterations, converged) = (report.energies, report.iterations, report.converged);
    Ok((energies, iterations, converged, setup, t.elapsed()))
}
