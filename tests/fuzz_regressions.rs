//! Every hostile input found so far that a reader owns, kept as a file in `tests/fuzz_regressions/`
//! (and the hostile options, at the end of this file):
//! each must give its named error (file, real line, what is wrong), never a panic, an abort or a
//! huge allocation.

use std::path::{Path, PathBuf};

use darts::anim::Bvh;
use darts::io::FileError;
use darts::io::{self, mtx};
use darts::mesh::BuildOptions;

fn repro(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(name)
}

/// Reads `name` as a mesh; the error must be a parse error on `line` whose message has `want`.
fn mesh_parse_error(name: &str, line: usize, want: &str) -> String {
    let e = match io::read_mesh(&repro(name), BuildOptions::default()) {
        Ok(b) => panic!("{name}: read {} faces, expected an error", b.mesh.n_faces()),
        Err(e) => e,
    };
    let msg = e.to_string();
    match &e {
        FileError::Parse { line: l, .. } => assert_eq!(*l, line, "{msg}"),
        other => panic!("{name}: expected a parse error, got {other:?}"),
    }
    assert!(msg.contains(want), "{name}: {want:?} not in {msg:?}");
    assert!(
        msg.contains(name),
        "{name}: the file is not named in {msg:?}"
    );
    msg
}

#[test]
fn ply_list_counts_beyond_the_file_are_refused() {
    for name in [
        "ply_list_count_1e20.ply",
        "ply_list_count_2pow64.ply",
        "ply_list_count_2pow32.ply",
    ] {
        mesh_parse_error(name, 13, "but the file holds at most 3 more values");
    }
    let m = mesh_parse_error(
        "ply_binary_list_count_ffffffff.ply",
        9,
        "declares 4294967295 items, but the file holds at most 1 more values",
    );
    assert!(m.contains("face 0"), "{m}");
}

#[test]
fn ply_element_counts_beyond_the_file_are_refused() {
    let m = mesh_parse_error(
        "ply_vertex_count_huge.ply",
        3,
        "the body ends before element 'vertex'",
    );
    assert!(m.contains("18446744073709551615 items"), "{m}");
    mesh_parse_error(
        "ply_binary_face_count_huge.ply",
        7,
        "the body ends before element 'face'",
    );
}

#[test]
fn ply_header_counts_must_match_the_body() {
    // One face fewer than the file holds: the last face is extra data, not silently dropped.
    let m = mesh_parse_error(
        "ply_one_face_fewer.ply",
        15,
        "extra data '3' after the last element",
    );
    assert!(m.contains("vertex 4, face 1"), "{m}");
    // One vertex more: the first face line is read as a vertex and has a value too many.
    let m = mesh_parse_error(
        "ply_one_vertex_more.ply",
        14,
        "vertex 4 of 5 is followed by more values",
    );
    assert!(!m.contains("corners"), "{m}");
    // One vertex fewer: the last vertex line is read as a face of length 0 followed by values.
    mesh_parse_error(
        "ply_one_vertex_fewer.ply",
        13,
        "face 0 of 2 is followed by more values",
    );
    // Truncated: the error names the last line, never line 0.
    let m = mesh_parse_error("ply_truncated.ply", 14, "the file ends in face 1 of 2");
    assert!(!m.contains(":0:"), "{m}");
}

#[test]
fn off_counts_must_match_the_body() {
    mesh_parse_error(
        "off_vertex_count_huge.off",
        3,
        "file ends after 1 of 18446744073709551615 vertices",
    );
    mesh_parse_error(
        "off_one_face_fewer.off",
        8,
        "extra data '3 0 2 3' after the 1 faces",
    );
    mesh_parse_error(
        "off_face_corner_count_huge.off",
        6,
        "face announces 18446744073709551615 corners but has 3",
    );
}

fn mtx_error(name: &str, line: usize, want: &str) {
    let e = mtx::read_matrix_market(&repro(name)).expect_err(name);
    let msg = e.to_string();
    match &e {
        FileError::Parse { line: l, .. } => assert_eq!(*l, line, "{msg}"),
        other => panic!("{name}: expected a parse error, got {other:?}"),
    }
    assert!(msg.contains(want), "{name}: {want:?} not in {msg:?}");
}

#[test]
fn matrix_market_sizes_are_bounded_by_the_file() {
    mtx_error(
        "mtx_nnz_huge.mtx",
        2,
        "declares 18446744073709551615 entries, but only 1 lines follow",
    );
    mtx_error("mtx_columns_huge.mtx", 2, "too large to allocate");
    mtx_error("mtx_non_finite.mtx", 3, "finite number");
    // Found by the fuzzer: a symmetric matrix that is not square mirrored entries out of range.
    mtx_error("mtx_symmetric_not_square.mtx", 2, "must be square");
}

fn bvh_error(text: &str) -> darts::anim::BvhError {
    Bvh::parse(text, Path::new("x.bvh")).expect_err("a BVH error")
}

#[test]
fn bvh_frames_beyond_the_file_are_refused() {
    for (name, declared) in [
        ("bvh_frames_2pow32.bvh", 4_294_967_296usize),
        ("bvh_frames_1e9.bvh", 1_000_000_000),
    ] {
        let text = std::fs::read_to_string(repro(name)).unwrap();
        let e = bvh_error(&text);
        assert_eq!(e.line, 12, "{e}");
        assert!(
            matches!(
                e.kind,
                darts::anim::BvhErrorKind::WrongFrameCount { declared: d, found: 1 } if d == declared
            ),
            "{e}"
        );
    }
}

