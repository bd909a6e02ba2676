//! The feature-line regressor's synthetic dataset: the perspective G-buffer renderer on known
//! geometry, and the dataset folder (reproducible, seeded, masks that are the garment, lines that
//! land on it, cameras that round-trip, a split by warp, typed errors for bad files).

#![cfg(feature = "nets")]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use darts::camera::Camera;
use darts::math::Vec3;
use darts::mesh::TriMesh;
use darts::nets::regress::dataset::{
    generate, plan_sample, render_sample, Garments, PoseSpec, RegressDataOptions, RegressDataset,
    MANIFEST_NAME,
};
use darts::nets::shared::Split;
use darts::nets::NetsError;
use darts::render::{render_gbuffer, GBufferMesh, GBufferScene, PointLight};
use darts::template::Category;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// 27 samples of 48 x 48 pixels: every category, 3 warps each with 1 held out, the A-pose and
/// one clip frame.
fn small_options(seed: u64) -> RegressDataOptions {
    RegressDataOptions {
        count: 27,
        size: 48,
        seed,
        poses: vec![PoseSpec::APose, PoseSpec::Clip { count: 1 }],
        warps: 3,
        held_out_warps: 1,
        ..RegressDataOptions::default()
    }
}

/// The small dataset of seed 5, made once (kept in a folder that lives as long as the tests).
fn small_dataset() -> &'static (tempfile::TempDir, RegressDataset) {
    static DATA: OnceLock<(tempfile::TempDir, RegressDataset)> = OnceLock::new();
    DATA.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("data");
        generate(root(), &small_options(5), &out, None).expect("the small dataset generates");
        let data = RegressDataset::load(&out).expect("the small dataset loads");
        (dir, data)
    })
}

/// Every file under `dir`, relative, with its bytes, sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_path_buf();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Where pixel centres fall in a projected triangle: `Some(true)` inside, `Some(false)` outside,
/// `None` within 1e-3 px of an edge (too close to call).
fn centre_in_triangle(p: [f64; 2], t: [(f64, f64); 3]) -> Option<bool> {
    let edge = |a: (f64, f64), b: (f64, f64)| {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        ((p[0] - a.0) * dy - (p[1] - a.1) * dx) / (dx * dx + dy * dy).sqrt()
    };
    let d = [edge(t[0], t[1]), edge(t[1], t[2]), edge(t[2], t[0])];
    if d.iter().any(|x| x.abs() < 1e-3) {
        return None;
    }
    Some(d.iter().all(|&x| x > 0.0) || d.iter().all(|&x| x < 0.0))
}

/// Per pixel: whether some triangle of `mesh` projected by `camera` covers its centre (`None`
/// where a centre is too close to an edge to call).
fn projected_coverage(mesh: &TriMesh, camera: &Camera) -> Vec<Option<bool>> {
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let mut cover = vec![Some(false); w * h];
    for t in mesh.triangle_indices() {
        let q = t.map(|v| camera.project(mesh.positions.as_slice()[v as usize]));
        let [Some(a), Some(b), Some(c)] = q else {
            continue;
        };
        let lo = |x: [f64; 3]| {
            x.iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .floor()
                .max(0.0)
        };
        let hi = |x: [f64; 3], n: usize| {
            (x.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil() as usize).min(n - 1)
        };
        let (xs, ys) = ([a.0, b.0, c.0], [a.1, b.1, c.1]);
        for j in lo(ys) as usize..=hi(ys, h) {
            for i in lo(xs) as usize..=hi(xs, w) {
                let k = j * w + i;
                match centre_in_triangle([i as f64, j as f64], [a, b, c]) {
                    Some(true) => cover[k] = cover[k].map(|_| true),
                    None if cover[k] == Some(false) => cover[k] = None,
                    _ => {}
                }
            }
        }
    }
    cover
}

/// A 64 x 64 camera on +Z at distance 5 looking at the origin, f = 50 px.
fn front_camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::zeros(),
        Vec3::y(),
        50.0,
        50.0,
        64,
        64,
    )
    .unwrap()
}

fn triangle(corners: [Vec3; 3]) -> TriMesh {
    TriMesh::from_triangles(corners.to_vec(), &[[0, 1, 2]]).unwrap()
}

