//! Error-path specification: every malformed file in `tests/data/bad/` fails with one named error
//! that points at the right line, and mesh construction from arrays refuses bad input with the
//! documented [`MeshError`] variants. Nothing here may panic inside the library.
//!
//! Each bad file is named after the error it triggers and says in its first line what is wrong.
//! Line numbers in the assertions are the 1-based lines of those files.

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use common::{cli_args, darts_cli, listing, repo};
use darts::io::FileError;
use darts::io::{read_mesh, read_mesh_file};
use darts::math::Vec3;
use darts::mesh::{
    build, diagnose, BuildOptions, FaceData, FaceId, MeshError, Policy, Polygons, TriMesh,
    VertexData, VertexId,
};

/// Every bad file and the kind of error it must give with the default options: a
/// [`MeshError::kind`], or `parse` / `unknown_format` for the other [`FileError`] variants.
const SPEC: &[(&str, &str)] = &[
    ("bad_number.obj", "parse"),
    ("empty.obj", "empty"),
    ("empty.off", "empty"),
    ("inconsistent_orientation.obj", "inconsistent_orientation"),
    ("index_out_of_range.obj", "index_out_of_range"),
    ("index_out_of_range.off", "index_out_of_range"),
    ("index_zero.obj", "parse"),
    ("missing_coordinate.obj", "parse"),
    ("non_finite_coordinate.obj", "non_finite_coordinate"),
    ("non_finite_coordinate.off", "non_finite_coordinate"),
    ("non_manifold_edge.obj", "non_manifold_edge"),
    ("non_manifold_vertex.obj", "non_manifold_vertex"),
    ("non_manifold_vertex_boundary.obj", "non_manifold_vertex"),
    ("non_manifold_vertex_mixed.obj", "non_manifold_vertex"),
    ("obj_face_two_corners.obj", "parse"),
    ("obj_index_beyond_u32.obj", "index_out_of_range"),
    ("obj_mixed_texture_corners.obj", "parse"),
    ("obj_relative_index_before_start.obj", "index_out_of_range"),
    ("obj_texture_index_out_of_range.obj", "parse"),
    ("off_bad_count.off", "parse"),
    ("off_bad_header.off", "parse"),
    ("off_face_short.off", "parse"),
    ("off_faces_truncated.off", "parse"),
    ("off_negative_index.off", "parse"),
    ("off_no_header.off", "parse"),
    ("off_truncated.off", "parse"),
    ("repeated_vertex.obj", "repeated_vertex"),
    ("too_few_corners.off", "too_few_corners"),
    ("two_problems.obj", "unreferenced_vertex"),
    ("unknown_format.stl", "unknown_format"),
    ("unknown_statement.obj", "parse"),
    ("unreferenced_vertex.obj", "unreferenced_vertex"),
    ("zero_area_face.obj", "zero_area_face"),
];

fn bad_dir() -> PathBuf {
    repo("tests/data/bad")
}

fn bad(name: &str) -> PathBuf {
    bad_dir().join(name)
}

/// All files of `tests/data/bad/`, sorted by name.
fn bad_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(bad_dir())
        .expect("tests/data/bad exists")
        .map(|e| e.expect("readable directory entry").path())
        .collect();
    files.sort();
    files
}

fn file_name(path: &Path) -> String {
    path.file_name().unwrap().to_string_lossy().into_owned()
}

/// The kind of a file error, in the vocabulary of [`SPEC`].
fn kind(e: &FileError) -> &'static str {
    match e {
        FileError::Io { .. } => "io",
        FileError::Parse { .. } => "parse",
        FileError::Mesh { source, .. } => source.kind(),
        FileError::UnknownFormat { .. } => "unknown_format",
        _ => panic!("a file error this test has no kind for: {e}"),
    }
}

/// Reads the bad file `name` with the default options. It must fail; the message must name the file
/// (as `name:line:` when the error has a line) and contain `word`.
fn read_err(name: &str, word: &str) -> FileError {
    let e = match read_mesh(&bad(name), BuildOptions::default()) {
        Ok(b) => panic!(
            "{name}: read as a mesh of {} vertices and {} faces, expected an error",
            b.mesh.n_vertices(),
            b.mesh.n_faces()
        ),
        Err(e) => e,
    };
    let msg = e.to_string();
    let located = match &e {
        FileError::Parse { line, .. }
        | FileError::Mesh {
            line: Some(line), ..
        } => {
            format!("{name}:{line}: ")
        }
        _ => format!("{name}: "),
    };
    assert!(
        msg.contains(&located),
        "{name}: message does not start with '{located}': {msg}"
    );
    assert!(msg.contains(word), "{name}: message lacks '{word}': {msg}");
    e
}