/// A chain of `depth` nested joints, with or without a motion section.
fn nested_bvh(depth: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
    for k in 1..depth {
        s.push_str(&format!(
            "JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n"
        ));
    }
    s.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    for _ in 0..depth {
        s.push_str("}\n");
    }
    s.push_str("MOTION\nFrames: 1\nFrame Time: 0.04\n");
    s.push_str(&vec!["0"; depth].join(" "));
    s.push('\n');
    s
}

#[test]
fn bvh_deep_nesting_parses_without_recursion() {
    for depth in [20_000, 200_000] {
        let b = Bvh::parse(&nested_bvh(depth), Path::new("deep.bvh")).unwrap();
        assert_eq!(b.joints.len(), depth);
        assert_eq!(b.joints[depth - 1].parent, Some(depth - 2));
        assert_eq!(b.n_frames(), 1);
        // Unbalanced: one closing brace missing is still a clean error.
        let text = nested_bvh(depth).replacen("}\nMOTION", "MOTION", 1);
        let e = bvh_error(&text);
        assert!(
            matches!(e.kind, darts::anim::BvhErrorKind::UnbalancedBraces),
            "{e}"
        );
    }
}

/// The kind of the mesh error that reading `name` gives.
fn mesh_error_kind(name: &str) -> &'static str {
    match io::read_mesh(&repro(name), BuildOptions::default()) {
        Err(FileError::Mesh { source, line, .. }) => {
            assert!(line.is_some(), "{name}: no line in {source}");
            source.kind()
        }
        Err(other) => panic!("{name}: expected a mesh error, got {other}"),
        Ok(_) => "valid",
    }
}

#[test]
fn huge_and_tiny_coordinates_are_exact_or_named() {
    use darts::mesh::{cotan_laplacian, vertex_masses, MassKind};
    // 1e78: squares overflow in the plain formulas, but the area (1e156) is representable, so
    // the mesh is valid and its Laplacian and masses are finite and scale as they must.
    assert_eq!(mesh_error_kind("tet_1e78.obj"), "valid");
    let big = io::read_trimesh(&repro("tet_1e78.obj")).unwrap();
    let mut unit = big.clone();
    for p in unit.positions.as_mut_slice() {
        *p /= 1e78;
    }
    for kind in [MassKind::Voronoi, MassKind::Barycentric] {
        let (m_big, m_unit) = (vertex_masses(&big, kind), vertex_masses(&unit, kind));
        for (a, b) in m_big.as_slice().iter().zip(m_unit.as_slice()) {
            assert!(a.is_finite() && *a > 0.0, "{a}");
            assert!((a / 1e156 - b).abs() <= 1e-12 * b, "{a} vs {b}");
        }
    }
    let (l_big, l_unit) = (cotan_laplacian(&big), cotan_laplacian(&unit));
    for ((_, _, a), (_, _, b)) in
        darts::linalg::triplets(&l_big).zip(darts::linalg::triplets(&l_unit))
    {
        assert!(
            a.is_finite() && (a - b).abs() <= 1e-12 * b.abs().max(1.0),
            "{a} vs {b}"
        );
    }
    let areas = darts::mesh::geometry::face_areas(&big);
    assert!(areas.as_slice().iter().all(|a| a.is_finite() && *a > 1e155));
    // 1e150 and 1e160: the area leaves f64's safe range: named as overflow, not "zero area".
    assert_eq!(mesh_error_kind("tet_1e150.obj"), "geometry_overflow");
    assert_eq!(mesh_error_kind("tet_1e160.obj"), "geometry_overflow");
    // 1e-160: the area underflows.
    assert_eq!(mesh_error_kind("tet_1e-160.obj"), "geometry_underflow");
}

#[test]
fn the_next_write_removes_temporaries_of_dead_processes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.obj");
    // A process that has exited: its pid names no live process (until reused, which a fresh pid
    // right after exit makes very unlikely).
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = dir.path().join(format!(".out.obj.tmp-{dead}-0"));
    let live = dir.path().join(".out.obj.tmp-1-3"); // pid 1 is alive
    let other = dir.path().join(format!(".other.obj.tmp-{dead}-0")); // another target
    for p in [&stale, &live, &other] {
        std::fs::write(p, b"partial").unwrap();
    }
    let tris = [[0u32, 1, 2]];
    let pts = [
        darts::math::Vec3::zeros(),
        darts::math::Vec3::x(),
        darts::math::Vec3::y(),
    ];
    darts::io::obj::write_obj(&out, &pts, &tris).unwrap();
    assert!(out.exists());
    assert!(!stale.exists(), "the dead process's temporary file is left");
    assert!(
        live.exists() && other.exists(),
        "a live process's or another target's file was removed"
    );
}

