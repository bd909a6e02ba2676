//! Garment fitting (the CRDL layer): identities, the penetration term, gradients, both solvers, and
//! every error path.

mod common;

use common::{load, repo};
use darts::arap::Acceleration;
use darts::camera::{Camera, Mask};
use darts::fit::{fit, FitError, FitInputs, FitOptions, HandleMode, SilhouetteTerm, Solver};
use darts::fit::{CollisionTerm, PriorTerm, Terms};
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::mesh::VertexId;
use darts::query::SurfaceQuery;
use darts::template::{Category, Template};
use nalgebra::{Rotation3, Unit};

fn template(c: Category) -> Template {
    Template::load(&repo("data/templates"), c).unwrap()
}

fn inputs<'a>(targets: &'a [FeatureLine], prior: Option<&'a SurfaceQuery>) -> FitInputs<'a> {
    FitInputs {
        targets,
        prior,
        scan: None,
        silhouette: None,
        progress: None,
        interrupt: None,
        initial: None,
    }
}

/// Target lines: each of `t`'s lines with its points moved by `f(point, line centroid)`, without
/// vertex ids.
fn moved_lines(t: &Template, f: impl Fn(&Vec3, Vec3) -> Vec3) -> Vec<FeatureLine> {
    t.lines
        .iter()
        .map(|l| {
            let c = l.centroid();
            FeatureLine {
                points: l.points.iter().map(|p| f(p, c)).collect(),
                vertices: None,
                ..l.clone()
            }
        })
        .collect()
}

fn max_distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

#[test]
fn targets_at_the_template_lines_leave_the_template_unchanged() {
    let t = template(Category::ShortPants);
    let targets: Vec<FeatureLine> = t.lines.clone();
    for solver in [
        Solver::LocalGlobal {
            acceleration: Acceleration::Anderson { window: 5 },
        },
        Solver::Lbfgs { memory: 8 },
    ] {
        let options = FitOptions {
            solver,
            ..FitOptions::default()
        };
        let result = fit(&t, inputs(&targets, None), &options).unwrap();
        let d = max_distance(
            result.template.mesh.positions.as_slice(),
            t.mesh.positions.as_slice(),
        );
        assert!(d < 1e-9, "{solver:?}: moved by {d}");
        assert!(result.report.energies.last().unwrap().abs() < 1e-9);
    }
}

#[test]
fn rigidly_moved_targets_move_the_template_rigidly() {
    let t = template(Category::ShortSleeveUpper);
    let rot = Rotation3::from_axis_angle(&Unit::new_normalize(Vec3::new(0.3, 1.0, -0.2)), 0.6);
    let shift = Vec3::new(0.4, -0.7, 1.1);
    let motion = |p: &Vec3| rot * p + shift;
    let targets = moved_lines(&t, |p, _| motion(p));
    let options = FitOptions {
        max_iterations: 400,
        tolerance: 0.0,
        ..FitOptions::default()
    };
    let result = fit(&t, inputs(&targets, None), &options).unwrap();
    let want: Vec<Vec3> = t.mesh.positions.as_slice().iter().map(motion).collect();
    let d = max_distance(result.template.mesh.positions.as_slice(), &want);
    assert!(d < 1e-6, "off the rigid motion by {d}");
    assert!(result.report.line_error_max < 1e-12);
}

#[test]
fn the_penetration_term_keeps_the_garment_outside_the_body() {
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let t = template(Category::LongSleeveUpper);
    // Cuffs and waist pulled in tight (70% of their size): ARAP alone would push the sleeves and
    // the torso into the body.
    let targets = moved_lines(&t, |p, c| c + (p - c) * 0.7);
    let run = |penetration_weight: f64| {
        let options = FitOptions {
            penetration_weight,
            fit_weight: 0.0,
            ..FitOptions::default()
        };
        fit(&t, inputs(&targets, Some(&query)), &options)
            .unwrap()
            .report
    };
    let free = run(0.0);
    let kept = run(FitOptions::default().penetration_weight);
    assert!(
        free.vertices_inside_prior > 50,
        "the test must provoke penetration: {}",
        free.vertices_inside_prior
    );
    // The line vertices are held at their (inside) targets, so only they and their neighbourhood
    // may stay in.
    let lines: usize = t.lines.iter().map(|l| l.n_points()).sum();
    assert!(
        kept.vertices_inside_prior <= 2 * lines,
        "{} vertices inside with the term ({} without)",
        kept.vertices_inside_prior,
        free.vertices_inside_prior
    );
    assert!(kept.vertices_inside_prior * 4 < free.vertices_inside_prior);
}