/// The message of a parse error, after checking its line.
fn parse_message(e: &FileError, expected_line: usize) -> &str {
    match e {
        FileError::Parse { line, message, .. } => {
            assert_eq!(*line, expected_line, "{e}");
            message
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

fn p(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

fn polygons(faces: &[&[u32]]) -> Polygons {
    let mut out = Polygons::new();
    for f in faces {
        out.push(f);
    }
    out
}

/// The unit square as two triangles: a valid mesh of 4 vertices.
fn square() -> TriMesh {
    TriMesh::from_triangles(
        vec![p(0., 0., 0.), p(1., 0., 0.), p(1., 1., 0.), p(0., 1., 0.)],
        &[[0, 1, 2], [0, 2, 3]],
    )
    .expect("the unit square is valid")
}

// ---------------------------------------------------------------------------------------------
// The catalogue as a whole.

#[test]
fn every_bad_file_has_a_spec_and_every_spec_a_file() {
    let on_disk: Vec<String> = bad_files().iter().map(|p| file_name(p)).collect();
    let mut specified: Vec<String> = SPEC.iter().map(|(n, _)| n.to_string()).collect();
    specified.sort();
    assert_eq!(on_disk, specified);
    assert!(on_disk.len() >= 14, "only {} bad files", on_disk.len());
}

#[test]
fn every_bad_file_starts_with_a_comment_saying_what_is_wrong() {
    for path in bad_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        let first = text.lines().next().unwrap_or("");
        assert!(
            first.starts_with("# ") && first.len() > 10,
            "{}: first line is not an explanatory comment: {first:?}",
            path.display()
        );
    }
}

#[test]
fn every_bad_file_fails_with_its_kind_of_error() {
    for (name, expected) in SPEC {
        match read_mesh(&bad(name), BuildOptions::default()) {
            Ok(_) => panic!("{name}: read without error, expected {expected}"),
            Err(e) => assert_eq!(kind(&e), *expected, "{name}: {e}"),
        }
    }
}

/// Files that parse hold exactly one problem: `diagnose` finds that one and nothing else, and its
/// kind is the one `read_mesh` reports (and the start of the file name).
#[test]
fn every_parsable_bad_file_has_exactly_one_problem() {
    let mut checked = 0;
    for (name, expected) in SPEC {
        if *name == "two_problems.obj" {
            continue;
        }
        let Ok(file) = read_mesh_file(&bad(name)) else {
            continue;
        };
        let found = diagnose(&file.positions, &file.faces);
        assert_eq!(found.len(), 1, "{name}: {found:?}");
        assert_eq!(found[0].kind(), *expected, "{name}: {found:?}");
        assert!(
            name.starts_with(expected),
            "{name} is not named after {expected}"
        );
        checked += 1;
    }
    assert_eq!(checked, 15, "number of bad files that parse");
}

/// No bad file makes the library panic, whatever the options or entry point.
#[test]
fn no_bad_file_panics() {
    for path in bad_files() {
        let name = file_name(&path);
        let strict = catch_unwind(|| read_mesh(&path, BuildOptions::default()));
        match strict {
            Err(_) => panic!("{name}: read_mesh panicked"),
            Ok(Ok(_)) => panic!("{name}: read_mesh accepted a bad file"),
            Ok(Err(_)) => {}
        }
        let lenient = catch_unwind(|| read_mesh(&path, BuildOptions::lenient()).map(|_| ()));
        assert!(lenient.is_ok(), "{name}: lenient read_mesh panicked");
        let diagnosed = catch_unwind(AssertUnwindSafe(|| {
            read_mesh_file(&path).map(|f| diagnose(&f.positions, &f.faces).len())
        }));
        assert!(diagnosed.is_ok(), "{name}: diagnose panicked");
    }
}

// ---------------------------------------------------------------------------------------------
// One test per bad file: the exact variant, its values and the line.

#[test]
fn index_out_of_range_obj() {
    let e = read_err("index_out_of_range.obj", "only 4 vertices");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(7),
                source: MeshError::IndexOutOfRange {
                    face: FaceId(1),
                    corner: 2,
                    index: 8,
                    vertex_count: 4,
                    one_based: true,
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn index_out_of_range_off() {
    let e = read_err("index_out_of_range.off", "vertex index 7");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(7),
                source: MeshError::IndexOutOfRange {
                    face: FaceId(0),
                    corner: 1,
                    index: 7,
                    vertex_count: 3,
                    one_based: false,
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn repeated_vertex() {
    let e = read_err("repeated_vertex.obj", "repeats vertex");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(7),
                source: MeshError::RepeatedVertex {
                    face: FaceId(1),
                    vertex: VertexId(1)
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn non_manifold_edge() {
    let e = read_err("non_manifold_edge.obj", "shared by 3 faces");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(8),
                source: MeshError::NonManifoldEdge {
                    a: VertexId(0),
                    b: VertexId(1),
                    count: 3,
                    first: FaceId(0),
                    second: FaceId(1)
                },
                ..
            }
        ),
        "{e:?}"
    );
}

/// Two closed fans: found by the rotation-orbit check (no boundary at the vertex).
#[test]
fn non_manifold_vertex_closed_fans() {
    let e = read_err("non_manifold_vertex.obj", "2 separate fans");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(3),
                source: MeshError::NonManifoldVertex {
                    vertex: VertexId(1),
                    fans: 2
                },
                ..
            }
        ),
        "{e:?}"
    );
}

/// Two open fans: found by counting the boundary half-edges leaving the vertex.
#[test]
fn non_manifold_vertex_boundary_fans() {
    let e = read_err("non_manifold_vertex_boundary.obj", "non-manifold vertex v0");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(2),
                source: MeshError::NonManifoldVertex {
                    vertex: VertexId(0),
                    fans: 2
                },
                ..
            }
        ),
        "{e:?}"
    );
}

