//! The garment template library: nine templates cut from the body along its 13 feature lines.

mod common;

use std::collections::HashSet;
use std::path::Path;

use common::{load, repo};
use darts::math::Vec3;
use darts::mesh::topology::{boundary_loops, connected_components};
use darts::mesh::VertexId;
use darts::query::SurfaceQuery;
use darts::template::spec::Spec;
use darts::template::{
    build_library, load_body_lines, Category, SpringKind, Template, TemplateError,
};

fn library_dir() -> std::path::PathBuf {
    repo("data/templates")
}

fn load_template(c: Category) -> Template {
    Template::load(&library_dir(), c).unwrap_or_else(|e| panic!("{c}: {e}"))
}

/// The seed's Fig. 4: which feature lines bound each category.
fn expected_lines(c: Category) -> &'static [&'static str] {
    match c {
        Category::LongSleeveDress => &["neck", "wrist_L", "wrist_R", "hem"],
        Category::ShortSleeveDress => &["neck", "short_sleeve_L", "short_sleeve_R", "hem"],
        Category::NoSleeveDress => &["neck", "armhole_L", "armhole_R", "hem"],
        Category::LongSleeveUpper => &["neck", "wrist_L", "wrist_R", "waist"],
        Category::ShortSleeveUpper => &["neck", "short_sleeve_L", "short_sleeve_R", "waist"],
        Category::NoSleeveUpper => &["neck", "armhole_L", "armhole_R", "waist"],
        Category::LongPants => &["waist", "ankle_L", "ankle_R"],
        Category::ShortPants => &["waist", "thigh_L", "thigh_R"],
        Category::Skirt => &["waist", "hem"],
    }
}

#[test]
fn every_template_is_one_manifold_component_bounded_exactly_by_its_lines() {
    for c in Category::ALL {
        let t = load_template(c);
        assert_eq!(connected_components(&t.mesh.connectivity).count, 1, "{c}");
        let loops = boundary_loops(&t.mesh.connectivity);
        assert_eq!(loops.len(), t.lines.len(), "{c}: boundary loops vs lines");
        for line in &t.lines {
            let ids = line
                .vertices
                .as_ref()
                .expect("template lines carry vertex ids");
            assert!(
                loops.iter().any(|l| common::cyclic_eq(l, ids)),
                "{c}: line {} is not a boundary loop in boundary direction",
                line.name
            );
            for (&v, p) in ids.iter().zip(&line.points) {
                assert!(
                    t.mesh.connectivity.is_boundary_vertex(v),
                    "{c}: {v} not on the boundary"
                );
                assert_eq!(t.mesh.position(v), *p, "{c}: line point off its vertex");
            }
        }
    }
}

#[test]
fn line_sets_match_the_seed() {
    for c in Category::ALL {
        let t = load_template(c);
        let got: HashSet<&str> = t.line_names().into_iter().collect();
        let want: HashSet<&str> = expected_lines(c).iter().copied().collect();
        assert_eq!(got, want, "{c}");
    }
}

#[test]
fn the_thirteen_body_lines_are_closed_edge_loops_of_the_body() {
    let lines = load_body_lines(&library_dir()).unwrap();
    let names: Vec<&str> = lines.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "ankle_L",
            "ankle_R",
            "armhole_L",
            "armhole_R",
            "hem",
            "neck",
            "short_sleeve_L",
            "short_sleeve_R",
            "thigh_L",
            "thigh_R",
            "waist",
            "wrist_L",
            "wrist_R"
        ]
    );
    let body = load("data/makehuman/body_apose.obj");
    let proxy_raw =
        darts::io::read_mesh_file(&repo("data/makehuman/helper_skirt_apose.obj")).unwrap();
    for (name, bl) in &lines {
        assert!(!bl.doc.is_empty(), "{name} is documented");
        let ids = bl.line.vertices.as_ref().unwrap();
        assert!(ids.len() >= 12, "{name}: {} points", ids.len());
        assert!(bl.line.closed);
        let unique: HashSet<_> = ids.iter().collect();
        assert_eq!(unique.len(), ids.len(), "{name} visits a vertex twice");
        match bl.surface {
            darts::template::spec::Surface::Body => {
                for k in 0..ids.len() {
                    let (a, b) = (ids[k], ids[(k + 1) % ids.len()]);
                    assert!(
                        body.connectivity.one_ring(a).any(|w| w == b),
                        "{name}: {a}-{b} is not a body edge"
                    );
                    assert_eq!(body.position(a), bl.line.points[k]);
                }
            }
            darts::template::spec::Surface::SkirtProxy => {
                // On the subdivided proxy: every point lies on the proxy's surface (its quads'
                // bilinear patches are planar enough that the closest-point distance is tiny).
                let proxy = darts::mesh::TriMesh::from_triangles(
                    proxy_raw.positions.clone(),
                    &triangulate(&proxy_raw.faces),
                )
                .unwrap();
                let q = SurfaceQuery::new(&proxy).unwrap();
                for p in &bl.line.points {
                    assert!(
                        q.closest_point(*p).unwrap().distance < 0.05,
                        "{name} off the proxy"
                    );
                }
            }
        }
    }
    // Left and right lines mirror each other (the body is symmetric in x).
    for (l, r) in [
        ("wrist_L", "wrist_R"),
        ("ankle_L", "ankle_R"),
        ("thigh_L", "thigh_R"),
    ] {
        let (a, b) = (&lines[l].line, &lines[r].line);
        assert!((a.arc_length() - b.arc_length()).abs() < 1e-9, "{l}/{r}");
        assert!((a.centroid().x + b.centroid().x).abs() < 1e-9, "{l}/{r}");
    }
}

