//! `darts info`: what a mesh is and what is wrong with it ([`darts::io::MeshReport`]), as text or
//! JSON.

use std::path::Path;

use serde_json::Value;

use darts::io::MeshReport;

/// Prints the report; an error (non-zero exit) when the mesh has problems, after printing them.
pub fn run(path: &Path, as_json: bool) -> darts::Result<()> {
    let mesh_report = MeshReport::of_file(path)?;
    if as_json {
        let problems = mesh_report.problems.len();
        let report = serde_json::to_value(mesh_report).unwrap_or_default();
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
        return refuse_problems(path, problems);
    }
    print_report(&mesh_report)
}

/// Prints `mesh_report` as text; an error when it lists problems.
pub fn print_report(mesh_report: &MeshReport) -> darts::Result<()> {
    let report = serde_json::to_value(mesh_report).unwrap_or_default();
    print_text(&report);
    refuse_problems(Path::new(&mesh_report.file), mesh_report.problems.len())
}

/// An error naming the mesh `path` when its report lists `problems` (> 0).
fn refuse_problems(path: &Path, problems: usize) -> darts::Result<()> {
    if problems > 0 {
        return Err(darts::io::FileError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "the mesh has {problems} problem{} (listed above)",
                if problems == 1 { "" } else { "s" }
            ),
        }
        .into());
    }
    Ok(())
}

fn print_text(r: &Value) {
    println!("{}", r["file"].as_str().unwrap_or(""));
    if r.get("vertices").is_some() {
        println!(
            "  vertices {}  faces {} ({} triangles)  edges {} ({} in the polygon mesh)",
            r["vertices"], r["faces"], r["triangles"], r["edges"], r["polygon_edges"]
        );
        println!(
            "  components {}  genus {}  euler characteristic {}",
            r["components"], r["genus"], r["euler_characteristic"]
        );
        let loops = r["boundary_loops"].as_array().cloned().unwrap_or_default();
        if loops.is_empty() {
            println!("  boundary: none (closed)");
        } else {
            println!("  boundary loops: {}", loops.len());
            for (i, l) in loops.iter().enumerate() {
                println!(
                    "    loop {i}: {} edges, length {:.6}, starts at v{}",
                    l["edges"],
                    l["length"].as_f64().unwrap_or(0.0),
                    l["first_vertex"]
                );
            }
        }
        let bb = &r["bounding_box"];
        println!(
            "  bounding box min {} max {} (diagonal {:.6})",
            bb["min"],
            bb["max"],
            bb["diagonal"].as_f64().unwrap_or(0.0)
        );
        let el = &r["edge_length"];
        println!(
            "  edge length min {:.6e} max {:.6e} mean {:.6e}",
            el["min"].as_f64().unwrap_or(0.0),
            el["max"].as_f64().unwrap_or(0.0),
            el["mean"].as_f64().unwrap_or(0.0)
        );
    } else {
        println!(
            "  {} vertices, {} faces as read; the mesh cannot be built",
            r["input_vertices"], r["faces"]
        );
    }
    let problems = r["problems"].as_array().cloned().unwrap_or_default();
    if problems.is_empty() {
        println!("  valid: no problems found");
    } else {
        println!("  {} problem(s):", problems.len());
        for p in problems {
            let line = p["line"]
                .as_u64()
                .map(|l| format!("line {l}: "))
                .unwrap_or_default();
            println!(
                "    [{}] {line}{}",
                p["kind"].as_str().unwrap_or(""),
                p["message"].as_str().unwrap_or("")
            );
        }
    }
}
