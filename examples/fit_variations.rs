//! The demo's three fits and 18 fresh line targets (2 per category): whether each fit converged,
//! how deep any vertex is inside the body, how far the lines are from their targets, and the time.
//!
//! `cargo run --release --example fit_variations [-- SEED]` from the repository's root.

use std::time::Instant;

use darts::fit::variations::{line_variation, VariationOptions};
use darts::fit::{fit, FitInputs, FitOptions};
use darts::lines::FeatureLine;
use darts::query::SurfaceQuery;
use darts::template::{Category, Template};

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
        cases.push((
            name.into(),
            category,
            darts::fit::demo_targets(&t, library)?,
        ));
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
                interrupt: None,
                initial: None,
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
