//! Target lines in other units or another frame are refused (millimetres, centimetres, metres named
//! with both bounding boxes); the bundled and synthetic lines pass; and the console summary of
//! `darts fit` names convergence, iterations and the lines inside the body with their depth.

mod common;

use std::process::Command;

use common::{load, repo};
use darts::fit::files::{check_targets, read_target_lines, write_target_lines};
use darts::fit::{fit, synthetic_case, FitError, FitInputs, FitOptions};
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::query::SurfaceQuery;
use darts::template::{Category, Template};

fn template(c: Category) -> Template {
    Template::load(&repo("data/templates"), c).unwrap()
}

/// The bundled target lines (a long-sleeve dress, decimetres).
fn bundled() -> Vec<FeatureLine> {
    read_target_lines(&repo("data/regress/lines.json")).unwrap()
}

fn moved(lines: &[FeatureLine], f: impl Fn(&Vec3) -> Vec3) -> Vec<FeatureLine> {
    lines
        .iter()
        .map(|l| FeatureLine {
            points: l.points.iter().map(&f).collect(),
            ..l.clone()
        })
        .collect()
}

fn fit_error(t: &Template, targets: &[FeatureLine]) -> FitError {
    let inputs = FitInputs {
        targets,
        prior: None,
        scan: None,
        silhouette: None,
        progress: None,
        interrupt: None,
        initial: None,
    };
    match fit(t, inputs, &FitOptions::default()) {
        Err(e) => e,
        Ok(_) => panic!("the fit took the lines"),
    }
}

#[test]
fn bundled_lines_in_millimetres_centimetres_or_metres_are_refused_naming_the_unit() {
    let t = template(Category::LongSleeveDress);
    for (scale, unit) in [
        (100.0, "millimetres"),
        (10.0, "centimetres"),
        (0.1, "metres"),
    ] {
        let e = fit_error(&t, &moved(&bundled(), |p| p * scale));
        let msg = e.to_string();
        match e {
            FitError::TargetUnits { ratio, units, .. } => {
                assert!(units.starts_with(unit), "{scale}: {msg}");
                assert!((ratio / scale - 1.0).abs() < 0.3, "{scale}: {msg}");
            }
            _ => panic!("{scale}: expected a units error, got {msg}"),
        }
        assert!(
            msg.contains("bounding box is [") && msg.contains("the template lines' ["),
            "{msg}"
        );
    }
}

#[test]
fn lines_far_off_the_template_frame_are_refused() {
    let t = template(Category::Skirt);
    let shift = Vec3::new(0.0, 0.0, 40.0);
    let e = fit_error(&t, &moved(&t.lines, |p| p + shift));
    assert!(matches!(e, FitError::TargetFrame { .. }), "{e}");
    assert!(e.to_string().contains("another origin or up axis"), "{e}");
}

#[test]
fn bundled_own_and_synthetic_lines_pass_the_check() {
    check_targets(&bundled(), &template(Category::LongSleeveDress)).unwrap();
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    for c in Category::ALL {
        let t = template(c);
        check_targets(&t.lines, &t).unwrap();
        for seed in [1, 2] {
            let (_, targets) =
                synthetic_case(&t, &query, FitOptions::default().clearance, true, seed).unwrap();
            check_targets(&targets, &t).unwrap_or_else(|e| panic!("{c} seed {seed}: {e}"));
        }
    }
}

/// `darts fit --category skirt --lines <lines> <extra>` into a fresh folder: its stdout and report.
fn darts_fit(lines: &[FeatureLine], extra: &[&str]) -> (String, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lines.json");
    write_target_lines(&path, lines).unwrap();
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(["fit", "--category", "skirt", "--lines"])
        .arg(&path)
        .args(extra)
        .arg("-o")
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    (stdout, report)
}

#[test]
fn the_fit_summary_names_convergence_iterations_and_lines_inside_the_body_in_mm() {
    let t = template(Category::Skirt);
    let (stdout, report) = darts_fit(&t.lines, &[]);
    let iterations = report["iterations"].as_u64().unwrap();
    assert!(
        stdout.contains(&format!("fit converged after {iterations} iterations")),
        "{stdout}"
    );
    assert!(
        stdout.contains("target lines inside the body: none"),
        "{stdout}"
    );
    assert!(
        stdout.contains("vertices inside the body: 0,") && stdout.contains("mm"),
        "{stdout}"
    );
    // The waist pulled in to half its size, inside the hips.
    let waist = t.line("waist").unwrap();
    let c = waist.centroid();
    let tight: Vec<FeatureLine> = t
        .lines
        .iter()
        .map(|l| match l.name.as_str() {
            "waist" => FeatureLine {
                points: l.points.iter().map(|p| c + (p - c) * 0.5).collect(),
                vertices: None,
                ..l.clone()
            },
            _ => l.clone(),
        })
        .collect();
    let (stdout, report) = darts_fit(&tight, &["--iters", "60"]);
    let inside = report["lines_inside_prior"].as_array().unwrap();
    assert_eq!(inside.len(), 1, "{report}");
    assert_eq!(inside[0][0], "waist");
    let depth = 100.0 * inside[0][1].as_f64().unwrap();
    assert!(depth > 1.0, "{depth} mm");
    assert!(
        stdout.contains(&format!(
            "target lines inside the body: waist {depth:.2} mm deep"
        )),
        "{stdout}"
    );
}
