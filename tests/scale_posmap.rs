//! The body side of SCALE, as a specification: the bundled body's UV layout, its positional maps at
//! 32, 64 and 128, the per-patch local frames in both conventions, adaptive upsampling, and the
//! typed errors of bad input.
#![cfg(feature = "nets")]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use darts::io::FileError;
use darts::math::Vec3;
use darts::mesh::{FaceId, TriMesh, VertexId};
use darts::nets::scale::*;
use darts::nets::NetsError;
use nalgebra::{Matrix3, Rotation3};
use proptest::prelude::*;

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data").join(p)
}

/// The A-pose body, read once.
fn body() -> &'static TriMesh {
    static BODY: OnceLock<TriMesh> = OnceLock::new();
    BODY.get_or_init(|| {
        darts::io::read_trimesh(&data("makehuman/body_apose.obj")).expect("bundled body")
    })
}

/// The body's MakeHuman UV layout, read once.
fn layout() -> &'static UvLayout {
    static LAYOUT: OnceLock<UvLayout> = OnceLock::new();
    LAYOUT.get_or_init(|| {
        UvLayout::from_obj(&data("makehuman/body_apose_uv.obj"), body()).expect("bundled layout")
    })
}

/// The raster at 32, 64 or 128, made once each.
fn raster(r: usize) -> &'static UvRaster {
    static R: [OnceLock<UvRaster>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let slot = match r {
        32 => &R[0],
        64 => &R[1],
        128 => &R[2],
        _ => unreachable!("only 32, 64 and 128 are cached"),
    };
    slot.get_or_init(|| UvRaster::new(layout(), r).expect("raster"))
}

fn rest() -> &'static [Vec3] {
    body().positions.as_slice()
}

/// A rotation about a skew axis and a translation, applied to every point.
fn rigid() -> (Rotation3<f64>, Vec3) {
    let axis = nalgebra::Unit::new_normalize(Vec3::new(0.3, -1.0, 0.5));
    (
        Rotation3::from_axis_angle(&axis, 0.9),
        Vec3::new(1.5, -2.0, 0.25),
    )
}

fn moved(points: &[Vec3]) -> Vec<Vec3> {
    let (rot, t) = rigid();
    points.iter().map(|p| rot * p + t).collect()
}

// ---------------------------------------------------------------- the layout

#[test]
fn bundled_layout_covers_every_body_face_inside_the_unit_square() {
    let l = layout();
    assert_eq!(l.n_faces(), body().n_faces());
    assert_eq!(l.n_vertices(), body().n_vertices());
    assert_eq!(l.triangles(), body().connectivity.triangles().as_slice());
    for t in l.corner_uvs() {
        for c in t {
            assert!(
                (0.0..=1.0).contains(&c[0]) && (0.0..=1.0).contains(&c[1]),
                "{c:?}"
            );
        }
    }
    assert_eq!(l.face_uv(FaceId(0)), l.corner_uvs()[0]);
}

// ---------------------------------------------------------------- the raster

#[test]
fn valid_pixel_counts_of_the_bundled_body() {
    let layout = layout();
    let start = std::time::Instant::now();
    let r128 = UvRaster::new(layout, 128).unwrap();
    eprintln!("UvRaster::new at 128: {:?}", start.elapsed());
    assert_eq!(r128.n_patches(), 10_230);
    assert_eq!(raster(32).n_patches(), 637);
    assert_eq!(raster(64).n_patches(), 2_553);
    assert_eq!(raster(128).n_patches(), 10_230);
    assert_eq!(r128, *raster(128), "deterministic");
    assert_eq!(raster(64).resolution(), 64);
}

