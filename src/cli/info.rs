//! `darts info`: what a mesh is and what is wrong with it.

use std::path::Path;

use serde_json::{json, Value};

use darts::io;
use darts::mesh::geometry::{bounding_box, edge_lengths};
use darts::mesh::topology::{boundary_loops, connected_components, euler_characteristic, genus};
use darts::mesh::{diagnose, BuildOptions};

pub fn run(path: &Path, as_json: bool) -> darts::Result<()> {
    let file = io::read_mesh_file(path)?;
    let problems: Vec<Value> = diagnose(&file.positions, &file.faces)
        .into_iter()
        .map(|e| {
            let kind = e.kind();
            match file.locate(path, e) {
                darts::error::FileError::Mesh { line, source, .. } => {
                    json!({"kind": kind, "line": line, "message": source.to_string()})
                }
                other => json!({"kind": kind, "line": null, "message": other.to_string()}),
            }
        })
        .collect();
    let mut report = json!({
        "file": path.display().to_string(),
        "input_vertices": file.positions.len(),
        "faces": file.faces.len(),
        "valid": problems.is_empty(),
        "problems": problems,
    });
    // Statistics come from the mesh with unreferenced vertices and zero-area triangles dropped, when
    // that is the only thing wrong with it.
    if let Ok(built) = file.to_mesh(path, BuildOptions::lenient()) {
        let m = &built.mesh;
        let c = &m.connectivity;
        let lengths = edge_lengths(m);
        let loops: Vec<Value> = boundary_loops(c)
            .iter()
            .map(|l| {
                let len: f64 = (0..l.len())
                    .map(|i| (m.positions[l[i]] - m.positions[l[(i + 1) % l.len()]]).norm())
                    .sum();
                json!({"edges": l.len(), "length": len, "first_vertex": l[0].0})
            })
            .collect();
        let bb = bounding_box(m);
        let ls = lengths.as_slice();
        let (lmin, lmax) = ls
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let obj = report.as_object_mut().expect("report is a JSON object");
        obj.insert("vertices".into(), json!(m.n_vertices()));
        obj.insert("triangles".into(), json!(m.n_faces()));
        obj.insert("edges".into(), json!(m.n_edges()));
        obj.insert(
            "polygon_edges".into(),
            json!(m.n_edges() - (m.n_faces() - file.faces.len().min(m.n_faces()))),
        );
        obj.insert("components".into(), json!(connected_components(c).count));
        obj.insert(
            "euler_characteristic".into(),
            json!(euler_characteristic(c)),
        );
        obj.insert("genus".into(), json!(genus(c)));
        obj.insert("boundary_loops".into(), json!(loops));
        obj.insert(
            "bounding_box".into(),
            json!({"min": [bb.min.x, bb.min.y, bb.min.z], "max": [bb.max.x, bb.max.y, bb.max.z], "diagonal": bb.diagonal()}),
        );
        obj.insert(
            "edge_length".into(),
            json!({"min": lmin, "max": lmax, "mean": ls.iter().sum::<f64>() / ls.len() as f64}),
        );
        obj.insert("dropped".into(), json!(built.dropped.len()));
    }
    if as_json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        print_text(&report);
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