fn triangulate(faces: &darts::mesh::Polygons) -> Vec<[u32; 3]> {
    faces
        .iter()
        .flat_map(|f| (1..f.len() - 1).map(move |k| [f[0], f[k], f[k + 1]]))
        .collect()
}

#[test]
fn templates_sit_just_outside_the_body_and_map_back_to_it() {
    let body = load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    for c in Category::ALL {
        let t = load_template(c);
        assert_eq!(t.body_map.len(), t.mesh.n_vertices());
        let mut inside = 0usize;
        let mut max_gap = 0.0f64;
        for (i, sp) in t.body_map.iter().enumerate() {
            let p = t.mesh.position(VertexId(i as u32));
            let on_body = sp.position(&body);
            max_gap = max_gap.max((p - on_body).norm());
            let s = query.signed_distance(p).unwrap();
            if s.signed_distance < 0.0 {
                inside += 1;
            }
        }
        // The skirt hangs up to a few decimetres away from the legs; body-cut vertices are offset
        // by the spec's 0.05 dm.
        assert!(
            max_gap < 3.5,
            "{c}: a vertex is {max_gap} dm from its body point"
        );
        let frac = inside as f64 / t.mesh.n_vertices() as f64;
        assert!(frac < 0.01, "{c}: {inside} vertices inside the body");
    }
}

#[test]
fn seams_are_edge_paths_and_springs_have_their_rest_lengths() {
    for c in Category::ALL {
        let t = load_template(c);
        assert!(!t.seams.is_empty(), "{c} has seams");
        for s in &t.seams {
            let v = &s.vertices;
            let pairs = v.len() - usize::from(!s.closed);
            for k in 0..pairs {
                let (a, b) = (v[k], v[(k + 1) % v.len()]);
                assert!(
                    t.mesh.connectivity.one_ring(a).any(|w| w == b),
                    "{c}: seam {} jumps {a}->{b}",
                    s.name
                );
            }
        }
        let kinds: HashSet<_> = t.springs.iter().map(|s| s.kind).collect();
        assert!(kinds.contains(&SpringKind::AlongSeam) && kinds.contains(&SpringKind::AlongLine));
        for s in &t.springs {
            let d = (t.mesh.position(s.a) - t.mesh.position(s.b)).norm();
            assert!((d - s.rest_length).abs() < 1e-12, "{c}: spring {s:?}");
        }
    }
    let pants = load_template(Category::LongPants);
    let names: Vec<&str> = pants.seams.iter().map(|s| s.name.as_str()).collect();
    for want in ["inseam_L", "inseam_R", "outseam_L", "outseam_R"] {
        assert!(names.contains(&want), "long pants lack {want}");
    }
}

#[test]
fn rebuilding_the_library_is_byte_identical() {
    let spec = Spec::from_file(&repo("data/templates/spec.json")).unwrap();
    let lib = build_library(&spec).unwrap();
    let dir = tempfile::tempdir().unwrap();
    lib.save(dir.path()).unwrap();
    let mut compared = 0;
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let p = entry.unwrap().path();
        let name = p.file_name().unwrap();
        let stored = std::fs::read(library_dir().join(name)).unwrap();
        assert!(
            stored == std::fs::read(&p).unwrap(),
            "{name:?} differs from data/templates"
        );
        compared += 1;
    }
    assert_eq!(compared, 2 * 9 + 1);
}

#[test]
fn template_line_lengths_are_plausible_garment_sizes() {
    // Decimetres: a neckline is 3-5 dm around, a waist 6-10, a knee-level skirt hem 9-16.
    let t = load_template(Category::LongSleeveDress);
    let len = |t: &Template, n: &str| t.line(n).unwrap().arc_length();
    assert!((3.0..5.0).contains(&len(&t, "neck")));
    assert!((9.0..16.0).contains(&len(&t, "hem")));
    let p = load_template(Category::LongPants);
    assert!((6.0..10.0).contains(&len(&p, "waist")));
    assert!(len(&p, "ankle_L") < len(&load_template(Category::ShortPants), "thigh_L"));
}