/// An Anderson window or L-BFGS memory of 99,999,999,999 used to allocate terabytes: ARAP and the
/// fit refuse any history outside `1..=Acceleration::MAX_HISTORY` before allocating.
#[test]
fn huge_acceleration_histories_are_refused() {
    use darts::arap::{rest_positions, Acceleration, Arap, ArapEnergy, ArapError, SolveOptions};
    use darts::fit::{FitError, FitOptions, Solver};
    use darts::math::Vec3;
    use darts::mesh::{TriMesh, VertexId};
    let p = vec![
        Vec3::new(0., 0., 0.),
        Vec3::new(1., 0., 0.),
        Vec3::new(1., 1., 0.),
        Vec3::new(0., 1., 0.),
    ];
    let mesh = TriMesh::from_triangles(p.clone(), &[[0, 1, 2], [0, 2, 3]]).expect("a valid square");
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &[VertexId(0)])
        .expect("one handle anchors the square");
    let huge = 99_999_999_999;
    for acceleration in [
        Acceleration::Anderson { window: huge },
        Acceleration::Lbfgs { memory: huge },
        Acceleration::Anderson { window: 0 },
        Acceleration::Lbfgs {
            memory: Acceleration::MAX_HISTORY + 1,
        },
    ] {
        let options = SolveOptions {
            acceleration,
            ..SolveOptions::default()
        };
        let mut x = rest_positions(&mesh);
        match arap.solve(&[p[0]], &mut x, &options) {
            Err(ArapError::InvalidOption(m)) => {
                assert!(m.contains("out of range: use 1 to 64"), "{m}")
            }
            other => panic!("{acceleration:?}: expected InvalidOption, got {other:?}"),
        }
    }
    // The largest history accepted still runs.
    let options = SolveOptions {
        acceleration: Acceleration::Anderson {
            window: Acceleration::MAX_HISTORY,
        },
        ..SolveOptions::default()
    };
    let mut x = rest_positions(&mesh);
    assert!(arap.solve(&[p[0]], &mut x, &options).is_ok());

    let library = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/templates");
    let skirt = darts::template::Template::load(&library, darts::template::Category::Skirt)
        .expect("bundled template");
    for solver in [
        Solver::Lbfgs { memory: huge },
        Solver::LocalGlobal {
            acceleration: Acceleration::Anderson { window: huge },
        },
    ] {
        let options = FitOptions {
            solver,
            ..FitOptions::default()
        };
        let inputs = darts::fit::FitInputs {
            targets: &skirt.lines,
            prior: None,
            scan: None,
            silhouette: None,
            progress: None,
            interrupt: None,
            initial: None,
        };
        match darts::fit::fit(&skirt, inputs, &options) {
            Err(FitError::BadOption { name, value, .. }) => {
                assert!(
                    name.ends_with("window") || name.ends_with("memory"),
                    "{name}"
                );
                assert_eq!(value, huge as f64);
            }
            Err(e) => panic!("{solver:?}: expected BadOption, got {e}"),
            Ok(_) => panic!("{solver:?}: expected BadOption, the fit ran"),
        }
    }
}

/// Rest positions of a 4-vertex mesh for the handle files.
fn four_points() -> Vec<darts::math::Vec3> {
    (0..4)
        .map(|k| darts::math::Vec3::new(k as f64, 1.0, 2.0))
        .collect()
}

/// Reads the handle file `name` for [`four_points`]; the error must be a parse error naming the
/// file (the `.def` for `def_*` pairs) on `line`, with `want` in its message.
fn handles_error(name: &str, line: usize, want: &str) {
    let e = io::read_handles(&repro(name), &four_points()).expect_err(name);
    let msg = e.to_string();
    match &e {
        FileError::Parse { line: l, path, .. } => {
            assert_eq!(*l, line, "{msg}");
            let named = if name.starts_with("def_") && !want.contains("handle vertex") {
                Path::new(name).with_extension("def")
            } else {
                PathBuf::from(name)
            };
            assert!(path.ends_with(&named), "{name}: {msg}");
        }
        other => panic!("{name}: expected a parse error, got {other:?}"),
    }
    assert!(msg.contains(want), "{name}: {want:?} not in {msg:?}");
    assert!(!msg.contains(":0:"), "{msg}");
}

#[test]
fn handle_files_name_file_line_and_element() {
    handles_error(
        "handles_repeated.txt",
        5,
        "handle 2: vertex 2 is repeated (its first handle is on line 3)",
    );
    handles_error(
        "handles_nan.txt",
        3,
        "handle 1: y coordinate 'nan' of vertex 1 is not finite",
    );
    handles_error(
        "handles_bad_number.txt",
        3,
        "handle 1: y coordinate '1.0.0' is not a number",
    );
    handles_error(
        "sel_too_few.sel",
        4,
        "the file ends after 3 statuses for 4 vertices",
    );
    handles_error(
        "sel_too_many.sel",
        6,
        "status 5 '1' is one too many: the mesh has 4 vertices",
    );
    handles_error(
        "def_short.sel",
        4,
        "the file ends after 15 of the 16 numbers of a 4x4 matrix",
    );
    handles_error(
        "def_not_finite.sel",
        2,
        "matrix element (1, 2): 'inf' is not finite",
    );
    handles_error(
        "def_bad_number.sel",
        3,
        "matrix element (2, 3): 'x0' is not a number",
    );
    handles_error(
        "def_extra.sel",
        5,
        "extra value '1' after the 16 numbers of a 4x4 matrix",
    );
    handles_error("def_w_zero.sel", 4, "handle vertex 2: the transform of");
}

/// Found by construction: sizes of 4096 read off tensors of zero elements made the loader
/// allocate a network of hundreds of gigabytes; the largest tensors must be in the file in full.
#[cfg(feature = "nets")]
#[test]
fn scale_checkpoint_sizes_are_bounded_by_the_file() {
    use darts::nets::scale::ScaleNet;
    use darts::nets::NetsError;
    let name = "scale_sizes_4096_empty_tensors.safetensors";
    match ScaleNet::load(&repro(name), None) {
        Err(e @ NetsError::KeyShape { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains(name)
                    && msg.contains(
                        "tensor `unet.conv1.conv.weight` has shape [4096, 0], the network \
                         expects [4096, 3, 4, 4]"
                    ),
                "{msg}"
            );
        }
        Err(e) => panic!("expected a shape error, got {e}"),
        Ok(_) => panic!("{name} loaded"),
    }
}