#[test]
fn the_added_terms_have_their_exact_gradient() {
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let t = template(Category::ShortPants);
    // Move the garment about so some vertices penetrate, some hug, some are far.
    let x: Vec<Vec3> = t
        .mesh
        .positions
        .as_slice()
        .iter()
        .enumerate()
        .map(|(i, p)| p + Vec3::new(0.0, 0.0, 0.08 * ((i as f64) * 0.37).sin()))
        .collect();
    let camera = Camera::look_at(
        Vec3::new(0.0, 0.0, 40.0),
        Vec3::new(0.0, -1.0, 0.0),
        Vec3::y(),
        900.0,
        900.0,
        200,
        200,
    )
    .unwrap();
    let mask = Mask::from_fn(200, 200, |i, j| {
        (i as f64 - 100.0).abs() < 30.0 && (j as f64 - 100.0).abs() < 45.0
    })
    .unwrap();
    let terms = Terms {
        handles: vec![
            (3, Vec3::new(1.0, 0.0, 0.0)),
            (10, Vec3::new(0.0, 1.0, 0.0)),
        ],
        handle_weight: 2.0,
        area: (0..x.len()).map(|i| 1.0 + 0.1 * (i % 3) as f64).collect(),
        prior: Some(PriorTerm {
            query: &query,
            signed: true,
            weight: 0.7,
            clearance: 0.05,
            radius: 0.2,
            normal_check: None,
        }),
        collision: Some(CollisionTerm {
            query: &query,
            weight: 5.0,
            clearance: 0.05,
        }),
        silhouette: Some(SilhouetteTerm::new(&mask, camera, 1e-3).unwrap()),
        requery: 0.0,
        prior_cache: Default::default(),
        collision_cache: Default::default(),
    };
    let mut g = vec![Vec3::zeros(); x.len()];
    let v = terms.evaluate(&x, &mut g).unwrap();
    assert!(
        v.fit > 0.0 && v.penetration > 0.0 && v.silhouette > 0.0 && v.handles > 0.0,
        "{v:?}"
    );
    let h = 1e-7;
    let mut scratch = vec![Vec3::zeros(); x.len()];
    let mut checked = 0;
    for i in (0..x.len()).step_by(7) {
        for a in 0..3 {
            let mut xp = x.clone();
            xp[i][a] += h;
            let mut xm = x.clone();
            xm[i][a] -= h;
            let e0 = terms.evaluate(&x, &mut scratch).unwrap().total();
            let ep = terms.evaluate(&xp, &mut scratch).unwrap().total();
            let em = terms.evaluate(&xm, &mut scratch).unwrap().total();
            let fd = (ep - em) / (2.0 * h);
            // Terms switch on and off at thresholds, nearest contour vertices change, and the
            // distance has kinks on the prior's medial axis (e.g. between the legs): skip the few
            // coordinates where the one-sided differences disagree (not differentiable there).
            let (forward, backward) = ((ep - e0) / h, (e0 - em) / h);
            if (forward - backward).abs() > 1e-3 * (1.0 + g[i][a].abs()) {
                continue;
            }
            assert!(
                (fd - g[i][a]).abs() <= 1e-5 * (1.0 + g[i][a].abs()),
                "vertex {i} axis {a}: analytic {} vs finite difference {fd}",
                g[i][a]
            );
            checked += 1;
        }
    }
    assert!(checked > 100, "only {checked} coordinates checked");
}

#[test]
fn an_interrupt_stops_either_solver_with_a_named_error() {
    use darts::fit::FitError;
    use darts::interrupt::Interrupt;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    let t = template(Category::Skirt);
    let targets = moved_lines(&t, |p, c| c + (p - c) * 1.2);
    for solver in [FitOptions::default().solver, Solver::Lbfgs { memory: 5 }] {
        let asked = Arc::new(AtomicUsize::new(0));
        let counter = asked.clone();
        let stop = Interrupt::new(move || counter.fetch_add(1, Ordering::Relaxed) >= 4);
        let options = FitOptions {
            solver,
            tolerance: 0.0,
            ..FitOptions::default()
        };
        let err = fit(
            &t,
            FitInputs {
                interrupt: Some(&stop),
                ..inputs(&targets, None)
            },
            &options,
        )
        .err()
        .expect("the fit is interrupted");
        assert!(matches!(err, FitError::Interrupted), "{solver:?}: {err}");
        assert_eq!(err.to_string(), "the fit was interrupted");
        assert_eq!(
            asked.load(Ordering::Relaxed),
            5,
            "{solver:?}: stops at the first yes"
        );
    }
}