#[test]
fn a_known_triangle_renders_its_normal_albedo_mask_and_lambert_shade() {
    let camera = front_camera();
    let corners = [
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let (front, back) = (
        triangle(corners),
        triangle([corners[0], corners[2], corners[1]]),
    );
    for mesh in [&front, &back] {
        let scene = GBufferScene {
            meshes: vec![GBufferMesh {
                mesh,
                albedo: [200, 100, 50],
                in_mask: true,
            }],
            lights: vec![PointLight {
                position: [0.0, 0.0, 5.0],
                intensity: 0.8,
            }],
            ambient: 0.1,
            background: [7, 8, 9],
        };
        let g = render_gbuffer(&scene, &camera);
        // Pixel (32, 40): its ray meets z = 0 at (0.5 / 50 * 5, -8.5 / 50 * 5, 0) (y down).
        let (i, j) = (32u32, 40u32);
        let hit = Vec3::new((32.0 - 31.5) / 10.0, -(40.0 - 31.5) / 10.0, 0.0);
        let cos = (Vec3::new(0.0, 0.0, 5.0) - hit).normalize().z;
        let expected = [200.0, 100.0, 50.0].map(|a: f64| (a * (0.1 + 0.8 * cos)).round() as u8);
        assert_eq!(g.shaded.get_pixel(i, j).0, expected, "Lambert + ambient");
        assert_eq!(g.albedo.get_pixel(i, j).0, [200, 100, 50]);
        // World +Z toward the camera is camera -z: encoded (128, 128, 0), whichever the winding.
        assert_eq!(g.normals.get_pixel(i, j).0, [128, 128, 0]);
        assert_eq!(g.mask.get_pixel(i, j).0, [255]);
        assert_eq!(g.shaded.get_pixel(0, 0).0, [7, 8, 9], "background");
        assert_eq!(g.albedo.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(g.normals.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(g.mask.get_pixel(0, 0).0, [0]);
        // The mask is exactly the pixel centres inside the projected triangle.
        for (k, c) in projected_coverage(mesh, &camera).into_iter().enumerate() {
            let m = g.mask.as_raw()[k] == 255;
            if let Some(c) = c {
                assert_eq!(m, c, "pixel {k}");
            }
        }
    }
}

#[test]
fn a_nearer_unmasked_mesh_hides_the_masked_one() {
    let camera = front_camera();
    let garment = triangle([
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ]);
    let body = triangle([
        Vec3::new(-0.2, -0.2, 1.0),
        Vec3::new(0.2, -0.2, 1.0),
        Vec3::new(0.0, 0.2, 1.0),
    ]);
    let mesh = |mesh, albedo, in_mask| GBufferMesh {
        mesh,
        albedo,
        in_mask,
    };
    let scene = GBufferScene {
        meshes: vec![
            mesh(&garment, [10, 20, 30], true),
            mesh(&body, [90, 90, 90], false),
        ],
        lights: vec![],
        ambient: 1.0,
        background: [0; 3],
    };
    let g = render_gbuffer(&scene, &camera);
    assert_eq!(g.albedo.get_pixel(32, 32).0, [90, 90, 90]);
    assert_eq!(
        g.mask.get_pixel(32, 32).0,
        [0],
        "the body hides the garment"
    );
    assert_eq!(g.mask.get_pixel(32, 36).0, [255], "the garment around it");
}

#[test]
fn the_same_seed_gives_a_byte_identical_folder_and_another_seed_another() {
    let dir = tempfile::tempdir().unwrap();
    let options = RegressDataOptions {
        count: 9,
        size: 32,
        ..small_options(11)
    };
    let [a, b, c] = ["a", "b", "c"].map(|n| dir.path().join(n));
    generate(root(), &options, &a, None).unwrap();
    generate(root(), &options, &b, None).unwrap();
    let other = RegressDataOptions {
        seed: 12,
        ..options.clone()
    };
    generate(root(), &other, &c, None).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert_eq!(fa.len(), 1 + 9 * 6, "the manifest and six files per sample");
    assert!(fa == fb, "same seed, same bytes");
    let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fc), "the same files");
    let differing = fa.iter().zip(&fc).filter(|(x, y)| x.1 != y.1).count();
    assert!(
        differing > 9 * 5,
        "another seed, other contents ({differing} files differ)"
    );
    // No temporary folder is left beside the outputs.
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 3);
}

#[test]
fn the_mask_is_exactly_the_pixels_the_garment_covers() {
    let (_, data) = small_dataset();
    let options = &data.manifest.options;
    let mut garments = Garments::build(root(), options).unwrap();
    for k in [0usize, 4, 8, 13] {
        let plan = plan_sample(options, garments.poses.len(), k);
        let (posed, _) = garments
            .pose(&[(plan.category, plan.warp, plan.pose)], false)
            .unwrap();
        let garment = &posed[&(plan.category, plan.warp, plan.pose)];
        let (view, images) = render_sample(&plan, garment, None, options).unwrap();
        let sample = data.sample(k).unwrap();
        assert_eq!(sample.camera, view.camera, "sample {k}: the saved camera");
        assert!(sample.images == images, "sample {k}: the saved images");
        let mut compared = 0;
        for (p, c) in projected_coverage(&garment.mesh, &view.camera)
            .into_iter()
            .enumerate()
        {
            if let Some(c) = c {
                assert_eq!(
                    sample.images.mask.as_raw()[p] == 255,
                    c,
                    "sample {k} pixel {p}"
                );
                compared += 1;
            }
        }
        let covered = sample
            .images
            .mask
            .as_raw()
            .iter()
            .filter(|&&m| m == 255)
            .count();
        assert!(
            compared > 48 * 48 * 9 / 10 && covered > 48 * 48 / 10,
            "sample {k}"
        );
    }
}