/// PyTorch checkpoints that made the pickle reader allocate 1.6 GB for a string of 610 bytes
/// (found by the fuzz campaign), build an object DAG of 2^40 paths, or read a tensor beyond its
/// storage: each is refused with the file and what is wrong, before any large allocation.
#[cfg(feature = "nets")]
#[test]
fn pytorch_checkpoints_are_read_with_bounded_resources() {
    use darts::nets::shared::read_state_dict;
    use darts::nets::NetsError;
    for (name, want) in [
        (
            "pt_string_length_1694498821.pt",
            "opcode 0x58 at byte 6: 1694498821 bytes wanted, 610 remain",
        ),
        ("pt_doubling_memo.pt", "no dict under `model_state`"),
        (
            "pt_tensor_beyond_storage.pt",
            "tensor `unet.conv1.weight`: elements 0..3000000000 of a storage of 54 (216 bytes)",
        ),
    ] {
        match read_state_dict(&repro(name), Some("model_state")) {
            Err(e @ NetsError::BadFile { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains(name) && msg.contains(want), "{name}: {msg}");
            }
            Err(e) => panic!("{name}: expected a bad-file error, got {e}"),
            Ok(t) => panic!("{name}: read {} tensors", t.len()),
        }
    }
}

/// PyTorch checkpoints made by `make_hostile_pt.py` that multiplied their size in memory or
/// their pickle's length in work: 400 entries naming one memoised tensor share it (one tensor,
/// not 400 copies); 400 overlapping views of one storage and 300 zip entries aliasing one stored
/// entry are refused once what they would make exceeds the file's size; a memoised tuple reduced
/// 20,000 times costs a reduce each, not a copy of the tuple each.
#[cfg(feature = "nets")]
#[test]
fn pytorch_checkpoints_cost_what_their_size_allows() {
    use darts::nets::shared::read_state_dict;
    use darts::nets::NetsError;
    let shared = read_state_dict(&repro("pt_memo_shared_400.pt"), None).unwrap();
    assert_eq!(shared.len(), 400);
    let first = shared[0].1.id();
    assert!(
        shared.iter().all(|(_, t)| t.id() == first),
        "the 400 entries do not share their one tensor"
    );
    for (name, want) in [
        ("pt_overlapping_views_400.pt", "the tensors add up to"),
        ("pt_aliased_entries_300.pt", "the storages read add up to"),
    ] {
        match read_state_dict(&repro(name), None) {
            Err(e @ NetsError::BadFile { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains(name) && msg.contains(want), "{name}: {msg}");
            }
            Err(e) => panic!("{name}: expected a bad-file error, got {e}"),
            Ok(t) => panic!("{name}: read {} tensors", t.len()),
        }
    }
    let reduced = read_state_dict(&repro("pt_reduce_memoised_tuple.pt"), None).unwrap();
    assert!(reduced.is_empty());
}

/// An official SCALE checkpoint or its latent file cut short (the first 200,000 of 475,986 bytes
/// of `tests/fixtures/scale/official.pt`, the first 1,500 of 2,721 of `official_latent.pt`), given
/// to `darts scale infer --weights .. --latent ..`: refused naming the cut file, nothing written.
#[cfg(feature = "nets")]
#[test]
fn a_truncated_official_checkpoint_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/scale");
    let (pt, latent) = (
        fixtures.join("official.pt"),
        fixtures.join("official_latent.pt"),
    );
    let (cut_pt, cut_latent) = (
        repro("pt_official_truncated.pt"),
        repro("pt_latent_truncated.pt"),
    );
    for (weights, code, named) in [
        (&cut_pt, &latent, "pt_official_truncated.pt"),
        (&pt, &cut_latent, "pt_latent_truncated.pt"),
    ] {
        refused(
            dir.path(),
            &[
                "scale",
                "infer",
                "--weights",
                weights.to_str().unwrap(),
                "--latent",
                code.to_str().unwrap(),
                "-o",
                "p.ply",
            ],
            &[named, "not a PyTorch checkpoint"],
        );
        assert!(!dir.path().join("p.ply").exists());
    }
}

/// A target line with one point at 1e308 used to fit with "line error 0.00 mm": a point beyond
/// 100 template diagonals is refused, naming the file, the line and the point.
#[test]
fn a_target_point_far_beyond_the_template_is_refused() {
    use darts::fit::{fit_files, FitFiles, FitOptions};
    let name = "target_lines_1e308.json";
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().unwrap();
    let files = FitFiles {
        prior: None,
        ..FitFiles::new(
            darts::template::Category::Skirt,
            root.join("data/templates"),
            repro(name),
            root.join("data/makehuman/body_apose.obj"),
            out.path().join("fit"),
        )
    };
    match fit_files(&files, &FitOptions::default(), None) {
        Err(darts::Error::Fit(
            ref e @ darts::fit::FitError::InFile {
                source: ref outlier,
                ..
            },
        )) if matches!(**outlier, darts::fit::FitError::TargetOutlier { .. }) => {
            let msg = e.to_string();
            assert!(msg.starts_with(&repro(name).display().to_string()), "{msg}");
            assert!(
                msg.contains("target line \"hem\" point 3 at (1e308, 0e0, 0e0)")
                    && msg.contains("beyond 100 times its bounding-box diagonal"),
                "{msg}"
            );
        }
        Err(e) => panic!("expected an outlier error, got {e}"),
        Ok(_) => panic!("the fit absorbed the outlier"),
    }
    assert!(
        !out.path().join("fit").exists(),
        "the failed fit wrote output"
    );
    // The same lines without the outlier pass the check.
    let text = std::fs::read_to_string(repro(name)).unwrap();
    let lines: Vec<darts::lines::FeatureLine> =
        serde_json::from_str::<darts::fit::files::TargetLines>(&text)
            .unwrap()
            .lines;
    let mut clean = lines.clone();
    clean[1].points.remove(3);
    let template = darts::template::Template::load(
        &root.join("data/templates"),
        darts::template::Category::Skirt,
    )
    .unwrap();
    let bounds = darts::mesh::geometry::bounding_box(&template.mesh);
    assert!(darts::fit::files::check_target_scale(&repro(name), &clean, &bounds).is_ok());
    assert!(darts::fit::files::check_target_scale(&repro(name), &lines, &bounds).is_err());
}