// ---- errors ----

#[test]
fn unknown_category_names_the_known_ones() {
    let e = "kilt".parse::<Category>().unwrap_err();
    assert!(matches!(e, TemplateError::UnknownCategory { .. }));
    assert!(e.to_string().contains("long-sleeve-dress"));
    assert_eq!("skirt".parse::<Category>().unwrap(), Category::Skirt);
}

fn edited_spec(
    edit: impl FnOnce(&mut serde_json::Value),
) -> Result<darts::template::Library, TemplateError> {
    let path = repo("data/templates/spec.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut v);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("spec.json");
    // Resolve the data paths against the real spec folder.
    for key in ["body", "parts", "skirt_proxy"] {
        let rel = v[key].as_str().unwrap().to_string();
        v[key] = serde_json::Value::String(library_dir().join(rel).display().to_string());
    }
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    build_library(&Spec::from_file(&p)?)
}

#[test]
fn a_spec_naming_an_undefined_joint_is_refused() {
    let e = edited_spec(|v| v["lines"][0]["from"] = "elbow_X".into()).unwrap_err();
    assert!(
        matches!(e, TemplateError::Undefined { kind: "joint", .. }),
        "{e}"
    );
}

#[test]
fn a_line_placed_where_no_loop_runs_is_refused() {
    // An axis along the arm placed far beyond the hand: no ring of the body surrounds it.
    let e = edited_spec(|v| v["lines"][1]["at"] = 3.0.into()).unwrap_err();
    assert!(matches!(e, TemplateError::NoLoop { .. }), "{e}");
}

#[test]
fn cuts_that_do_not_enclose_the_region_are_refused() {
    // A long-sleeve upper without its waist cut leaks down the legs onto the whole body.
    let e = edited_spec(|v| {
        let t = v["templates"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|t| t["category"] == "long-sleeve-upper")
            .unwrap();
        t["body_cuts"] = serde_json::json!(["neck", "wrist_L", "wrist_R"]);
    })
    .unwrap_err();
    assert!(matches!(e, TemplateError::BadRegion { .. }), "{e}");
}

#[test]
fn a_spec_with_an_unknown_field_or_bad_offset_is_refused() {
    let e = edited_spec(|v| v["offset"] = (-1.0).into()).unwrap_err();
    assert!(matches!(e, TemplateError::Invalid(_)), "{e}");
    let e = edited_spec(|v| v["colour"] = "red".into()).unwrap_err();
    assert!(matches!(e, TemplateError::File(_)), "{e}");
}

#[test]
fn an_edited_template_file_is_caught_on_load() {
    let dir = tempfile::tempdir().unwrap();
    let t = load_template(Category::Skirt);
    t.save(dir.path()).unwrap();
    let (_, json) = Template::paths(dir.path(), Category::Skirt);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // Move one hem point off its vertex.
    v["lines"][1]["points"][0][0] = (v["lines"][1]["points"][0][0].as_f64().unwrap() + 0.1).into();
    std::fs::write(&json, serde_json::to_string(&v).unwrap()).unwrap();
    let e = Template::load(dir.path(), Category::Skirt).unwrap_err();
    assert!(matches!(e, TemplateError::Inconsistent { .. }), "{e}");
    // A template stored under the wrong category name.
    t.save(dir.path()).unwrap();
    std::fs::copy(json, dir.path().join("long-pants.json")).unwrap();
    std::fs::copy(
        Template::paths(dir.path(), Category::Skirt).0,
        dir.path().join("long-pants.obj"),
    )
    .unwrap();
    let e = Template::load(dir.path(), Category::LongPants).unwrap_err();
    assert!(e.to_string().contains("skirt"), "{e}");
    // A missing library folder names the file.
    let e = Template::load(Path::new("/nonexistent"), Category::Skirt).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/skirt.obj"), "{e}");
}

#[test]
fn moving_a_template_keeps_lines_on_their_vertices() {
    let t = load_template(Category::ShortPants);
    let shifted: Vec<Vec3> = t
        .mesh
        .positions
        .as_slice()
        .iter()
        .map(|p| p + Vec3::new(0.0, 1.0, 0.0))
        .collect();
    let moved = t.with_positions(shifted).unwrap();
    moved.validate().unwrap();
    let a = t.line("waist").unwrap().centroid();
    let b = moved.line("waist").unwrap().centroid();
    assert!((b - a - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
}