#[test]
fn pixels_are_row_major_with_barycentrics_in_the_unit_simplex() {
    for r in [32, 64, 128] {
        let ras = raster(r);
        let flat = ras.flat_indices();
        assert_eq!(flat.len(), ras.n_patches());
        assert!(flat.windows(2).all(|w| w[0] < w[1]), "strictly row-major");
        for (px, &i) in ras.pixels().iter().zip(&flat) {
            assert_eq!(i, px.row * r + px.col);
            assert!(px.row < r && px.col < r);
            assert!(px.bary.iter().all(|b| (0.0..=1.0).contains(b)), "{px:?}");
            assert!((px.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{px:?}");
        }
    }
}

#[test]
fn barycentrics_locate_the_pixel_centre_in_its_face_uv_triangle() {
    // u = (col + 0.5) / R, v = 1 - (row + 0.5) / R.
    let r = 64;
    for px in raster(r).pixels() {
        let t = layout().face_uv(px.face);
        let at = |k: usize| (0..3).map(|c| px.bary[c] * t[c][k]).sum::<f64>();
        let (u, v) = (
            (px.col as f64 + 0.5) / r as f64,
            1.0 - (px.row as f64 + 0.5) / r as f64,
        );
        assert!(
            (at(0) - u).abs() < 1e-12 && (at(1) - v).abs() < 1e-12,
            "{px:?}"
        );
    }
}

#[test]
fn uv_coords_are_row_then_column_over_r_minus_one() {
    let ras = raster(32);
    let uv = ras.uv_coords();
    assert_eq!(uv.len(), ras.n_patches());
    for (px, c) in ras.pixels().iter().zip(&uv) {
        assert_eq!(*c, [px.row as f32 / 31.0, px.col as f32 / 31.0]);
    }
}

#[test]
fn rest_posmap_points_lie_on_their_faces() {
    let ras = raster(64);
    let map = ras.posmap(rest()).unwrap();
    assert_eq!(map.resolution, 64);
    assert_eq!(map.image.len(), 64 * 64);
    assert_eq!(map.points.len(), ras.n_patches());
    let p = rest();
    for (px, q) in ras.pixels().iter().zip(&map.points) {
        let [a, b, c] = body().connectivity.face_vertices(px.face);
        let (pa, pb, pc) = (p[a.idx()], p[b.idx()], p[c.idx()]);
        let n = (pb - pa).cross(&(pc - pa)).normalize();
        assert!(
            (q - pa).dot(&n).abs() < 1e-12,
            "off the plane of {}",
            px.face
        );
        // Inside: every sub-triangle has the face's orientation.
        for (x, y) in [(pa, pb), (pb, pc), (pc, pa)] {
            assert!(
                (y - x).cross(&(q - x)).dot(&n) >= -1e-12,
                "outside {}",
                px.face
            );
        }
    }
    // The image holds the points at their pixels and zero elsewhere.
    let mut expected = vec![[0f32; 3]; 64 * 64];
    for (i, q) in ras.flat_indices().into_iter().zip(&map.points) {
        expected[i] = [q.x as f32, q.y as f32, q.z as f32];
    }
    assert_eq!(map.image, expected);
}

#[test]
fn posmap_of_a_rigidly_moved_body_is_the_moved_posmap() {
    let ras = raster(32);
    let at_rest = ras.posmap(rest()).unwrap();
    let after = ras.posmap(&moved(rest())).unwrap();
    for (a, b) in moved(&at_rest.points).iter().zip(&after.points) {
        assert!((a - b).norm() < 1e-9, "{a} vs {b}");
    }
}

// ---------------------------------------------------------------- local frames

#[test]
fn unit_edge_frames_are_right_handed_with_unit_columns() {
    let ras = raster(32);
    let frames = pixel_frames(ras, rest(), FrameConvention::UnitEdges).unwrap();
    assert_eq!(frames.len(), ras.n_patches());
    assert_eq!(FrameConvention::default(), FrameConvention::UnitEdges);
    for (px, t) in ras.pixels().iter().zip(&frames) {
        let [a, b, c] = body().connectivity.face_vertices(px.face);
        let (pa, pb, pc) = (rest()[a.idx()], rest()[b.idx()], rest()[c.idx()]);
        let (e1, e2) = ((pb - pa).normalize(), (pc - pa).normalize());
        assert!((t.column(0) - e1).norm() < 1e-12 && (t.column(1) - e2).norm() < 1e-12);
        for k in 0..3 {
            assert!((t.column(k).norm() - 1.0).abs() < 1e-12);
        }
        assert!(t.column(2).dot(&t.column(0)).abs() < 1e-12);
        assert!(t.column(2).dot(&t.column(1)).abs() < 1e-12);
        assert!(t.determinant() > 0.0, "left-handed on {}", px.face);
    }
}

#[test]
fn official_frames_are_raw_edges_and_a_normal_scaled_by_the_mean_edge() {
    let ras = raster(32);
    let frames = pixel_frames(ras, rest(), FrameConvention::Official).unwrap();
    let edges: Vec<(Vec3, Vec3)> = ras
        .pixels()
        .iter()
        .map(|px| {
            let [a, b, c] = body().connectivity.face_vertices(px.face);
            let pa = rest()[a.idx()];
            (rest()[b.idx()] - pa, rest()[c.idx()] - pa)
        })
        .collect();
    let s = edges
        .iter()
        .map(|(u, v)| (u.norm() + v.norm()) / 2.0)
        .sum::<f64>()
        / edges.len() as f64;
    for ((u, v), t) in edges.iter().zip(&frames) {
        assert!((t.column(0) - u).norm() < 1e-12 && (t.column(1) - v).norm() < 1e-12);
        let w = u.cross(v).normalize() * s;
        assert!((t.column(2) - w).norm() < 1e-12 * s);
        assert!(t.determinant() > 0.0);
    }
}

#[test]
fn frames_turn_with_a_rigid_motion() {
    let ras = raster(32);
    let (rot, _) = rigid();
    let after = moved(rest());
    for convention in [FrameConvention::UnitEdges, FrameConvention::Official] {
        let a = pixel_frames(ras, rest(), convention).unwrap();
        let b = pixel_frames(ras, &after, convention).unwrap();
        for (x, y) in a.iter().zip(&b) {
            let turned: Matrix3<f64> = rot.matrix() * x;
            assert!((turned - y).norm() < 1e-9 * (1.0 + x.norm()));
            assert!(y.determinant() > 0.0);
        }
    }
}

// ---------------------------------------------------------------- bad input

#[test]
fn bad_resolutions_are_refused() {
    for r in [0, 16, 48, 100, 1024] {
        match UvRaster::new(layout(), r) {
            Err(NetsError::Resolution(got)) => assert_eq!(got, r),
            other => panic!("resolution {r}: {other:?}"),
        }
    }
}

#[test]
fn bad_positions_are_refused_naming_the_vertex() {
    let ras = raster(32);
    let n = rest().len();
    let short = &rest()[..n - 1];
    assert!(matches!(
        ras.posmap(short),
        Err(NetsError::VertexCount { expected, got }) if expected == n && got == n - 1
    ));
    assert!(matches!(
        pixel_frames(ras, short, FrameConvention::UnitEdges),
        Err(NetsError::VertexCount { .. })
    ));
    let mut nan = rest().to_vec();
    nan[7].y = f64::NAN;
    nan[9].x = f64::INFINITY;
    for result in [
        ras.posmap(&nan).map(|_| ()),
        pixel_frames(ras, &nan, FrameConvention::Official).map(|_| ()),
    ] {
        match result {
            Err(NetsError::NonFinitePosition { vertex, axis }) => {
                assert_eq!((vertex, axis), (VertexId(7), 1))
            }
            other => panic!("{other:?}"),
        }
    }
}

/// A quad body split along its shorter diagonal 1-3: faces (0, 1, 3) and (1, 2, 3).
fn quad() -> TriMesh {
    let p = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.5, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    TriMesh::from_triangles(p, &[[0, 1, 3], [1, 2, 3]]).unwrap()
}

const QUAD_V: &str = "v 0 0 0\nv 1 0 0\nv 1.5 1 0\nv 0 1 0\n";
const QUAD_VT: &str = "vt 0.1 0.1\nvt 0.9 0.1\nvt 0.9 0.9\nvt 0.1 0.9\n";

/// Reads `text` as the layout of [`quad`] from a file in a temporary directory.
fn quad_layout(text: &str) -> Result<UvLayout, NetsError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("quad.obj");
    std::fs::write(&path, text).unwrap();
    UvLayout::from_obj(&path, &quad())
}

#[test]
fn a_hand_written_layout_maps_uvs_to_the_body_corners_from_any_starting_corner() {
    let expected = vec![
        [[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]],
        [[0.9, 0.1], [0.9, 0.9], [0.1, 0.9]],
    ];
    let l = quad_layout(&format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3 4/4\n")).unwrap();
    assert_eq!(l.corner_uvs(), expected.as_slice());
    let l = quad_layout(&format!("{QUAD_V}{QUAD_VT}f 2/2/1 3/3/1 4/4/1 1/1/1\n")).unwrap();
    assert_eq!(l.corner_uvs(), expected.as_slice());
    let l2 = UvLayout::from_corner_uvs(expected.clone(), &quad()).unwrap();
    assert_eq!(l, l2);
}

#[test]
fn hostile_layout_files_give_typed_errors() {
    let bad_layout = |text: String, line: Option<usize>| match quad_layout(&text) {
        Err(NetsError::UvLayout { line: got, .. }) => assert_eq!(got, line, "{text}"),
        other => panic!("{text}: {other:?}"),
    };
    // A vt index out of range is a parse error with its line.
    match quad_layout(&format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/9 4/4\n")) {
        Err(NetsError::File(FileError::Parse { line, .. })) => assert_eq!(line, 9),
        other => panic!("{other:?}"),
    }
    // A vertex index past the file's vertices, and one no 32-bit id holds.
    bad_layout(format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3 5/4\n"), Some(9));
    assert!(matches!(
        quad_layout(format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3 99999999999/4\n").as_str()),
        Err(NetsError::File(FileError::Mesh { .. }))
    ));
    // No vt at all, a NaN vt, another vertex count, a moved vertex.
    bad_layout(format!("{QUAD_V}{QUAD_VT}f 1 2 3 4\n"), Some(9));
    bad_layout(
        format!("{QUAD_V}vt nan 0.1\nvt 0.9 0.1\nvt 0.9 0.9\nvt 0.1 0.9\nf 1/1 2/2 3/3 4/4\n"),
        Some(9),
    );
    bad_layout(
        format!("{QUAD_V}v 5 5 5\n{QUAD_VT}f 1/1 2/2 3/3 4/4\n"),
        None,
    );
    bad_layout(
        format!("v 0 0 0\nv 1 0 0\nv 1.5 1 1e-6\nv 0 1 0\n{QUAD_VT}f 1/1 2/2 3/3 4/4\n"),
        Some(3),
    );
    // A triangle that is no body face; a body face left without a triangle; a repeated one.
    bad_layout(format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3\n"), Some(9));
    bad_layout(format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 4/4\n"), None);
    bad_layout(
        format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3 4/4\nf 1/1 2/2 4/4\n"),
        Some(10),
    );
    // A malformed vertex line, and no file at all.
    assert!(matches!(
        quad_layout("v 0 0\n"),
        Err(NetsError::File(FileError::Parse { line: 1, .. }))
    ));
    assert!(matches!(
        UvLayout::from_obj(Path::new("/nonexistent/layout.obj"), &quad()),
        Err(NetsError::File(FileError::Io { .. }))
    ));
}

#[test]
fn bad_corner_uvs_are_refused() {
    assert!(matches!(
        UvLayout::from_corner_uvs(vec![[[0.0; 2]; 3]], &quad()),
        Err(NetsError::Shape { .. })
    ));
    let mut uv = vec![[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]; 2];
    uv[1][2][0] = f64::NAN;
    assert!(matches!(
        UvLayout::from_corner_uvs(uv, &quad()),
        Err(NetsError::UvLayout { .. })
    ));
}

#[test]
fn a_collapsed_face_has_no_frame() {
    // The quad's UVs fill the unit square, so a 32 x 32 raster covers both faces.
    let uv = vec![
        [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    ];
    let layout = UvLayout::from_corner_uvs(uv, &quad()).unwrap();
    let ras = UvRaster::new(&layout, 32).unwrap();
    assert_eq!(ras.n_patches(), 32 * 32);
    let mut p = quad().positions.into_inner();
    p[2] = p[1]; // face f1 = (1, 2, 3) loses an edge
    for convention in [FrameConvention::UnitEdges, FrameConvention::Official] {
        match pixel_frames(&ras, &p, convention) {
            Err(NetsError::DegenerateFace { face }) => assert_eq!(face, FaceId(1)),
            other => panic!("{other:?}"),
        }
    }
    p[2] = Vec3::new(2.0, 0.0, 0.0); // f1 = (1, 2, 3) is a triangle again
    assert!(pixel_frames(&ras, &p, FrameConvention::UnitEdges).is_ok());
    p[3] = Vec3::new(3.0, 0.0, 0.0); // every corner on the x axis: zero normals, f0's pixels first
    assert!(matches!(
        pixel_frames(&ras, &p, FrameConvention::Official),
        Err(NetsError::DegenerateFace { face }) if face == FaceId(0)
    ));
}

// ---------------------------------------------------------------- adaptive upsampling

#[test]
fn regular_grid_is_p_major_with_end_points() {
    let g = regular_grid(4);
    assert_eq!(g.len(), 16);
    assert_eq!(g[0], [0.0, 0.0]);
    assert_eq!(g[1], [0.0, 1.0 / 3.0]);
    assert_eq!(g[4], [1.0 / 3.0, 0.0]);
    assert_eq!(g[15], [1.0, 1.0]);
    assert_eq!(regular_grid(1), vec![[0.5, 0.5]]);
    assert!(regular_grid(0).is_empty());
}

#[test]
fn patch_samples_are_the_grid_on_squares_and_spread_otherwise() {
    assert_eq!(patch_samples(16), regular_grid(4));
    assert_eq!(patch_samples(1), vec![[0.5, 0.5]]);
    assert!(patch_samples(0).is_empty());
    for n in [2, 3, 5, 7, 10, 23, 50] {
        let s = patch_samples(n);
        assert_eq!(s.len(), n);
        assert_eq!(s, patch_samples(n), "deterministic");
        assert!(s.iter().flatten().all(|x| (0.0..=1.0).contains(x)));
        for (i, a) in s.iter().enumerate() {
            for b in &s[..i] {
                assert!(a != b, "{n}: repeated {a:?}");
            }
        }
    }
    assert_eq!(patch_samples(2), vec![[0.5, 1.0 / 3.0], [0.25, 2.0 / 3.0]]);
}

#[test]
fn patch_areas_sum_the_grid_triangles() {
    let grid = regular_grid(4);
    // Patch 0: the unit square scaled by 2 in the x-y plane (area 4); patch 1: the unit square in
    // the x-z plane (area 1).
    let mut points: Vec<Vec3> = grid
        .iter()
        .map(|g| Vec3::new(2.0 * g[0] as f64, 2.0 * g[1] as f64, 0.0))
        .collect();
    points.extend(
        grid.iter()
            .map(|g| Vec3::new(g[1] as f64, 0.0, g[0] as f64)),
    );
    let areas = patch_areas(&points, 4).unwrap();
    assert_eq!(areas.len(), 2);
    assert!(
        (areas[0] - 4.0).abs() < 1e-6 && (areas[1] - 1.0).abs() < 1e-6,
        "{areas:?}"
    );
    assert!(matches!(
        patch_areas(&points[..20], 4),
        Err(NetsError::Shape { .. })
    ));
    assert!(matches!(
        patch_areas(&points, 1),
        Err(NetsError::Invalid(_))
    ));
    points[3].z = f64::NAN;
    assert!(matches!(
        patch_areas(&points, 4),
        Err(NetsError::Invalid(_))
    ));
}

#[test]
fn grid_triangles_across_two_labels_are_no_area_of_the_patch() {
    let grid = regular_grid(4);
    // One patch, the unit square: its left half (columns 0-1) on label 0, the rest on label 1.
    let points: Vec<Vec3> = grid
        .iter()
        .map(|g| Vec3::new(g[1] as f64, g[0] as f64, 0.0))
        .collect();
    let one = vec![5u32; 16];
    let split: Vec<u32> = (0..16).map(|i| u32::from(i % 4 >= 2)).collect();
    let all = patch_areas(&points, 4).unwrap()[0];
    assert_eq!(patch_areas_within_labels(&points, 4, &one).unwrap()[0], all);
    // The grid has its end points (three columns of cells): the middle column joins the two
    // labels, so two of three remain (f32 grid coordinates: 1e-6).
    let got = patch_areas_within_labels(&points, 4, &split).unwrap()[0];
    assert!((all - 1.0).abs() < 1e-6, "{all}");
    assert!((got - 2.0 / 3.0).abs() < 1e-6, "{got} of {all}");
    assert!(matches!(
        patch_areas_within_labels(&points, 4, &one[..15]),
        Err(NetsError::Shape { .. })
    ));
}

#[test]
fn charts_join_faces_across_edges_whose_uvs_agree() {
    // The quad's two faces share the edge 1-3: one chart when its UVs agree on both sides...
    let joined = UvLayout::from_corner_uvs(
        vec![
            [[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]],
            [[0.9, 0.1], [0.9, 0.9], [0.1, 0.9]],
        ],
        &quad(),
    )
    .unwrap();
    assert_eq!(joined.charts(), vec![0, 0]);
    // ... and two when the second face sits elsewhere in UV (a seam along 1-3).
    let seam = UvLayout::from_corner_uvs(
        vec![
            [[0.1, 0.1], [0.4, 0.1], [0.1, 0.4]],
            [[0.6, 0.6], [0.9, 0.9], [0.6, 0.9]],
        ],
        &quad(),
    )
    .unwrap();
    assert_eq!(seam.charts(), vec![0, 1]);
    let ras = UvRaster::new(&seam, 32).unwrap();
    assert_eq!((ras.chart(FaceId(0)), ras.chart(FaceId(1))), (0, 1));
}

#[test]
fn the_bundled_layout_is_a_few_charts_each_joined_across_its_shared_uv_edges() {
    let charts = layout().charts();
    assert_eq!(charts.len(), body().n_faces());
    let n = *charts.iter().max().unwrap() as usize + 1;
    assert!((2..200).contains(&n), "{n} charts");
    // Numbered by their lowest face: the first face of each new chart comes in order.
    let mut seen = 0;
    for &c in &charts {
        assert!(c as usize <= seen);
        if c as usize == seen {
            seen += 1;
        }
    }
    // Every body edge whose two faces give its ends the same UVs joins one chart.
    let tri = layout().triangles();
    let uv = layout().corner_uvs();
    type Side = (usize, [[f64; 2]; 2]);
    let mut sides: std::collections::HashMap<(u32, u32), Vec<Side>> = Default::default();
    for (f, t) in tri.iter().enumerate() {
        for c in 0..3 {
            let d = (c + 1) % 3;
            let (a, b) = (t[c].0, t[d].0);
            let ends = if a < b {
                [uv[f][c], uv[f][d]]
            } else {
                [uv[f][d], uv[f][c]]
            };
            sides
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push((f, ends));
        }
    }
    let (mut joined, mut seams) = (0, 0);
    for faces in sides.values().filter(|s| s.len() == 2) {
        let ((f, e), (g, h)) = (faces[0], faces[1]);
        if e == h {
            assert_eq!(charts[f], charts[g], "faces {f} and {g}");
            joined += 1;
        } else {
            seams += 1;
        }
    }
    assert!(
        joined > 10 * seams && seams > 0,
        "{joined} joined, {seams} seams"
    );
}

#[test]
fn adaptive_counts_refuse_bad_areas() {
    for (areas, index) in [
        (vec![1.0, f64::NAN], 1),
        (vec![-1.0, 2.0], 0),
        (vec![1.0, f64::INFINITY], 1),
    ] {
        match adaptive_counts(&areas, 10) {
            Err(NetsError::PatchArea { index: got, .. }) => assert_eq!(got, index),
            other => panic!("{areas:?}: {other:?}"),
        }
    }
    assert!(matches!(
        adaptive_counts(&[0.0, 0.0], 10),
        Err(NetsError::Invalid(_))
    ));
    assert!(matches!(
        adaptive_counts(&[], 10),
        Err(NetsError::Invalid(_))
    ));
    assert_eq!(
        adaptive_counts(&[1.0, 1.0, 1.0], 4).unwrap(),
        vec![2, 1, 1],
        "ties: the lower index"
    );
    assert_eq!(adaptive_counts(&[1.0, 3.0], 8).unwrap(), vec![2, 6]);
    assert_eq!(
        adaptive_counts(&[0.0, 1e-300, 1e300], 3).unwrap(),
        vec![0, 0, 3]
    );
}

#[test]
fn adaptive_counts_of_the_body_patches_fit_the_budget() {
    // The areas of the 64 x 64 pixels' faces stand in for decoded patch areas.
    let ras = raster(64);
    let p = rest();
    let areas: Vec<f64> = ras
        .pixels()
        .iter()
        .map(|px| {
            let [a, b, c] = body().connectivity.face_vertices(px.face);
            0.5 * (p[b.idx()] - p[a.idx()])
                .cross(&(p[c.idx()] - p[a.idx()]))
                .norm()
        })
        .collect();
    let counts = adaptive_counts(&areas, 10_192).unwrap();
    assert_eq!(counts.iter().sum::<usize>(), 10_192);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn adaptive_counts_sum_exactly_are_proportional_and_monotone(
        areas in prop::collection::vec(prop_oneof![Just(0.0), 0.0..10.0f64, 1e-6..1e-3f64], 1..60),
        total in 0usize..5000,
    ) {
        prop_assume!(areas.iter().any(|&a| a > 0.0));
        let counts = adaptive_counts(&areas, total).unwrap();
        prop_assert_eq!(counts.len(), areas.len());
        prop_assert_eq!(counts.iter().sum::<usize>(), total);
        let sum: f64 = areas.iter().sum();
        for (k, (&a, &n)) in areas.iter().zip(&counts).enumerate() {
            let quota = total as f64 * a / sum;
            prop_assert!((n as f64 - quota).abs() < 1.0 + 1e-9, "patch {}: {} for quota {}", k, n, quota);
        }
        for i in 0..areas.len() {
            for j in 0..areas.len() {
                if areas[i] > areas[j] {
                    prop_assert!(counts[i] >= counts[j], "{} > {} but {} < {}", areas[i], areas[j], counts[i], counts[j]);
                }
            }
        }
        prop_assert_eq!(adaptive_counts(&areas, total).unwrap(), counts, "deterministic");
    }
}

// ---------------------------------------------------------------- points inside a patch

#[test]
fn a_patch_point_at_its_centre_is_the_pixels_own_face_and_point() {
    for r in [32, 64] {
        let ras = raster(r);
        for (k, px) in ras.pixels().iter().enumerate() {
            assert_eq!(
                ras.surface_point(k, [0.5, 0.5]),
                (px.face, px.bary),
                "{px:?}"
            );
        }
    }
}

#[test]
fn patch_uvs_run_down_the_rows_then_along_the_columns_over_the_pixel() {
    let ras = raster(32);
    let (k, px) = (100, ras.pixels()[100]);
    let [u0, v0] = ras.patch_uv(k, [0.0, 0.0]);
    let [u1, v1] = ras.patch_uv(k, [1.0, 1.0]);
    assert_eq!([u0, v0], [px.col as f64 / 32.0, 1.0 - px.row as f64 / 32.0]);
    assert_eq!(
        [u1, v1],
        [(px.col + 1) as f64 / 32.0, 1.0 - (px.row + 1) as f64 / 32.0]
    );
    // p moves down (v decreases) and leaves u alone; q moves along u.
    let [u, v] = ras.patch_uv(k, [0.25, 0.0]);
    assert_eq!((u, v), (u0, v0 - 0.25 / 32.0));
    let [u, v] = ras.patch_uv(k, [0.0, 0.75]);
    assert_eq!((u, v), (u0 + 0.75 / 32.0, v0));
}

/// The squared UV distance from `p` to the triangle `t` and whether `p` is inside, by brute force
/// (the point is inside when it is on the same side of all three edges).
fn uv_distance2(t: &[[f64; 2]; 3], p: [f64; 2]) -> f64 {
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    let s = [
        cross(t[0], t[1], p),
        cross(t[1], t[2], p),
        cross(t[2], t[0], p),
    ];
    let area = cross(t[0], t[1], t[2]);
    if area != 0.0 && (s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)) {
        return 0.0;
    }
    (0..3)
        .map(|i| {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let l2 = d[0] * d[0] + d[1] * d[1];
            let s = if l2 > 0.0 {
                (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p[0] - a[0] - s * d[0]).powi(2) + (p[1] - a[1] - s * d[1]).powi(2)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn patch_points_are_found_in_their_uv_triangle_or_at_the_nearest_uv_point() {
    // Every 7th patch at 32, at its corners, edge midpoints and an inner point: the located
    // barycentrics give back the query's UV when a triangle holds it; otherwise the located
    // point is as near as the nearest of all faces (brute force).
    let ras = raster(32);
    let tris = layout().corner_uvs();
    let (mut inside, mut outside) = (0, 0);
    for k in (0..ras.n_patches()).step_by(7) {
        for pq in [
            [0.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [1.0, 0.0],
            [0.5, 0.0],
            [0.2, 0.7],
        ] {
            let uv = ras.patch_uv(k, pq);
            let (face, bary) = ras.surface_point(k, pq);
            assert!(bary.iter().all(|&b| (0.0..=1.0).contains(&b)));
            assert!((bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let t = layout().face_uv(face);
            let at = [0, 1].map(|a| (0..3).map(|c| bary[c] * t[c][a]).sum::<f64>());
            let got = (at[0] - uv[0]).powi(2) + (at[1] - uv[1]).powi(2);
            let best = tris
                .iter()
                .map(|t| uv_distance2(t, uv))
                .fold(f64::INFINITY, f64::min);
            if best == 0.0 {
                inside += 1;
                assert!(got < 1e-24, "patch {k} {pq:?}: {got:e} off its own UV");
                let first = tris
                    .iter()
                    .position(|t| uv_distance2(t, uv) == 0.0)
                    .unwrap();
                assert_eq!(
                    face.idx(),
                    first,
                    "the lowest face holding patch {k} {pq:?}"
                );
            } else {
                outside += 1;
                assert!(
                    (got.sqrt() - best.sqrt()).abs() < 1e-12,
                    "patch {k} {pq:?}: {} vs nearest {}",
                    got.sqrt(),
                    best.sqrt()
                );
            }
        }
    }
    // The pixel squares at the islands' borders reach past them: both cases are exercised.
    assert!(
        inside > 300 && outside > 20,
        "{inside} inside, {outside} outside"
    );
}

#[test]
fn the_locator_takes_points_off_the_layout_to_its_nearest_uv_point() {
    // The quad's layout covers [0.1, 0.9]^2; face 0 is (0, 1, 3), face 1 is (1, 2, 3).
    let l = quad_layout(&format!("{QUAD_V}{QUAD_VT}f 1/1 2/2 3/3 4/4\n")).unwrap();
    let at = UvLocator::new(&l);
    let (f, b) = at.locate([0.0, 0.0]).unwrap();
    assert_eq!((f.idx(), b), (0, [1.0, 0.0, 0.0]), "the corner (0.1, 0.1)");
    let (f, b) = at.locate([0.5, 0.0]).unwrap();
    assert_eq!(f.idx(), 0);
    assert!((b[0] - 0.5).abs() < 1e-12 && (b[1] - 0.5).abs() < 1e-12 && b[2] == 0.0);
    let (f, b) = at.locate([1.0, 0.5]).unwrap();
    assert_eq!(f.idx(), 1, "the right edge belongs to face 1");
    assert!(b[2] < 1e-12 && (b[0] - 0.5).abs() < 1e-12);
    // Inside, the triangle that holds the point.
    assert_eq!(at.locate([0.3, 0.3]).unwrap().0.idx(), 0);
    assert_eq!(at.locate([0.7, 0.7]).unwrap().0.idx(), 1);
    assert!(at.locate([f64::NAN, 0.5]).is_none());
    assert!(
        at.locate([1e300, -1e300]).is_some(),
        "far points still land on the layout"
    );
}