#[test]
fn point_cache_counts_are_bounded_by_the_file() {
    // 2^31 - 1 samples of no points: the length check alone cannot bound them (found by the
    // fuzzer: it allocated 27 GB); 2^30 samples of 2^30 points in a 32-byte file.
    for (name, want) in [
        ("pc2_samples_of_no_points.pc2", "samples of no points"),
        (
            "pc2_counts_beyond_the_file.pc2",
            "which is not the file's 32 bytes",
        ),
    ] {
        match darts::io::pc2::read_pc2(&repro(name)) {
            Err(FileError::Parse { message, .. }) => {
                assert!(message.contains(want), "{name}: {message}")
            }
            other => panic!("{name}: expected a parse error, got {other:?}"),
        }
    }
}

/// Target lines in millimetres (the bundled lines times 100, `make_target_lines_mm.py`) used to fit
/// with exit 0, "converged" and line error 0.00 mm into a giant funnel: they are refused as
/// millimetres, with both bounding boxes, and nothing is written.
#[test]
fn target_lines_in_millimetres_are_refused_as_millimetres() {
    use darts::fit::{fit_files, FitError, FitFiles, FitOptions};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().unwrap();
    let files = FitFiles::new(
        darts::template::Category::LongSleeveDress,
        root.join("data/templates"),
        repro("target_lines_mm.json"),
        root.join("data/makehuman/body_apose.obj"),
        out.path().join("fit"),
    );
    match fit_files(&files, &FitOptions::default(), None) {
        Err(darts::Error::Fit(
            ref e @ FitError::InFile {
                source: ref units, ..
            },
        )) if matches!(**units, FitError::TargetUnits { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("target_lines_mm.json: "), "{msg}");
            assert!(
                msg.contains("millimetres (the template is in decimetres)?"),
                "{msg}"
            );
            assert!(msg.contains("bounding box is ["), "{msg}");
        }
        Err(e) => panic!("expected a units error, got {e}"),
        Ok(_) => panic!("the fit took lines in millimetres"),
    }
    assert!(
        !out.path().join("fit").exists(),
        "the failed fit wrote output"
    );
}

/// Runs the `darts` binary with `args` in `dir`; returns its exit code and stderr.
fn darts_in(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts that `darts args` failed with exit code 1 or 2 (an error, not a panic or an abort)
/// and that its stderr holds every one of `want`.
fn refused(dir: &Path, args: &[&str], want: &[&str]) -> String {
    let (code, err) = darts_in(dir, args);
    assert!(
        matches!(code, Some(1) | Some(2)),
        "{args:?}: exit {code:?}, expected a refusal: {err}"
    );
    for w in want {
        assert!(err.contains(w), "{args:?}: {w:?} not in {err:?}");
    }
    err
}

/// An output naming one of the command's inputs used to overwrite it (`scale eval --json` the
/// model, `scale train --losses` its own model file, `regress train --log` the weights): every
/// command now refuses it before any work, naming both options, and the input is left as it was.
#[cfg(feature = "nets")]
#[test]
fn outputs_that_overwrite_inputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(
        root.join("data/scale/skirt.safetensors"),
        d.join("w.safetensors"),
    )
    .unwrap();
    let before = std::fs::read(d.join("w.safetensors")).unwrap();
    // The other inputs exist (input paths are checked while the command line is read); the
    // refusal comes before any of them is read.
    std::fs::write(d.join("d.safetensors"), b"").unwrap();
    std::fs::write(d.join("c.json"), b"{}").unwrap();
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &[
                "scale",
                "eval",
                "--data",
                "d.safetensors",
                "--weights",
                "w.safetensors",
                "--json",
                "w.safetensors",
            ],
            &["w.safetensors", "--weights", "--json"],
        ),
        // Through `./`: the same file after canonicalization.
        (
            &[
                "scale",
                "eval",
                "--data",
                "d.safetensors",
                "--weights",
                "w.safetensors",
                "--json",
                "./w.safetensors",
            ],
            &["--weights", "--json"],
        ),
        (
            &[
                "scale",
                "train",
                "--data",
                "d.safetensors",
                "-o",
                "w.safetensors",
                "--losses",
                "w.safetensors",
            ],
            &["-o/--output", "--losses"],
        ),
        (
            &[
                "regress",
                "train",
                "--data",
                ".",
                "--weights",
                "w.safetensors",
                "--log",
                "w.safetensors",
            ],
            &["--weights", "--log"],
        ),
        (
            &[
                "regress",
                "predict",
                "--image",
                "w.safetensors",
                "--camera",
                "c.json",
                "-o",
                "w.safetensors",
            ],
            &["--image", "-o/--output"],
        ),
        (
            &[
                "scale",
                "infer",
                "--weights",
                "w.safetensors",
                "-o",
                "w.safetensors",
            ],
            &["--weights", "-o/--output"],
        ),
    ];
    for (args, want) in cases {
        refused(d, args, want);
        assert_eq!(
            std::fs::read(d.join("w.safetensors")).unwrap(),
            before,
            "{args:?}"
        );
    }
    // An input named through `..` and an output named plainly that are one file.
    std::fs::create_dir(d.join("sub")).unwrap();
    std::fs::write(d.join("sub/lines.json"), "[]").unwrap();
    std::fs::write(d.join("sub/a.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    refused(
        &d.join("sub"),
        &["convert", "../sub/a.obj", "a.obj"],
        &["INPUT", "OUTPUT"],
    );
}