#[test]
fn projected_ground_truth_lines_land_on_the_mask() {
    let (_, data) = small_dataset();
    let (mut on, mut all) = (0usize, 0usize);
    for k in 0..data.len() {
        let s = data.sample(k).unwrap();
        let mask = &s.images.mask;
        for p in s.lines.iter().flat_map(|l| &l.points) {
            let (u, v) = s.camera.project(*p).expect("in front of the camera");
            assert!(
                (-0.5..47.5).contains(&u) && (-0.5..47.5).contains(&v),
                "sample {k}: a line point projects outside the image at ({u}, {v})"
            );
            let (i, j) = (u.round() as i64, v.round() as i64);
            let near = (-1..=1).any(|dj| {
                (-1..=1).any(|di| {
                    let (x, y) = (i + di, j + dj);
                    (0..48).contains(&x)
                        && (0..48).contains(&y)
                        && mask.get_pixel(x as u32, y as u32).0 == [255]
                })
            });
            on += usize::from(near);
            all += 1;
        }
    }
    assert!(
        on as f64 >= 0.95 * all as f64,
        "{on} of {all} line points are on the mask"
    );
}

#[test]
fn the_camera_file_round_trips_through_camera_from_json_file() {
    let (_, data) = small_dataset();
    for k in 0..data.len() {
        let path = data.sample_dir(k).join("camera.json");
        let camera = Camera::from_json_file(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(serde_json::to_string_pretty(&camera).unwrap() + "\n", text);
        assert_eq!((camera.width(), camera.height()), (48, 48));
    }
}

#[test]
fn a_held_out_split_shares_no_warp_with_training() {
    let (_, data) = small_dataset();
    let warps = |split: Split| -> BTreeSet<(Category, usize)> {
        data.indices(split)
            .into_iter()
            .map(|k| &data.manifest.samples[k])
            .map(|s| (s.category, s.warp))
            .collect()
    };
    let (train, test) = (warps(Split::Train), warps(Split::Test));
    assert!(!train.is_empty() && !test.is_empty());
    assert!(train.is_disjoint(&test), "{:?}", train.intersection(&test));
    for w in &data.manifest.warps {
        let held_out = w.index + 1 == 3;
        assert_eq!(w.split == Split::Test, held_out, "{w:?}");
    }
}

/// Copies the small dataset into a fresh folder.
fn copy_of_dataset() -> (tempfile::TempDir, PathBuf) {
    let (_, data) = small_dataset();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("copy");
    for (rel, bytes) in files(&data.dir) {
        let p = out.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
    (dir, out)
}

#[test]
fn a_corrupted_manifest_gives_a_typed_error_naming_the_file() {
    let (_dir, out) = copy_of_dataset();
    let manifest = out.join(MANIFEST_NAME);
    let text = std::fs::read_to_string(&manifest).unwrap();
    let expect_error = |bytes: &[u8], item_has: &str| {
        std::fs::write(&manifest, bytes).unwrap();
        match RegressDataset::load(&out) {
            Err(NetsError::DatasetFile { path, item, why }) => {
                assert_eq!(path, manifest, "{item}: {why}");
                assert!(
                    item.contains(item_has),
                    "{item:?} lacks {item_has:?}: {why}"
                );
            }
            other => panic!("expected a dataset file error, got {other:?}"),
        }
    };
    expect_error(&text.as_bytes()[..text.len() / 2], "json");
    expect_error(b"", "json");
    expect_error(
        &text.replace("darts-regress-dataset-1", "v0").into_bytes(),
        "format",
    );
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["samples"][3]["pose"] = 99.into();
    expect_error(&serde_json::to_vec(&m).unwrap(), "samples[3].pose");
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let split = m["samples"][0]["split"].as_str().unwrap().to_string();
    m["samples"][0]["split"] = if split == "train" { "test" } else { "train" }.into();
    expect_error(&serde_json::to_vec(&m).unwrap(), "samples[0].split");
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["options"]["count"] = 100_000_000.into();
    expect_error(&serde_json::to_vec(&m).unwrap(), "options");
    // A bad sample file is named too.
    std::fs::write(&manifest, &text).unwrap();
    let data = RegressDataset::load(&out).unwrap();
    let png = data.sample_dir(2).join("normal.png");
    std::fs::write(&png, b"\x89PNG not really").unwrap();
    match data.sample(2) {
        Err(NetsError::DatasetFile { path, .. }) => assert_eq!(path, png),
        other => panic!("expected a dataset file error, got {other:?}"),
    }
    std::fs::remove_file(manifest).unwrap();
    assert!(matches!(
        RegressDataset::load(&out),
        Err(NetsError::DatasetFile { .. })
    ));
}

#[test]
fn a_folder_that_is_not_a_dataset_is_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("precious.txt"), b"keep").unwrap();
    let options = RegressDataOptions {
        count: 1,
        size: 16,
        ..small_options(1)
    };
    assert!(generate(root(), &options, dir.path(), None).is_err());
    assert_eq!(
        std::fs::read(dir.path().join("precious.txt")).unwrap(),
        b"keep"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
