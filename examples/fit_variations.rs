//! The demo's three fits and 18 fresh line targets (2 per category): whether each fit converged,
//! how deep any vertex is inside the body, how far the lines are from their targets, and the time.
//!
//! `cargo run --release --example fit_variations [-- SEED]` from the repository's root.

use std::time::Instant;

use darts::fit::variations::{line_variation, reshape_line, VariationOptions};
use darts::fit::{fit, FitInputs, FitOptions};
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::query::SurfaceQuery;
use darts::template::{load_body_lines, Category, Template};

/// The target lines of `darts demo` for the three categories it fits (its parameters).
fn demo_targets(
    library: &std::path::Path,
    category: Category,
    t: &Template,
) -> darts::Result<Vec<FeatureLine>> {
    let up = Vec3::y();
    let line = |n: &str| {
        t.line(n).cloned().ok_or_else(|| {
            darts::template::TemplateError::Invalid(format!("{category} has no line {n}"))
        })
    };
    Ok(match category {
        Category::Skirt => vec![
            line("waist")?,
            reshape_line(&line("hem")?, up, 1.3, Vec3::new(0.0, -1.5, 0.0)),
        ],
        Category::LongSleeveUpper => {
            let lines = load_body_lines(library)?;
            let mut out = vec![
                reshape_line(&line("neck")?, up, 1.12, Vec3::new(0.0, -0.25, 0.1)),
                reshape_line(&line("waist")?, up, 1.08, Vec3::new(0.0, -0.8, 0.0)),
            ];
            for side in ["L", "R"] {
                let wrist = line(&format!("wrist_{side}"))?;
                let upper = &lines[&format!("short_sleeve_{side}")].line;
                let shift = (upper.centroid() - wrist.centroid()) * 0.3;
                out.push(reshape_line(&wrist, up, 1.35, shift));
            }
            out
        }
        _ => vec![
            line("waist")?,
            reshape_line(&line("ankle_L")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
            reshape_line(&line("ankle_R")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
        ],
    })
}

fn main() -> darts::Result<()> {
    let seed: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap_or(1))
        .unwrap_or(1);
    let library = std::path::Path::new("data/templates");
    let body = darts::io::read_trimesh(std::path::Path::new("data/makehuman/body_apose.obj"))?;
    let query = SurfaceQuery::new(&body)?;
    let options = FitOptions::default();
    let mut cases: Vec<(String, Category, Vec<FeatureLine>)> = Vec::new();
    for (name, category) in [
        ("demo flared-skirt", Category::Skirt),
        ("demo 3/4-sleeve-top", Category::LongSleeveUpper),
        ("demo wide-trousers", Category::LongPants),
    ] {
        let t = Template::load(library, category)?;
        cases.push((name.into(), category, demo_targets(library, category, &t)?));
    }
    for (k, category) in Category::ALL.into_iter().enumerate() {
        let t = Template::load(library, category)?;
        for j in 0..2u64 {
            let s = seed.wrapping_mul(1000) + 10 * k as u64 + j;
            let v = line_variation(&t, &query, s, &VariationOptions::default())?;
            cases.push((format!("{} #{j}", category.name()), category, v.targets));
        }
    }
    println!(
        "{:<24} {:>6} {:>5} {:>9} {:>9} {:>9} {:>10} {:>9} {:>7} lines inside (mm)",
        "fit", "verts", "its", "converged", "depth mm", "line mm", "window dE", "|g|/|g0|", "ms"
    );
    let mut all_ok = true;
    for (name, category, targets) in &cases {
        let t = Template::load(library, *category)?;
        let start = Instant::now();
        let result = fit(
            &t,
            FitInputs {
                targets,
                prior: Some(&query),
                scan: None,
                silhouette: None,
                progress: None,
            },
            &options,
        )?;
        let ms = 1000.0 * start.elapsed().as_secs_f64();
        let r = &result.report;
        let inside: Vec<String> = r
            .lines_inside_prior
            .iter()
            .map(|(n, d)| format!("{n}:{:.1}", 100.0 * d))
            .collect();
        let ok = r.converged && r.max_depth <= 0.01 && r.line_error_max < 0.01;
        all_ok &= ok;
        println!(
            "{:<24} {:>6} {:>5} {:>9} {:>9.2} {:>9.3} {:>10.1e} {:>9.1e} {:>7.0} {}",
            name,
            t.mesh.n_vertices(),
            r.iterations + r.guarantee_iterations,
            r.converged,
            100.0 * r.max_depth,
            100.0 * r.line_error_max,
            r.window_decrease,
            r.gradient_ratio,
            ms,
            if inside.is_empty() {
                "-".into()
            } else {
                inside.join(",")
            },
        );
    }
    println!("all fits met the goals: {all_ok}");
    Ok(())
}