/// One closed and one open fan: one boundary half-edge, so only the orbit check can see it.
#[test]
fn non_manifold_vertex_mixed_fans() {
    let e = read_err("non_manifold_vertex_mixed.obj", "2 separate fans");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(3),
                source: MeshError::NonManifoldVertex {
                    vertex: VertexId(1),
                    fans: 2
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn inconsistent_orientation() {
    let e = read_err("inconsistent_orientation.obj", "inconsistently oriented");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(7),
                source: MeshError::InconsistentOrientation {
                    a: VertexId(0),
                    b: VertexId(1),
                    first: FaceId(0),
                    second: FaceId(1)
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn non_finite_coordinate_nan() {
    let e = read_err("non_finite_coordinate.obj", "non-finite coordinate NaN");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(4),
                source: MeshError::NonFiniteCoordinate {
                    vertex: VertexId(2),
                    axis: 1,
                    value
                },
                ..
            } if value.is_nan()
        ),
        "{e:?}"
    );
}

#[test]
fn non_finite_coordinate_inf() {
    let e = read_err("non_finite_coordinate.off", "non-finite coordinate inf");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(5),
                source: MeshError::NonFiniteCoordinate {
                    vertex: VertexId(1),
                    axis: 2,
                    value
                },
                ..
            } if value == f64::INFINITY
        ),
        "{e:?}"
    );
}

#[test]
fn zero_area_face() {
    let e = read_err("zero_area_face.obj", "zero area");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(7),
                source: MeshError::ZeroAreaFace {
                    face: FaceId(1),
                    double_area,
                    longest_edge
                },
                ..
            } if double_area == 0.0 && longest_edge == 2.0
        ),
        "{e:?}"
    );
}