/// `regress data -o DIR` replaced any folder holding a file named `manifest.json` (and every
/// other file in it): now only a folder whose manifest has darts' dataset format.
#[cfg(feature = "nets")]
#[test]
fn a_folder_with_a_foreign_manifest_is_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("manifest.json"), r#"{"format": "something else"}"#).unwrap();
    std::fs::write(out.join("thesis.tex"), "keep me").unwrap();
    let o = out.to_str().unwrap();
    refused(
        dir.path(),
        &["regress", "data", "-o", o, "--count", "2", "--size", "64"],
        &[o, "not a folder this command may replace"],
    );
    assert_eq!(
        std::fs::read_to_string(out.join("thesis.tex")).unwrap(),
        "keep me"
    );
    assert!(!darts::nets::regress::dataset::is_dataset_folder(&out));
    std::fs::write(
        out.join("manifest.json"),
        format!(
            r#"{{"format": "{}"}}"#,
            darts::nets::regress::dataset::DATASET_FORMAT
        ),
    )
    .unwrap();
    assert!(darts::nets::regress::dataset::is_dataset_folder(&out));
}

/// A 180-byte PNG (`make_hostile_png.py`) whose header declares 23000 x 23000 pixels: `fit
/// --mask` and `reconstruct --mask` decoded it (5 GB) before comparing its size with the
/// camera's; the header is now read first (both sizes named; without a camera, a stated maximum).
#[test]
fn a_mask_declaring_a_huge_size_is_refused_before_decoding() {
    use darts::camera::{Camera, Mask};
    let name = "mask_23000x23000.png";
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let camera = Camera::from_json_file(&root.join("data/regress/camera.json")).unwrap();
    let e = Mask::from_png_for_camera(&repro(name), &camera).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("23000x23000") && msg.contains("64x64"),
        "{msg}"
    );
    // Without a camera, a stated maximum side.
    let msg = Mask::from_png(&repro(name)).unwrap_err().to_string();
    assert!(
        msg.contains(name) && msg.contains("more than 16384"),
        "{msg}"
    );
    #[cfg(feature = "nets")]
    {
        let dir = tempfile::tempdir().unwrap();
        let png = repro(name);
        let data = root.join("data/regress");
        let (image, cam, out) = (
            data.join("image.png"),
            data.join("camera.json"),
            dir.path().join("r"),
        );
        refused(
            dir.path(),
            &[
                "reconstruct",
                image.to_str().unwrap(),
                "--camera",
                cam.to_str().unwrap(),
                "--mask",
                png.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            &["23000x23000", "64x64"],
        );
        assert!(!out.exists());
    }
}

/// Count-like options that aborted on a huge allocation or panicked ("capacity overflow") are
/// refused by clap, naming the option (exit code 2).
#[cfg(feature = "nets")]
#[test]
fn huge_counts_on_the_command_line_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scale/skirt.safetensors");
    let w = weights.to_str().unwrap();
    for sampling in [
        "grid:100000",
        "adaptive:99999999999",
        "uniform:18446744073709551615",
        "uniform:99999999999999999999999",
        "grid:0",
    ] {
        let (code, err) = darts_in(
            d,
            &[
                "scale",
                "infer",
                "--weights",
                w,
                "--sampling",
                sampling,
                "-o",
                "p.ply",
            ],
        );
        assert_eq!(code, Some(2), "{sampling}: {err}");
        assert!(
            err.contains("--sampling") && err.contains("out of range"),
            "{sampling}: {err}"
        );
    }
    for (option, value) in [
        ("--points", "99999999999"),
        ("--frames", "0..99999999999999"),
    ] {
        let (code, err) = darts_in(d, &["scale", "data", option, value, "-o", "d.safetensors"]);
        assert_eq!(code, Some(2), "{option}: {err}");
        assert!(
            err.contains(option) && err.contains("out of range"),
            "{option}: {err}"
        );
    }
    assert!(darts::nets::scale::Sampling::Grid(4)
        .to_string()
        .parse::<darts::nets::scale::Sampling>()
        .is_ok());
}

/// A regressor configuration with every size at its allowed maximum took 2 GB before the
/// parameter budget refused it: its parameter count is now estimated (a lower bound) and checked
/// before anything is built.
#[cfg(feature = "nets")]
#[test]
fn a_regressor_configuration_too_big_is_refused_before_building() {
    use darts::nets::regress::{ConfigOverrides, RegressConfig, MAX_PARAMETERS};
    let mut c = RegressConfig {
        stm_channels: 1024,
        stm_hidden: 4096,
        hidden: 4096,
        gres_blocks: 32,
        crbs: 16,
        slots: 64,
        categories: 1024,
        ..RegressConfig::default()
    };
    c.backbone.widths = vec![1024; 5];
    c.backbone.depths = vec![16; 5];
    c.backbone.stem = 1024;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.json");
    std::fs::write(&path, serde_json::to_string(&c).unwrap()).unwrap();
    let start = std::time::Instant::now();
    let e = RegressConfig::named(path.to_str().unwrap(), 64, 64, &ConfigOverrides::default())
        .unwrap_err();
    assert!(start.elapsed().as_secs_f64() < 1.0);
    let msg = e.to_string();
    assert!(
        msg.contains("parameters") && msg.contains(&MAX_PARAMETERS.to_string()),
        "{msg}"
    );
    // The shipped sizes are well within the estimate's bound.
    for c in [RegressConfig::default(), RegressConfig::seed()] {
        assert!(c.parameter_estimate() < MAX_PARAMETERS as u128);
        c.check().unwrap();
    }
}