#[test]
fn both_solvers_reach_the_same_fit() {
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let t = template(Category::ShortPants);
    let targets = moved_lines(&t, |p, _| p + Vec3::new(0.0, -0.3, 0.05));
    let lg = fit(
        &t,
        inputs(&targets, Some(&query)),
        &FitOptions {
            max_iterations: 400,
            tolerance: 1e-9,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let lb = fit(
        &t,
        inputs(&targets, Some(&query)),
        &FitOptions {
            solver: Solver::Lbfgs { memory: 10 },
            max_iterations: 2000,
            tolerance: 1e-11,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let (e1, e2) = (
        *lg.report.energies.last().unwrap(),
        *lb.report.energies.last().unwrap(),
    );
    let start = lg.report.energies[0];
    assert!(
        e1 < 0.5 * start && e2 < 0.5 * start,
        "start {start}, local/global {e1}, L-BFGS {e2}"
    );
    assert!(
        (e1 - e2).abs() < 0.02 * e1.max(e2),
        "local/global {e1} vs L-BFGS {e2}"
    );
    // L-BFGS energies never increase (Armijo).
    assert!(lb.report.energies.windows(2).all(|w| w[1] <= w[0]));
}

#[test]
fn soft_handles_approach_hard_handles_as_their_weight_grows() {
    let t = template(Category::Skirt);
    let targets = moved_lines(&t, |p, c| c + (p - c) * 1.2 - Vec3::new(0.0, 0.5, 0.0));
    let err = |w: f64| {
        let options = FitOptions {
            handles: HandleMode::Soft(w),
            ..FitOptions::default()
        };
        fit(&t, inputs(&targets, None), &options)
            .unwrap()
            .report
            .line_error_mean
    };
    let (e1, e2) = (err(1.0), err(1000.0));
    assert!(e2 < 0.25 * e1, "line errors {e1} (w=1), {e2} (w=1000)");
}

// ---- errors ----

#[test]
fn a_target_naming_no_template_line_is_refused() {
    let t = template(Category::Skirt);
    let mut line = t.lines[0].clone();
    line.name = "cuff_L".into();
    let e = fit(&t, inputs(&[line], None), &FitOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, FitError::UnknownLine { .. }), "{e}");
    assert!(
        e.to_string().contains("waist") && e.to_string().contains("hem"),
        "{e}"
    );
}

#[test]
fn no_targets_duplicates_and_short_lines_are_refused() {
    let t = template(Category::Skirt);
    let e = fit(&t, inputs(&[], None), &FitOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, FitError::NoTargets), "{e}");
    let w = t.lines[0].clone();
    let e = fit(
        &t,
        inputs(&[w.clone(), w.clone()], None),
        &FitOptions::default(),
    )
    .err()
    .unwrap();
    assert!(matches!(e, FitError::DuplicateLine(_)), "{e}");
    let short = FeatureLine {
        points: w.points[..2].to_vec(),
        vertices: None,
        ..w.clone()
    };
    let e = fit(&t, inputs(&[short], None), &FitOptions::default())
        .err()
        .unwrap();
    assert!(
        matches!(
            e,
            FitError::Lines(darts::lines::LinesError::TooFewPoints { .. })
        ),
        "{e}"
    );
}

#[test]
fn non_finite_targets_and_options_are_refused() {
    let t = template(Category::Skirt);
    let mut bad = t.lines[0].clone();
    bad.vertices = None;
    bad.points[4].y = f64::NAN;
    let e = fit(&t, inputs(&[bad], None), &FitOptions::default())
        .err()
        .unwrap();
    assert!(
        matches!(
            e,
            FitError::Lines(darts::lines::LinesError::NonFinite { .. })
        ),
        "{e}"
    );
    for options in [
        FitOptions {
            fit_weight: f64::NAN,
            ..FitOptions::default()
        },
        FitOptions {
            clearance: -1.0,
            ..FitOptions::default()
        },
        FitOptions {
            handles: HandleMode::Soft(0.0),
            ..FitOptions::default()
        },
    ] {
        let e = fit(&t, inputs(&t.lines, None), &options).err().unwrap();
        assert!(matches!(e, FitError::BadOption { .. }), "{e}");
    }
}

#[test]
fn a_mask_without_its_camera_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("mask.png");
    image::GrayImage::from_pixel(8, 8, image::Luma([255]))
        .save(&png)
        .unwrap();
    let e = SilhouetteTerm::from_files(Some(&png), None, 1.0)
        .err()
        .unwrap();
    assert!(matches!(e, FitError::MaskWithoutCamera(_)), "{e}");
    let e = SilhouetteTerm::from_files(None, Some(&png), 1.0)
        .err()
        .unwrap();
    assert!(matches!(e, FitError::MaskWithoutCamera(_)), "{e}");
    assert!(SilhouetteTerm::from_files(None, None, 1.0)
        .unwrap()
        .is_none());
}

#[test]
fn target_line_files_round_trip_and_bad_files_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let t = template(Category::LongPants);
    let p = dir.path().join("lines.json");
    darts::fit::files::write_target_lines(&p, &t.lines).unwrap();
    let back = darts::fit::files::read_target_lines(&p).unwrap();
    assert_eq!(back, t.lines);
    std::fs::write(
        &p,
        r#"{"lines": [{"name": "waist", "points": [[0,0,0],[1,0,0]], "closed": true}]}"#,
    )
    .unwrap();
    let e = darts::fit::files::read_target_lines(&p).err().unwrap();
    assert!(e.to_string().contains("waist"), "{e}");
    std::fs::write(&p, "{\"lines\": [\n{\"name\": 3}]}").unwrap();
    let e = darts::fit::files::read_target_lines(&p).err().unwrap();
    assert!(e.to_string().contains(":2"), "names the line: {e}");
}

