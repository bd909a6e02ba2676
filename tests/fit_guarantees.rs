//! What a fit promises with a body prior: it converges by its own rule, no vertex ends more than
//! the penetration tolerance inside the body, the lines meet their targets, and target lines that
//! lie inside the body are reported by name.

mod common;

use common::{load, repo};
use darts::fit::variations::{line_clearance, line_variation, reshape_line, VariationOptions};
use darts::fit::{fit, FitInputs, FitOptions};
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::query::SurfaceQuery;
use darts::template::{Category, Template};

fn template(c: Category) -> Template {
    Template::load(&repo("data/templates"), c).unwrap()
}

fn body() -> SurfaceQuery {
    SurfaceQuery::new(&load("data/makehuman/body_apose.obj")).unwrap()
}

fn run(
    t: &Template,
    targets: &[FeatureLine],
    body: &SurfaceQuery,
    options: &FitOptions,
) -> darts::fit::FitReport {
    fit(
        t,
        FitInputs {
            targets,
            prior: Some(body),
            scan: None,
            silhouette: None,
            progress: None,
            interrupt: None,
            initial: None,
        },
        options,
    )
    .unwrap()
    .report
}

/// Fits `category` to its seeded fresh targets (lines outside the body) with the default
/// options, and checks the fit converged within the cap, outside the body, on its lines.
fn assert_fresh_fit_converges_outside_on_its_lines(
    body: &SurfaceQuery,
    category: Category,
    seed: u64,
) {
    let tolerance = FitOptions::default().penetration_tolerance.unwrap();
    let t = template(category);
    let v = line_variation(&t, body, seed, &VariationOptions::default()).unwrap();
    for line in &v.targets {
        assert!(line_clearance(line, body).unwrap() >= 0.05, "{}", line.name);
    }
    let r = run(&t, &v.targets, body, &FitOptions::default());
    assert!(
        r.converged,
        "{category} (seed {seed}): {} iterations, window decrease {:e}",
        r.iterations, r.window_decrease
    );
    assert!(r.window_decrease.abs() <= FitOptions::default().tolerance);
    assert!(
        r.lines_inside_prior.is_empty(),
        "{:?}",
        r.lines_inside_prior
    );
    assert!(
        r.max_depth <= tolerance,
        "{category}: depth {}",
        r.max_depth
    );
    assert!(r.line_error_max < 0.01, "{category}: {}", r.line_error_max);
}

#[test]
fn fresh_targets_converge_outside_the_body_on_their_lines() {
    let body = body();
    for (category, seed) in [
        (Category::ShortPants, 3),
        (Category::NoSleeveUpper, 5),
        (Category::ShortSleeveUpper, 7),
    ] {
        assert_fresh_fit_converges_outside_on_its_lines(&body, category, seed);
    }
}

/// The two dress targets of `fit_variations 1` that stopped at the iteration cap while every
/// refactorization (a soft weight doubling as the contact set grows) cleared Anderson's history.
#[test]
fn dresses_whose_contact_set_grows_for_long_converge_within_the_cap() {
    let body = body();
    for (category, seed) in [
        (Category::LongSleeveDress, 1000),
        (Category::NoSleeveDress, 1021),
    ] {
        assert_fresh_fit_converges_outside_on_its_lines(&body, category, seed);
    }
}

#[test]
fn variations_are_seeded_and_stay_in_their_ranges() {
    let body = body();
    let t = template(Category::LongSleeveUpper);
    let o = VariationOptions::default();
    let a = line_variation(&t, &body, 11, &o).unwrap();
    let b = line_variation(&t, &body, 11, &o).unwrap();
    assert_eq!(a.targets.len(), t.lines.len());
    for ((x, y), c) in a.targets.iter().zip(&b.targets).zip(&a.changes) {
        assert_eq!(x.points, y.points);
        assert!((1.0..=1.0 + o.max_widen).contains(&c.scale), "{c:?}");
        assert!((0.0..=o.max_lower).contains(&c.lowered), "{c:?}");
        assert!(
            (o.cuff_shift.0..=o.cuff_shift.1).contains(&c.along_limb),
            "{c:?}"
        );
    }
}

#[test]
fn a_target_line_inside_the_body_is_named_and_the_rest_stays_out() {
    let body = body();
    let t = template(Category::Skirt);
    // The waist pulled to 80% of its size: inside the body; the hem as it is.
    let waist = reshape_line(t.line("waist").unwrap(), Vec3::y(), 0.8, Vec3::zeros());
    let hem = t.line("hem").unwrap().clone();
    assert!(line_clearance(&waist, &body).unwrap() < 0.0);
    // A weak penetration term, so the guarantee, not the penalty, keeps the garment out.
    let options = FitOptions {
        penetration_weight: 0.05,
        ..FitOptions::default()
    };
    let r = run(&t, &[waist, hem], &body, &options);
    let names: Vec<&str> = r
        .lines_inside_prior
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(names, ["waist"], "{:?}", r.lines_inside_prior);
    assert!(r.lines_inside_prior[0].1 > 0.01);
    // Every other vertex is held out of the body (the waist's neighbours had to be moved out).
    assert!(r.guarantee_rounds >= 1 && r.guarantee_vertices > 0, "{r:?}");
    assert!(r.max_depth <= FitOptions::default().penetration_tolerance.unwrap());
    assert!(r.line_error_max < 1e-9, "handles keep their targets");
}