/// A 299 MB target-line file (10 million points on one line) ran at 3.2 GB: a line of more than
/// `MAX_TARGET_LINE_POINTS` is resampled to that many as it is read (here 300,000 points).
#[test]
fn a_target_line_of_many_points_is_resampled_as_it_is_read() {
    use darts::fit::files::{read_target_lines, MAX_TARGET_LINE_POINTS};
    let n = 300_000;
    let points: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            [a.cos(), 1.0, a.sin()]
        })
        .collect();
    let text = serde_json::json!({"lines": [
        {"name": "hem", "points": points, "closed": true},
        {"name": "waist", "points": [[1.0, 2.0, 0.0], [0.0, 2.0, 1.0], [-1.0, 2.0, 0.0]], "closed": true}
    ]});
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lines.json");
    std::fs::write(&path, text.to_string()).unwrap();
    let lines = read_target_lines(&path).unwrap();
    assert_eq!(lines[0].n_points(), MAX_TARGET_LINE_POINTS);
    assert!((lines[0].arc_length() - std::f64::consts::TAU).abs() < 1e-3);
    assert!(lines[0]
        .points
        .iter()
        .all(|p| (p.norm_squared() - 2.0).abs() < 1e-6));
    assert_eq!(lines[1].n_points(), 3, "a short line is kept as it is");
}

/// Writes the shipped regressor weights with every tensor scaled to a largest magnitude of 3e38
/// (finite, but the forward pass overflows) into `dir`.
#[cfg(feature = "nets")]
fn hostile_regress_weights(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/regress/weights.safetensors");
    let (header, mut data) = safetensors_parts(&src);
    for (name, t) in header.as_object().unwrap() {
        if name == "__metadata__" {
            continue;
        }
        let o = t["data_offsets"].as_array().unwrap();
        let (a, b) = (
            o[0].as_u64().unwrap() as usize,
            o[1].as_u64().unwrap() as usize,
        );
        let chunk = &mut data[a..b];
        let max = chunk
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()).abs())
            .fold(0f32, f32::max);
        if max == 0.0 {
            continue;
        }
        for c in chunk.chunks_mut(4) {
            let v = f32::from_le_bytes(c[..].try_into().unwrap());
            let scaled = ((v as f64) / (max as f64) * 3e38) as f32;
            c.copy_from_slice(&scaled.to_le_bytes());
        }
    }
    let path = dir.join("huge_weights.safetensors");
    write_safetensors(&path, &header, &data);
    path
}

/// The header (JSON) and the data bytes of the safetensors file `path`.
#[cfg(feature = "nets")]
fn safetensors_parts(path: &Path) -> (serde_json::Value, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    (header, bytes[8 + n..].to_vec())
}

/// Writes a safetensors file of `header` (padded to 8 bytes) and `data` to `path`.
#[cfg(feature = "nets")]
fn write_safetensors(path: &Path, header: &serde_json::Value, data: &[u8]) {
    let mut text = serde_json::to_string(header).unwrap();
    while text.len() % 8 != 0 {
        text.push(' ');
    }
    let mut file = (text.len() as u64).to_le_bytes().to_vec();
    file.extend_from_slice(text.as_bytes());
    file.extend_from_slice(data);
    std::fs::write(path, file).unwrap();
}

/// Finite but huge weights (±3e38) made `regress predict` write `null` coordinates (exit 0) and
/// `reconstruct` fail without naming the weights: the model's output is checked finite before
/// anything is fitted or written, the error naming the weights file.
#[cfg(feature = "nets")]
#[test]
fn a_model_whose_output_is_not_finite_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let weights = hostile_regress_weights(d);
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/regress");
    let (image, camera) = (data.join("image.png"), data.join("camera.json"));
    refused(
        d,
        &[
            "regress",
            "predict",
            "--image",
            image.to_str().unwrap(),
            "--camera",
            camera.to_str().unwrap(),
            "--weights",
            weights.to_str().unwrap(),
            "-o",
            "lines.json",
        ],
        &["huge_weights.safetensors", "not finite"],
    );
    assert!(!d.join("lines.json").exists());
    // darts reconstruct checks the predicted lines before fitting them, naming the weights.
    refused(
        d,
        &[
            "reconstruct",
            image.to_str().unwrap(),
            "--camera",
            camera.to_str().unwrap(),
            "--weights",
            weights.to_str().unwrap(),
            "-o",
            "out",
        ],
        &["huge_weights.safetensors: the model's predicted line points are not finite"],
    );
    assert!(!d.join("out").exists());
}

/// `model` (a safetensors file) with the metadata entry `key` set to `value`, written to `out`.
#[cfg(feature = "nets")]
fn with_metadata(model: &Path, key: &str, value: &str, out: &Path) {
    let (mut header, data) = safetensors_parts(model);
    header["__metadata__"][key] = serde_json::Value::String(value.to_string());
    write_safetensors(out, &header, &data);
}