#[test]
fn unknown_categories_are_refused_by_name() {
    let e = "poncho".parse::<Category>().unwrap_err();
    assert!(e.to_string().contains("poncho") && e.to_string().contains("skirt"));
}

#[test]
fn a_fitted_template_saves_and_loads_as_its_category() {
    let t = template(Category::ShortPants);
    let targets = moved_lines(&t, |p, _| *p);
    let fitted = fit(&t, inputs(&targets, None), &FitOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    fitted.template.save(dir.path()).unwrap();
    let back = Template::load(dir.path(), Category::ShortPants).unwrap();
    assert_eq!(back.mesh.n_vertices(), t.mesh.n_vertices());
    assert_eq!(back.body_map, t.body_map);
    assert_eq!(
        back.mesh.position(VertexId(5)),
        fitted.template.mesh.position(VertexId(5))
    );
}

/// A mask of `mesh` seen by `camera`: pixels whose centre falls in a projected triangle.
fn silhouette_mask(mesh: &darts::mesh::TriMesh, camera: &Camera) -> Mask {
    let (w, h) = (camera.width(), camera.height());
    let mut on = vec![false; (w * h) as usize];
    for f in mesh.connectivity.faces() {
        let Some(p) = mesh
            .face_points(f)
            .iter()
            .map(|p| camera.project(*p))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let (lo_u, hi_u) = (
            p.iter().map(|q| q.0).fold(f64::INFINITY, f64::min),
            p.iter().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max),
        );
        let (lo_v, hi_v) = (
            p.iter().map(|q| q.1).fold(f64::INFINITY, f64::min),
            p.iter().map(|q| q.1).fold(f64::NEG_INFINITY, f64::max),
        );
        let edge = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| {
            (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
        };
        for j in lo_v.ceil().max(0.0) as u32..=(hi_v.floor().min(h as f64 - 1.0)).max(0.0) as u32 {
            for i in
                lo_u.ceil().max(0.0) as u32..=(hi_u.floor().min(w as f64 - 1.0)).max(0.0) as u32
            {
                let c = (i as f64, j as f64);
                let (d0, d1, d2) = (
                    edge(p[0], p[1], c),
                    edge(p[1], p[2], c),
                    edge(p[2], p[0], c),
                );
                if (d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0) {
                    on[(j * w + i) as usize] = true;
                }
            }
        }
    }
    Mask::new(w, h, on).unwrap()
}

#[test]
fn a_silhouette_pulls_the_outline_toward_the_mask() {
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let t = template(Category::Skirt);
    // Ground truth: the skirt flared; its lines are the targets, its front silhouette the mask.
    let gt_pos = darts::fit::synthetic::warp(
        t.mesh.positions.as_slice(),
        Vec3::y(),
        &[darts::fit::synthetic::Warp::Flare { amount: 0.4 }],
    );
    let gt = t.with_positions(gt_pos).unwrap();
    let camera = Camera::look_at(
        Vec3::new(0.0, -2.0, 60.0),
        Vec3::new(0.0, -2.0, 0.0),
        Vec3::y(),
        1200.0,
        1200.0,
        160,
        200,
    )
    .unwrap();
    let mask = silhouette_mask(&gt.mesh, &camera);
    assert!(mask.count_foreground() > 2000);
    let targets = moved_lines(&gt, |p, _| *p);
    let run = |with_mask: bool| {
        let silhouette =
            with_mask.then(|| SilhouetteTerm::new(&mask, camera.clone(), 1.0).unwrap());
        let options = FitOptions {
            silhouette_weight: 1.0,
            ..FitOptions::default()
        };
        let fitted = fit(
            &t,
            FitInputs {
                targets: &targets,
                prior: Some(&query),
                scan: None,
                silhouette,
                progress: None,
                interrupt: None,
                initial: None,
            },
            &options,
        )
        .unwrap();
        // Score both fits with the same silhouette term.
        let score = Terms {
            handles: Vec::new(),
            handle_weight: 0.0,
            area: vec![1.0; t.mesh.n_vertices()],
            prior: None,
            collision: None,
            silhouette: Some(SilhouetteTerm::new(&mask, camera.clone(), 1.0).unwrap()),
            requery: 0.0,
            prior_cache: Default::default(),
            collision_cache: Default::default(),
        };
        let mut g = vec![Vec3::zeros(); t.mesh.n_vertices()];
        score
            .evaluate(fitted.template.mesh.positions.as_slice(), &mut g)
            .unwrap()
            .silhouette
    };
    let (without, with) = (run(false), run(true));
    assert!(
        with < 0.8 * without,
        "silhouette misfit {with} with the term, {without} without"
    );
}

#[test]
fn reusing_distances_to_first_order_gives_the_fit_of_exact_queries() {
    // A flared skirt fitted to the body: with every distance queried exactly, and with vertices
    // that moved less than 1 mm reusing their last query (the default).
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let t = template(Category::Skirt);
    let targets = moved_lines(&t, |p, c| {
        let r = p - c;
        c + Vec3::new(r.x * 1.15, r.y - 0.3 * (c.y < 0.0) as u8 as f64, r.z * 1.15)
    });
    let run = |requery: f64| {
        let options = FitOptions {
            requery,
            ..FitOptions::default()
        };
        fit(&t, inputs(&targets, Some(&query)), &options).unwrap()
    };
    let exact = run(0.0);
    let reused = run(FitOptions::default().requery);
    let d = max_distance(
        exact.template.mesh.positions.as_slice(),
        reused.template.mesh.positions.as_slice(),
    );
    assert!(d < 0.02, "fits differ by {d} dm");
    // The report is exact either way: its terms equal a fresh exact evaluation.
    let fresh = Terms {
        handles: Vec::new(),
        handle_weight: 0.0,
        area: {
            let m = darts::mesh::vertex_masses(&t.mesh, darts::mesh::MassKind::Voronoi);
            let mean = m.as_slice().iter().sum::<f64>() / m.as_slice().len() as f64;
            m.as_slice().iter().map(|a| a / mean).collect()
        },
        prior: Some(PriorTerm {
            query: &query,
            signed: true,
            weight: FitOptions::default().fit_weight,
            clearance: FitOptions::default().clearance,
            radius: FitOptions::default().fit_radius,
            normal_check: None,
        }),
        collision: Some(CollisionTerm {
            query: &query,
            weight: FitOptions::default().penetration_weight,
            clearance: FitOptions::default().clearance,
        }),
        silhouette: None,
        requery: 0.0,
        prior_cache: Default::default(),
        collision_cache: Default::default(),
    };
    let mut g = vec![Vec3::zeros(); t.mesh.n_vertices()];
    let v = fresh
        .evaluate(reused.template.mesh.positions.as_slice(), &mut g)
        .unwrap();
    let r = reused.report.terms;
    assert!((v.fit - r.fit).abs() <= 1e-12 * v.fit.abs().max(1e-300));
    assert!((v.penetration - r.penetration).abs() <= 1e-12 * v.penetration.abs().max(1e-300));
}

#[test]
fn a_negative_requery_distance_is_refused() {
    let t = template(Category::Skirt);
    let targets = moved_lines(&t, |p, _| *p);
    let options = FitOptions {
        requery: -1.0,
        ..FitOptions::default()
    };
    let err = fit(&t, inputs(&targets, None), &options).err().unwrap();
    assert!(
        matches!(
            err,
            FitError::BadOption {
                name: "requery",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn scan_surfaces_facing_away_from_the_garment_do_not_attract_it() {
    // A scan of the skirt 1 cm further out: with its faces toward the scanner it pulls the skirt
    // out; turned inside out (normals facing away from the garment's), the normal check ignores
    // it and the fit is the fit without a scan.
    let t = template(Category::Skirt);
    let normals = darts::mesh::geometry::vertex_normals(&t.mesh, Default::default());
    let out: Vec<Vec3> = t
        .mesh
        .positions
        .as_slice()
        .iter()
        .zip(normals.as_slice())
        .map(|(p, n)| p + 0.1 * n)
        .collect();
    let tris = t.mesh.triangle_indices();
    let scan = darts::mesh::TriMesh::from_triangles(out.clone(), &tris).unwrap();
    let flipped: Vec<[u32; 3]> = tris.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let inside_out = darts::mesh::TriMesh::from_triangles(out, &flipped).unwrap();
    let targets = moved_lines(&t, |p, _| *p);
    let run = |scan: Option<&SurfaceQuery>, cosine: f64| {
        let options = FitOptions {
            scan_normal_cosine: cosine,
            ..FitOptions::default()
        };
        let inputs = FitInputs {
            scan,
            ..inputs(&targets, None)
        };
        fit(&t, inputs, &options)
            .unwrap()
            .template
            .mesh
            .positions
            .as_slice()
            .to_vec()
    };
    let (q, q_flipped) = (
        SurfaceQuery::new(&scan).unwrap(),
        SurfaceQuery::new(&inside_out).unwrap(),
    );
    let none = run(None, 0.5);
    let pulled = run(Some(&q), 0.5);
    let ignored = run(Some(&q_flipped), 0.5);
    let unchecked = run(Some(&q_flipped), -1.0);
    assert!(max_distance(&none, &pulled) > 0.03, "the scan must pull");
    assert!(max_distance(&none, &ignored) < 1e-9);
    assert!(
        max_distance(&none, &unchecked) > 0.03,
        "without the check it pulls"
    );
    let bad = FitOptions {
        scan_normal_cosine: 1.5,
        ..FitOptions::default()
    };
    let err = fit(&t, inputs(&targets, None), &bad).err().unwrap();
    assert!(matches!(
        err,
        FitError::BadOption {
            name: "scan_normal_cosine",
            ..
        }
    ));
}

#[test]
fn a_zero_iteration_cap_reports_the_start_and_leaves_lines_on_their_targets() {
    let t = template(Category::Skirt);
    for solver in [FitOptions::default().solver, Solver::Lbfgs { memory: 5 }] {
        let options = FitOptions {
            max_iterations: 0,
            solver,
            ..FitOptions::default()
        };
        let result = fit(&t, inputs(&t.lines, None), &options).expect("a zero cap is valid");
        assert_eq!(result.report.iterations, 0, "{solver:?}");
        assert_eq!(
            result.report.energies.len(),
            1,
            "{solver:?}: the start only"
        );
        assert!(!result.report.converged, "{solver:?}");
        assert!(result.report.line_error_max < 1e-12, "{solver:?}");
    }
}

#[test]
fn a_target_point_far_beyond_the_template_is_an_outlier() {
    let t = template(Category::Skirt);
    let mut far = t.lines[1].clone();
    far.vertices = None;
    far.points[3] = Vec3::new(0.0, -1e6, 0.0);
    let e = fit(&t, inputs(&[far], None), &FitOptions::default())
        .err()
        .unwrap();
    assert!(
        matches!(&e, FitError::TargetOutlier { line, point: 3, .. } if line == "hem"),
        "{e}"
    );
    assert!(e.to_string().contains("an outlier, or other units?"), "{e}");
}