#[test]
fn unreferenced_vertex() {
    let e = read_err("unreferenced_vertex.obj", "not used by any face");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(4),
                source: MeshError::UnreferencedVertex {
                    vertex: VertexId(2)
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn empty_obj() {
    let e = read_err("empty.obj", "empty mesh");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: None,
                source: MeshError::Empty {
                    vertices: 3,
                    faces: 0
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn empty_off() {
    let e = read_err("empty.off", "empty mesh");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: None,
                source: MeshError::Empty {
                    vertices: 0,
                    faces: 0
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn too_few_corners_off() {
    let e = read_err("too_few_corners.off", "at least 3");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(8),
                source: MeshError::TooFewCorners {
                    face: FaceId(1),
                    corners: 2
                },
                ..
            }
        ),
        "{e:?}"
    );
}

/// OBJ rejects a two-corner face while parsing, OFF only when the mesh is built.
#[test]
fn too_few_corners_obj_is_a_parse_error() {
    let e = read_err("obj_face_two_corners.obj", "at least 3");
    assert!(parse_message(&e, 5).contains("face has 2 corners"), "{e}");
}

#[test]
fn bad_number() {
    let e = read_err("bad_number.obj", "not a number");
    assert!(
        parse_message(&e, 3).contains("z coordinate: 'zero' is not a number"),
        "{e}"
    );
}

#[test]
fn missing_coordinate() {
    let e = read_err("missing_coordinate.obj", "missing z coordinate");
    parse_message(&e, 3);
}

#[test]
fn unknown_statement() {
    let e = read_err("unknown_statement.obj", "unknown OBJ statement");
    assert!(parse_message(&e, 3).contains("'vertex'"), "{e}");
}

#[test]
fn index_zero() {
    let e = read_err("index_zero.obj", "index 0 is invalid");
    assert!(parse_message(&e, 5).contains("start at 1"), "{e}");
}

#[test]
fn obj_relative_index_before_start() {
    let e = read_err("obj_relative_index_before_start.obj", "only 3 vertices");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(5),
                source: MeshError::IndexOutOfRange {
                    face: FaceId(0),
                    corner: 0,
                    index: -2,
                    vertex_count: 3,
                    one_based: true,
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn obj_index_beyond_u32() {
    let e = read_err("obj_index_beyond_u32.obj", "only 3 vertices");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(5),
                source: MeshError::IndexOutOfRange {
                    face: FaceId(0),
                    corner: 2,
                    index: 4_294_967_296,
                    vertex_count: 3,
                    one_based: true,
                },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn obj_texture_index_out_of_range() {
    let e = read_err("obj_texture_index_out_of_range.obj", "out of range");
    assert!(parse_message(&e, 7).contains("texture index 5"), "{e}");
}

#[test]
fn obj_mixed_texture_corners() {
    let e = read_err("obj_mixed_texture_corners.obj", "texture indices");
    parse_message(&e, 6);
}

#[test]
fn off_truncated() {
    let e = read_err("off_truncated.off", "file ends");
    assert!(
        parse_message(&e, 5).contains("after 2 of 4 vertices"),
        "{e}"
    );
}

#[test]
fn off_faces_truncated() {
    let e = read_err("off_faces_truncated.off", "file ends");
    assert!(parse_message(&e, 7).contains("after 1 of 2 faces"), "{e}");
}

#[test]
fn off_bad_header() {
    let e = read_err("off_bad_header.off", "expected an OFF header");
    assert!(parse_message(&e, 2).contains("'MESH'"), "{e}");
}

#[test]
fn off_no_header() {
    let e = read_err("off_no_header.off", "no OFF header");
    parse_message(&e, 2);
}

#[test]
fn off_bad_count() {
    let e = read_err("off_bad_count.off", "face count");
    parse_message(&e, 3);
}

#[test]
fn off_negative_index() {
    let e = read_err("off_negative_index.off", "not a non-negative integer");
    assert!(parse_message(&e, 7).contains("'-1'"), "{e}");
}

#[test]
fn off_face_short() {
    let e = read_err("off_face_short.off", "announces 3 corners but has 2");
    parse_message(&e, 7);
}

#[test]
fn unknown_format() {
    let e = read_err("unknown_format.stl", "unknown mesh format");
    assert!(
        matches!(&e, FileError::UnknownFormat { path } if path == &bad("unknown_format.stl")),
        "{e:?}"
    );
}

#[test]
fn missing_file_is_an_io_error() {
    let path = bad("does_not_exist.obj");
    let e = read_mesh(&path, BuildOptions::default()).unwrap_err();
    assert!(
        matches!(&e, FileError::Io { path: p, source }
            if p == &path && source.kind() == std::io::ErrorKind::NotFound),
        "{e:?}"
    );
    assert!(e.to_string().contains("does_not_exist.obj"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// diagnose: all problems at once.

#[test]
fn diagnose_lists_both_problems_of_a_file() {
    let path = bad("two_problems.obj");
    let file = read_mesh_file(&path).unwrap();
    let found = diagnose(&file.positions, &file.faces);
    assert_eq!(
        found,
        vec![
            MeshError::UnreferencedVertex {
                vertex: VertexId(1)
            },
            MeshError::InconsistentOrientation {
                a: VertexId(0),
                b: VertexId(2),
                first: FaceId(0),
                second: FaceId(1),
            },
        ]
    );
    // read_mesh stops at the first, and names its line.
    let e = read_err("two_problems.obj", "v1 is not used");
    assert!(
        matches!(
            e,
            FileError::Mesh {
                line: Some(3),
                source: MeshError::UnreferencedVertex {
                    vertex: VertexId(1)
                },
                ..
            }
        ),
        "{e:?}"
    );
    // Each problem maps to its own line.
    let lines: Vec<_> = found
        .into_iter()
        .map(|m| match file.locate(&path, m) {
            FileError::Mesh { line, .. } => line,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(lines, vec![Some(3), Some(8)]);
}

#[test]
fn diagnose_lists_every_problem_of_the_face_stage() {
    let positions = vec![
        p(0., 0., 0.),
        p(1., 0., 0.),
        p(0., 1., 0.),
        p(f64::NAN, 0., 0.),
    ];
    let faces = polygons(&[&[0, 1, 2], &[0, 1, 7], &[2, 2, 1], &[0, 1]]);
    let found = diagnose(&positions, &faces);
    assert!(
        matches!(
            found.as_slice(),
            [
                MeshError::NonFiniteCoordinate {
                    vertex: VertexId(3),
                    axis: 0,
                    value
                },
                MeshError::IndexOutOfRange {
                    face: FaceId(1),
                    corner: 2,
                    index: 7,
                    vertex_count: 4,
                    one_based: false,
                },
                MeshError::RepeatedVertex {
                    face: FaceId(2),
                    vertex: VertexId(2)
                },
                MeshError::TooFewCorners {
                    face: FaceId(3),
                    corners: 2
                },
            ] if value.is_nan()
        ),
        "{found:?}"
    );
    // build reports the first of them.
    let e = build(positions, &faces, BuildOptions::default()).unwrap_err();
    assert_eq!(e.kind(), "non_finite_coordinate");
}

#[test]
fn diagnose_of_a_valid_mesh_is_empty() {
    let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(1., 1., 0.), p(0., 1., 0.)];
    assert_eq!(diagnose(&positions, &polygons(&[&[0, 1, 2, 3]])), vec![]);
}

// ---------------------------------------------------------------------------------------------
// Lenient building: dropped elements and the id maps.

#[test]
fn lenient_drops_an_unreferenced_vertex_from_a_file() {
    let built = read_mesh(&bad("unreferenced_vertex.obj"), BuildOptions::lenient()).unwrap();
    assert_eq!(
        built.dropped,
        vec![MeshError::UnreferencedVertex {
            vertex: VertexId(2)
        }]
    );
    assert_eq!(
        built.vertex_source,
        Some(VertexData::new(vec![VertexId(0), VertexId(1), VertexId(3)]))
    );
    assert_eq!(built.triangle_source, FaceData::new(vec![FaceId(0)]));
    assert_eq!(built.mesh.n_vertices(), 3);
    assert_eq!(built.mesh.triangle_indices(), vec![[0, 1, 2]]);
    assert_eq!(built.mesh.position(VertexId(2)), p(0., 1., 0.));
}

/// Dropping the zero-area triangle leaves its private vertex unused, which is dropped in turn.
#[test]
fn lenient_drops_a_zero_area_triangle_from_a_file() {
    let built = read_mesh(&bad("zero_area_face.obj"), BuildOptions::lenient()).unwrap();
    assert_eq!(
        built.dropped,
        vec![
            MeshError::ZeroAreaFace {
                face: FaceId(1),
                double_area: 0.0,
                longest_edge: 2.0
            },
            MeshError::UnreferencedVertex {
                vertex: VertexId(3)
            },
        ]
    );
    assert_eq!(
        built.vertex_source,
        Some(VertexData::new(vec![VertexId(0), VertexId(1), VertexId(2)]))
    );
    assert_eq!(built.triangle_source, FaceData::new(vec![FaceId(0)]));
    assert_eq!(built.mesh.n_faces(), 1);
}

/// v3 is unused in the input; v5 is used only by the collinear triangle f2.
fn lenient_input() -> (Vec<Vec3>, Polygons) {
    let positions = vec![
        p(0., 0., 0.),
        p(1., 0., 0.),
        p(0., 1., 0.),
        p(9., 9., 9.),
        p(1., 1., 0.),
        p(2., 0., 0.),
    ];
    (positions, polygons(&[&[0, 1, 2], &[1, 4, 2], &[0, 5, 1]]))
}

#[test]
fn lenient_build_returns_the_id_maps() {
    let (positions, faces) = lenient_input();
    let built = build(positions, &faces, BuildOptions::lenient()).unwrap();
    assert_eq!(
        built.dropped,
        vec![
            MeshError::ZeroAreaFace {
                face: FaceId(2),
                double_area: 0.0,
                longest_edge: 2.0
            },
            MeshError::UnreferencedVertex {
                vertex: VertexId(3)
            },
            MeshError::UnreferencedVertex {
                vertex: VertexId(5)
            },
        ]
    );
    let source = built.vertex_source.expect("vertices were dropped");
    assert_eq!(
        source.as_slice(),
        &[VertexId(0), VertexId(1), VertexId(2), VertexId(4)]
    );
    assert_eq!(built.triangle_source.as_slice(), &[FaceId(0), FaceId(1)]);
    let mesh = &built.mesh;
    assert_eq!((mesh.n_vertices(), mesh.n_faces()), (4, 2));
    assert_eq!(mesh.triangle_indices(), vec![[0, 1, 2], [1, 3, 2]]);
    // Every mesh vertex sits where its source vertex was.
    let (input, _) = lenient_input();
    for (v, &src) in source.iter() {
        assert_eq!(mesh.position(v), input[src.idx()], "{v} from {src}");
    }
}

#[test]
fn strict_build_refuses_what_lenient_drops() {
    let (positions, faces) = lenient_input();
    assert_eq!(
        build(positions.clone(), &faces, BuildOptions::default()).unwrap_err(),
        MeshError::ZeroAreaFace {
            face: FaceId(2),
            double_area: 0.0,
            longest_edge: 2.0
        }
    );
    // Dropping zero-area triangles only: the unused vertex is still refused.
    let zero_only = BuildOptions {
        zero_area_faces: Policy::Drop,
        ..BuildOptions::default()
    };
    assert_eq!(
        build(positions.clone(), &faces, zero_only).unwrap_err(),
        MeshError::UnreferencedVertex {
            vertex: VertexId(3)
        }
    );
    // Dropping unused vertices only: the zero-area triangle is still refused.
    let unused_only = BuildOptions {
        unreferenced_vertices: Policy::Drop,
        ..BuildOptions::default()
    };
    assert_eq!(
        build(positions, &faces, unused_only).unwrap_err().kind(),
        "zero_area_face"
    );
}

#[test]
fn lenient_build_of_a_clean_mesh_keeps_the_identity() {
    let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(0., 1., 0.)];
    let built = build(positions, &polygons(&[&[0, 1, 2]]), BuildOptions::lenient()).unwrap();
    assert_eq!(built.vertex_source, None);
    assert!(built.dropped.is_empty());
}

#[test]
fn lenient_build_with_only_zero_area_triangles_is_empty() {
    let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(2., 0., 0.)];
    let e = build(positions, &polygons(&[&[0, 1, 2]]), BuildOptions::lenient()).unwrap_err();
    assert_eq!(
        e,
        MeshError::Empty {
            vertices: 3,
            faces: 0
        }
    );
}

// ---------------------------------------------------------------------------------------------
// Building from arrays.

#[test]
fn build_from_arrays_with_an_index_out_of_range() {
    let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(0., 1., 0.)];
    let e = build(positions, &polygons(&[&[0, 1, 3]]), BuildOptions::default()).unwrap_err();
    assert_eq!(
        e,
        MeshError::IndexOutOfRange {
            face: FaceId(0),
            corner: 2,
            index: 3,
            vertex_count: 3,
            one_based: false,
        }
    );
    assert_eq!(
        e.to_string(),
        "face f0 corner 2 refers to vertex index 3, but there are only 3 vertices"
    );
    assert_eq!(e.face(), Some(FaceId(0)));
}

#[test]
fn an_obj_index_out_of_range_is_reported_as_the_file_counts() {
    // OBJ counts vertices from 1: the message gives the index the file wrote.
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("bad.obj");
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n").expect("written");
    let e = darts::io::read_trimesh(&path).expect_err("index 5 of 3 vertices");
    let text = e.to_string();
    assert!(
        text.ends_with(
            "bad.obj:4: face f0 corner 2 refers to vertex 5 (counting from 1, as the file does), \
             but there are only 3 vertices"
        ),
        "{text}"
    );
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -5\n").expect("written");
    let text = darts::io::read_trimesh(&path).expect_err("-5").to_string();
    assert!(text.contains("a vertex 2 before the first"), "{text}");
    // OFF counts from 0, and so does its message.
    let off = dir.path().join("bad.off");
    std::fs::write(&off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n").expect("written");
    let text = darts::io::read_trimesh(&off)
        .expect_err("index 3")
        .to_string();
    assert!(text.contains("refers to vertex index 3, but"), "{text}");
}

#[test]
fn build_from_arrays_of_an_empty_mesh() {
    let e = build(vec![], &Polygons::new(), BuildOptions::default()).unwrap_err();
    assert_eq!(
        e,
        MeshError::Empty {
            vertices: 0,
            faces: 0
        }
    );
    assert_eq!(e.to_string(), "empty mesh: 0 vertices, 0 faces");

    let no_faces = vec![p(0., 0., 0.), p(1., 0., 0.), p(0., 1., 0.)];
    assert_eq!(
        build(no_faces, &Polygons::new(), BuildOptions::default()).unwrap_err(),
        MeshError::Empty {
            vertices: 3,
            faces: 0
        }
    );
    assert_eq!(
        build(vec![], &polygons(&[&[0, 1, 2]]), BuildOptions::default()).unwrap_err(),
        MeshError::Empty {
            vertices: 0,
            faces: 1
        }
    );
    assert_eq!(
        TriMesh::from_triangles(vec![p(0., 0., 0.)], &[]).unwrap_err(),
        MeshError::Empty {
            vertices: 1,
            faces: 0
        }
    );
}

#[test]
fn with_positions_of_the_wrong_length() {
    let mesh = square();
    let e = mesh
        .with_positions(vec![p(0., 0., 0.), p(1., 0., 0.), p(0., 1., 0.)])
        .unwrap_err();
    assert_eq!(
        e,
        MeshError::LengthMismatch {
            what: "positions",
            got: 3,
            expected: 4
        }
    );
    assert_eq!(
        e.to_string(),
        "positions has 3 entries, the mesh has 4 vertices"
    );
}

#[test]
fn with_positions_with_a_nan() {
    let mesh = square();
    let mut moved: Vec<Vec3> = mesh.positions.as_slice().iter().map(|q| q * 2.0).collect();
    let ok = mesh.with_positions(moved.clone()).unwrap();
    assert_eq!(ok.position(VertexId(2)), p(2., 2., 0.));

    moved[2].y = f64::NAN;
    let e = mesh.with_positions(moved.clone()).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::NonFiniteCoordinate {
                vertex: VertexId(2),
                axis: 1,
                value
            } if value.is_nan()
        ),
        "{e:?}"
    );
    assert_eq!(e.vertex(), Some(VertexId(2)));

    moved[2].y = 2.0;
    moved[3].z = f64::NEG_INFINITY;
    assert!(
        matches!(
            mesh.with_positions(moved).unwrap_err(),
            MeshError::NonFiniteCoordinate {
                vertex: VertexId(3),
                axis: 2,
                value
            } if value == f64::NEG_INFINITY
        ),
        "-inf accepted"
    );
}

// ---------------------------------------------------------------------------------------------
// Regressions: bugs found by this specification, fixed in the library.

/// `parse_off` calls `positions.reserve(nv)` with the vertex count from the header before reading a
/// single vertex. A huge count panics with "capacity overflow" (10^19, below) or aborts the process
/// on a failed allocation (e.g. 10^12: "memory allocation of 24000000000000 bytes failed").
#[test]
fn huge_off_vertex_count_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge_count.off");
    std::fs::write(&path, "OFF\n10000000000000000000 1 0\n0 0 0\n").unwrap();
    let r = catch_unwind(|| read_mesh(&path, BuildOptions::default()));
    match r {
        Err(_) => panic!("read_mesh panicked on a huge OFF vertex count"),
        Ok(r) => assert!(matches!(r, Err(FileError::Parse { .. })), "{r:?}"),
    }
}

/// With `Policy::Drop` for unreferenced vertices, connectivity errors found after the drop name the
/// vertex by its *compacted* id, not by its input index as `MeshError` documents, so `read_mesh`
/// also points at the wrong file line.
#[test]
fn lenient_errors_name_input_vertices() {
    // v0 is unused; the bow-tie vertex is input v1 (after the drop it becomes v0).
    let positions = vec![
        p(9., 9., 9.),
        p(0., 0., 0.),
        p(1., 0., 0.),
        p(0., 1., 0.),
        p(-1., 0., 0.),
        p(0., -1., 0.),
    ];
    let faces = polygons(&[&[1, 2, 3], &[1, 4, 5]]);
    let e = build(positions, &faces, BuildOptions::lenient()).unwrap_err();
    assert_eq!(
        e,
        MeshError::NonManifoldVertex {
            vertex: VertexId(1),
            fans: 2
        }
    );
}

/// `diagnose` keeps going after reporting an unreferenced vertex, and the fan check in `connect` then
/// walks `outgoing(v)` of that vertex, whose `v_halfedge` is `NONE`: an index-out-of-bounds panic in
/// `HalfedgeMesh::next`. Any otherwise valid mesh with an unused vertex triggers it, and so does
/// `darts info` on such a file.
#[test]
fn diagnose_does_not_panic_on_an_unreferenced_vertex() {
    let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(0., 1., 0.), p(5., 5., 5.)];
    let faces = polygons(&[&[0, 1, 2]]);
    let found = catch_unwind(|| diagnose(&positions, &faces)).expect("diagnose panicked");
    assert_eq!(
        found,
        vec![MeshError::UnreferencedVertex {
            vertex: VertexId(3)
        }]
    );
    for path in bad_files() {
        let diagnosed = catch_unwind(AssertUnwindSafe(|| {
            read_mesh_file(&path).map(|f| diagnose(&f.positions, &f.faces).len())
        }));
        assert!(diagnosed.is_ok(), "{}: diagnose panicked", path.display());
    }
}

/// The cactus mesh and its `.sel`, and an empty temporary folder for the outputs.
fn cactus_and_folder() -> (PathBuf, PathBuf, tempfile::TempDir) {
    let mesh = repo("data/cgal_arap/cactus.off");
    let sel = repo("data/cgal_arap/cactus.sel");
    (mesh, sel, tempfile::tempdir().unwrap())
}

/// `darts deform MESH --handles SEL --iters 2 -o OBJ --png PNG`.
fn deform_with_png(mesh: &Path, sel: &Path, obj: &Path, png: &Path) -> (bool, String) {
    darts_cli(cli_args![
        "deform",
        mesh,
        "--handles",
        sel,
        "--iters",
        "2",
        "-o",
        obj,
        "--png",
        png
    ])
}

#[test]
fn a_failed_command_leaves_none_of_its_outputs() {
    let (mesh, sel, dir) = cactus_and_folder();
    let d = dir.path();
    let (l, m) = (d.join("L.mtx"), d.join("M.mtx"));
    let missing = d.join("bad/dir/M.mtx");
    // A missing folder is made for the output, and removed again when the command fails: here
    // L.mtx is a folder, so its rename fails after M.mtx was staged in bad/dir.
    std::fs::create_dir(&l).unwrap();
    std::fs::write(l.join("keep"), b"").unwrap();
    let (ok, err) = darts_cli(cli_args!["laplacian", mesh, "-o", l, "--mass", missing]);
    assert!(!ok && err.contains("L.mtx"), "{err}");
    assert_eq!(listing(d), ["L.mtx"]);
    std::fs::remove_dir_all(&l).unwrap();
    // A folder where M.mtx should go: the write fails after L was staged; L does not appear.
    std::fs::create_dir(&m).unwrap();
    let (ok, err) = darts_cli(cli_args!["laplacian", mesh, "-o", l, "--mass", m]);
    assert!(!ok && err.contains("M.mtx"), "{err}");
    assert_eq!(listing(d), ["M.mtx"]);
    // deform: a PNG that cannot be written leaves no OBJ.
    let obj = d.join("out.obj");
    let png = d.join("x.png");
    std::fs::create_dir(&png).unwrap();
    let (ok, err) = deform_with_png(&mesh, &sel, &obj, &png);
    assert!(!ok && err.contains("x.png"), "{err}");
    assert_eq!(listing(d), ["M.mtx", "x.png"]);
    // A PNG whose folder is a file is refused before any work.
    std::fs::write(d.join("file"), b"").unwrap();
    let (ok, err) = deform_with_png(&mesh, &sel, &obj, &d.join("file/x.png"));
    assert!(!ok && err.contains("is a file, not a folder"), "{err}");
    assert_eq!(listing(d), ["M.mtx", "file", "x.png"]);
}

#[test]
fn one_file_given_as_two_outputs_is_refused_before_any_work() {
    let (mesh, sel, dir) = cactus_and_folder();
    let d = dir.path();
    let x = d.join("X.mtx");
    for same in [x.clone(), d.join(".").join("X.mtx")] {
        let (ok, err) = darts_cli(cli_args!["laplacian", mesh, "-o", x, "--mass", same]);
        assert!(
            !ok && err
                .contains("given as both -o/--output and --mass; every output needs its own file"),
            "{err}"
        );
        assert!(listing(d).is_empty(), "{:?}", listing(d));
    }
    let out = d.join("out.png");
    let (ok, err) = deform_with_png(&mesh, &sel, &out, &out);
    assert!(
        !ok && err.contains("given as both -o/--output and --png"),
        "{err}"
    );
    assert!(listing(d).is_empty(), "{:?}", listing(d));
    // The library refuses the same file twice as well.
    let (a, b): (darts::io::atomic::Fill, darts::io::atomic::Fill) =
        (Box::new(|_| Ok(())), Box::new(|_| Ok(())));
    match darts::io::atomic::write_atomic_all(vec![(&x, a), (&x, b)]) {
        Err(e @ FileError::SameOutput { .. }) => {
            assert!(
                e.to_string()
                    .contains("given as both output 1 and output 2"),
                "{e}"
            )
        }
        other => panic!("expected SameOutput, got {other:?}"),
    }
    assert!(listing(d).is_empty(), "{:?}", listing(d));
}

#[test]
fn numeric_options_out_of_range_are_refused_naming_the_option() {
    let (mesh, sel, dir) = cactus_and_folder();
    let obj = dir.path().join("out.obj");
    // `--opt=value`, so that negative values are values.
    let deform = |opt: &str, value: &str| {
        let arg = format!("{opt}={value}");
        darts_cli(cli_args!["deform", mesh, "--handles", sel, "-o", obj, arg])
    };
    for (opt, value, why) in [
        ("--anderson", "99999999999", "out of range: use 1 to 64"),
        ("--anderson", "0", "out of range: use 1 to 64"),
        ("--lbfgs", "99999999999", "out of range: use 1 to 64"),
        (
            "--lbfgs",
            "18446744073709551616",
            "out of range: use 1 to 64",
        ),
        ("--iters", "99999999999", "out of range: use 0 to 1000000"),
        ("--tol", "nan", "out of range: must be finite and >= 0"),
        ("--tol", "-1", "out of range: must be finite and >= 0"),
        ("--tol", "inf", "out of range: must be finite and >= 0"),
    ] {
        let (ok, err) = deform(opt, value);
        assert!(!ok, "{opt} {value} was accepted");
        assert!(
            err.contains(&format!("invalid value '{value}' for '{opt} <")) && err.contains(why),
            "{opt} {value}: {err}"
        );
    }
    let lines = repo("data/templates/skirt.json");
    let fit = |opt: &str, value: &str| {
        let arg = format!("{opt}={value}");
        darts_cli(cli_args![
            "fit",
            "--category",
            "skirt",
            "--lines",
            lines,
            "-o",
            dir.path(),
            arg
        ])
    };
    for (opt, value, why) in [
        ("--anderson", "99999999999", "out of range: use 0 to 64"),
        ("--iters", "-3", "is not a non-negative integer"),
        (
            "--handle-weight",
            "0",
            "out of range: must be finite and > 0",
        ),
        (
            "--fit-weight",
            "-1e-3",
            "out of range: must be finite and >= 0",
        ),
        (
            "--clearance",
            "1e999",
            "out of range: must be finite and >= 0",
        ),
    ] {
        let (ok, err) = fit(opt, value);
        assert!(!ok, "fit {opt} {value} was accepted");
        assert!(
            err.contains(&format!("for '{opt} <")) && err.contains(why),
            "fit {opt} {value}: {err}"
        );
    }
    let (ok, err) = darts_cli(cli_args!["eval-fit", "--samples", "0"]);
    assert!(
        !ok && err.contains("'--samples <SAMPLES>': out of range: use 1 to 10000000"),
        "{err}"
    );
    let (ok, err) = darts_cli(cli_args!["eval-fit", "--scan-elevations", "0,91"]);
    assert!(
        !ok && err.contains("'--scan-elevations <SCAN_ELEVATIONS>'"),
        "{err}"
    );
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn info_exits_non_zero_on_a_mesh_with_problems_and_reports_them_either_way() {
    let run = |path: &Path, json: bool| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_darts"));
        cmd.arg("info").arg(path);
        if json {
            cmd.arg("--json");
        }
        cmd.output().unwrap()
    };
    for json in [false, true] {
        let bad = run(&bad("non_manifold_edge.obj"), json);
        let stderr = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success(), "exit 0 on a non-manifold mesh");
        assert!(
            stderr.contains("the mesh has 1 problem (listed above)"),
            "{stderr}"
        );
        assert!(
            !bad.stdout.is_empty(),
            "the report is printed before the error"
        );
        let good = run(&repo("data/cgal_arap/cactus.off"), json);
        assert!(
            good.status.success(),
            "{}",
            String::from_utf8_lossy(&good.stderr)
        );
    }
}

/// Every error about a target-line file's content names the file: a line of one point, a line
/// the template lacks, a line given twice, a syntax error (with its line number).
#[test]
fn target_line_errors_name_the_file() {
    use darts::fit::{fit_files, FitFiles, FitOptions};
    use darts::template::{Category, Template};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let skirt = Template::load(&repo("data/templates"), Category::Skirt).unwrap();
    let line = |name: &str, points: &[darts::math::Vec3]| {
        serde_json::json!({
            "name": name,
            "points": points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
            "closed": true,
        })
    };
    let (waist, hem) = (&skirt.lines[0], &skirt.lines[1]);
    let cases = [
        (
            "one_point.json",
            serde_json::json!({"lines": [line(&waist.name, &waist.points), line(&hem.name, &hem.points[..1])]}).to_string(),
            format!("{}: 1 points, at least 3 needed", hem.name),
        ),
        (
            "unknown.json",
            serde_json::json!({"lines": [line("collar", &waist.points)]}).to_string(),
            "target line \"collar\" is not a feature line of the skirt template".to_string(),
        ),
        (
            "twice.json",
            serde_json::json!({"lines": [line(&waist.name, &waist.points), line(&waist.name, &waist.points)]}).to_string(),
            format!("target line {:?} is given twice", waist.name),
        ),
        (
            "syntax.json",
            "{\"lines\": [\n  {\"name\": \"waist\",\n   \"points\": [[0, 1, 2],,]}]}".to_string(),
            ":3: ".to_string(),
        ),
    ];
    for (name, text, want) in cases {
        let path = d.join(name);
        std::fs::write(&path, text).unwrap();
        let files = FitFiles::new(
            Category::Skirt,
            repo("data/templates"),
            path.clone(),
            repo("data/makehuman/body_apose.obj"),
            d.join("out"),
        );
        let options = FitOptions {
            max_iterations: 2,
            ..FitOptions::default()
        };
        let msg = match fit_files(&files, &options, None) {
            Ok(_) => panic!("{name} was fitted"),
            Err(e) => e.to_string(),
        };
        assert!(
            msg.starts_with(&path.display().to_string()) && msg.contains(&want),
            "{name}: {want:?} not in {msg:?}"
        );
        assert!(!d.join("out").exists());
    }
}