/// A SCALE model whose metadata holds a NaN metres-per-unit, or a resolution of 0 or 2^20, was
/// accepted (or refused without naming the entry): the error now names the file, the key and the
/// value.
#[cfg(feature = "nets")]
#[test]
fn scale_model_metadata_out_of_range_is_named() {
    use darts::nets::scale::{ScaleModel, UvLayout, RESOLUTION_KEY, UNITS_KEY};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = darts::io::read_trimesh(&root.join("data/makehuman/body_apose.obj")).unwrap();
    let layout = UvLayout::from_obj(&root.join("data/makehuman/body_apose_uv.obj"), &body).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let model = root.join("data/scale/skirt.safetensors");
    for (key, value) in [
        (UNITS_KEY, "NaN"),
        (UNITS_KEY, "-1"),
        (RESOLUTION_KEY, "0"),
        (RESOLUTION_KEY, "1048576"),
    ] {
        let path = dir.path().join("bad_metadata.safetensors");
        with_metadata(&model, key, value, &path);
        let msg = match ScaleModel::load(&path, &layout) {
            Ok(_) => panic!("{key} = {value} was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            msg.contains("bad_metadata.safetensors") && msg.contains(key) && msg.contains(value),
            "{key} = {value}: {msg}"
        );
    }
}

/// Camera files whose values were refused without naming the file (or accepted with an image of
/// 4 billion pixels a side, or a focal length or translation of 1e30): the error names the file
/// and the field.
#[test]
fn bad_camera_files_are_named() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("data/regress/camera.json")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (from, to, want) in [
        ("\"width\": 64", "\"width\": 4000000000", "width"),
        ("\"fx\": 87.91927742254792", "\"fx\": -1", "fx"),
        ("\"width\": 64", "\"width\": 0", "width"),
        // Finite but absurd: accepted, then the fit diverged ("fit diverged", no camera named).
        ("\"fx\": 87.91927742254792", "\"fx\": 1e-30", "fx = 1e-30"),
        ("\"fy\": 87.91927742254792", "\"fy\": 1e30", "fy = 1e30"),
        ("20.886187212285456", "1e30", "world_to_camera[2][3] = 1e30"),
    ] {
        assert!(text.contains(from), "{from}");
        let path = dir.path().join("bad_camera.json");
        std::fs::write(&path, text.replace(from, to)).unwrap();
        let msg = darts::camera::Camera::from_json_file(&path)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("bad_camera.json") && msg.contains(want),
            "{to}: {msg}"
        );
    }
}

/// A target line named by 50 MB of text was echoed whole to the terminal: a name beyond
/// `MAX_LINE_NAME` bytes is refused, the file named and the name cut to 60 characters (here 1 MB).
#[test]
fn a_huge_line_name_is_refused_and_cut() {
    use darts::fit::files::{read_target_lines, MAX_LINE_NAME};
    let name = "x".repeat(1 << 20);
    let text = serde_json::json!({"lines": [
        {"name": name, "points": [[1.0, 2.0, 0.0], [0.0, 2.0, 1.0], [-1.0, 2.0, 0.0]], "closed": true}
    ]});
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long_name.json");
    std::fs::write(&path, text.to_string()).unwrap();
    let msg = read_target_lines(&path).unwrap_err().to_string();
    assert!(msg.len() < 400, "{} bytes", msg.len());
    assert!(
        msg.contains("long_name.json")
            && msg.contains(&format!("\"{}...\"", "x".repeat(60)))
            && msg.contains(&MAX_LINE_NAME.to_string()),
        "{msg}"
    );
}

/// A 100 kB name in a target-line file (a line of one point: the error names the line) and in a
/// safetensors tensor name (a tensor the network lacks) was echoed whole: both errors now name the
/// file and repeat the name cut to 60 characters.
#[test]
fn names_of_100_kb_are_cut_in_errors() {
    let name = "target_lines_name_100kB.json";
    let msg = darts::fit::files::read_target_lines(&repro(name))
        .unwrap_err()
        .to_string();
    assert!(msg.len() < 500, "{} bytes: {}", msg.len(), &msg[..500]);
    assert!(
        msg.contains(name) && msg.contains("1 points, at least 3 needed"),
        "{msg}"
    );
    #[cfg(feature = "nets")]
    {
        let fixture =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/scale/darts.safetensors");
        let (mut header, mut data) = safetensors_parts(&fixture);
        let long = "t".repeat(100_000);
        let at = data.len() as u64;
        data.extend_from_slice(&1f32.to_le_bytes());
        header[long.as_str()] =
            serde_json::json!({"dtype": "F32", "shape": [1], "data_offsets": [at, at + 4]});
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tensor_name_100kB.safetensors");
        write_safetensors(&path, &header, &data);
        let msg = match darts::nets::scale::ScaleNet::load(&path, None) {
            Ok(_) => panic!("a tensor the network lacks was loaded"),
            Err(e) => e.to_string(),
        };
        assert!(msg.len() < 500, "{} bytes", msg.len());
        assert!(
            msg.contains("tensor_name_100kB.safetensors")
                && msg.contains(&format!("`{}...`", "t".repeat(60))),
            "{msg}"
        );
    }
}

/// A camera at the body's root (inside the body) given to `darts reconstruct` made the fit pull
/// the garment apart: it is refused when the fit would use it, naming the camera file.
#[cfg(feature = "nets")]
#[test]
fn a_reconstruct_camera_inside_the_body_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let camera = darts::camera::Camera::look_at(
        darts::math::Vec3::zeros(),
        darts::math::Vec3::z(),
        darts::math::Vec3::y(),
        87.9,
        87.9,
        64,
        64,
    )
    .unwrap();
    let path = dir.path().join("camera_inside.json");
    std::fs::write(&path, serde_json::to_string(&camera).unwrap()).unwrap();
    let image = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/regress/image.png");
    refused(
        dir.path(),
        &[
            "reconstruct",
            image.to_str().unwrap(),
            "--camera",
            path.to_str().unwrap(),
            "-o",
            "out",
        ],
        &[
            "camera_inside.json: camera field world_to_camera: the camera centre",
            "is inside the prior body",
        ],
    );
    assert!(!dir.path().join("out").exists());
}
