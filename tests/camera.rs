//! Pinhole camera, masks and distance transforms of `darts::camera`.

use std::path::Path;

use darts::camera::{Camera, CameraError, CameraFile, Intrinsics, Mask};
use darts::math::Vec3;
use nalgebra::Matrix3;

use darts::rng::SplitMix64;

fn intrinsics() -> Intrinsics {
    Intrinsics {
        fx: 500.0,
        fy: 520.0,
        cx: 319.5,
        cy: 239.5,
        width: 640,
        height: 480,
    }
}

fn demo_camera() -> Camera {
    Camera::look_at(
        Vec3::new(1.0, 2.0, 30.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::y(),
        500.0,
        520.0,
        640,
        480,
    )
    .unwrap()
}

const JSON: &str = r#"{
  "fx": 500.0, "fy": 520.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480,
  "world_to_camera": [[1, 0, 0, 0.1], [0, -1, 0, 0.2], [0, 0, -1, 25], [0, 0, 0, 1]]
}"#;

#[test]
fn json_round_trip_and_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camera.json");
    std::fs::write(&path, JSON).unwrap();
    let camera = Camera::from_json_file(&path).unwrap();
    assert_eq!(camera.intrinsics(), &intrinsics());
    assert_eq!(camera.translation(), Vec3::new(0.1, 0.2, 25.0));
    // The camera is at -R^T t and sees the origin in front of it, at the principal point.
    assert!((camera.center() - Vec3::new(-0.1, 0.2, 25.0)).norm() < 1e-12);
    let (u, v) = camera.project(Vec3::new(-0.1, 0.2, 0.0)).unwrap();
    assert!((u - 319.5).abs() < 1e-12 && (v - 239.5).abs() < 1e-12);
    let text = serde_json::to_string(&camera).unwrap();
    let back: Camera = serde_json::from_str(&text).unwrap();
    assert_eq!(back, camera);
    // 3x4 matrices are accepted.
    let three_rows = JSON.replace(", [0, 0, 0, 1]]", "]");
    assert_eq!(
        Camera::from_json_str(&three_rows, Path::new("x")).unwrap(),
        camera
    );
}

fn json_error(text: &str) -> CameraError {
    Camera::from_json_str(text, Path::new("cam.json")).unwrap_err()
}

#[test]
fn bad_cameras_name_the_field() {
    assert!(matches!(json_error("{ not json"), CameraError::Json { .. }));
    assert!(matches!(
        json_error(&JSON.replace("\"height\": 480,", "")),
        CameraError::Json { .. }
    ));
    let e = json_error(&JSON.replace("\"fx\": 500.0", "\"fx\": 0"));
    assert!(
        matches!(e, CameraError::NonPositive { field: "fx", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("fx"));
    let e = json_error(&JSON.replace("\"fy\": 520.0", "\"fy\": -3"));
    assert!(
        matches!(e, CameraError::NonPositive { field: "fy", .. }),
        "{e}"
    );
    let e = json_error(&JSON.replace("\"width\": 640", "\"width\": 0"));
    assert!(matches!(e, CameraError::ZeroSize { field: "width" }), "{e}");
    let e = json_error(&JSON.replace("[0, -1, 0, 0.2]", "[0, -1.1, 0, 0.2]"));
    assert!(matches!(e, CameraError::NotRigid { .. }), "{e}");
    // A reflection is orthonormal but not a rotation.
    let e = json_error(&JSON.replace("[0, 0, -1, 25]", "[0, 0, 1, 25]"));
    assert!(matches!(e, CameraError::NotRigid { .. }), "{e}");
    let e = json_error(&JSON.replace("[0, 0, 0, 1]]", "[0, 0, 1, 1]]"));
    assert!(matches!(e, CameraError::BottomRow { .. }), "{e}");
    let e = json_error(&JSON.replace("[0, -1, 0, 0.2]", "[0, -1, 0]"));
    assert!(
        matches!(
            e,
            CameraError::MatrixShape {
                row: 1,
                cols: 3,
                ..
            }
        ),
        "{e}"
    );
    let e = json_error(&JSON.replace("[[1, 0, 0, 0.1], [0, -1, 0, 0.2], ", "["));
    assert!(matches!(e, CameraError::MatrixShape { rows: 2, .. }), "{e}");
    // JSON has no NaN; the constructors check finiteness.
    let mut k = intrinsics();
    k.cy = f64::NAN;
    let e = Camera::new(k, Matrix3::identity(), Vec3::zeros()).unwrap_err();
    assert!(
        matches!(&e, CameraError::NonFinite { field, .. } if field == "cy"),
        "{e}"
    );
    let e = Camera::new(
        intrinsics(),
        Matrix3::identity(),
        Vec3::new(0.0, f64::INFINITY, 0.0),
    )
    .unwrap_err();
    assert!(
        matches!(&e, CameraError::NonFinite { field, .. } if field == "world_to_camera[1][3]"),
        "{e}"
    );
    let missing = Camera::from_json_file(Path::new("/nonexistent/camera.json")).unwrap_err();
    assert!(matches!(missing, CameraError::Io { .. }));
    let as_crate_error: darts::Error = missing.into();
    assert!(as_crate_error.to_string().contains("camera.json"));
    // Deserializing through serde validates as well.
    let bad: Result<Camera, _> = serde_json::from_str(&JSON.replace("\"fx\": 500.0", "\"fx\": 0"));
    assert!(bad.is_err());
    let file: CameraFile = serde_json::from_str(JSON).unwrap();
    assert_eq!(file.world_to_camera.len(), 4);
}

#[test]
fn look_at_frame_and_degenerate_cases() {
    let camera = demo_camera();
    let (u, v) = camera.project(Vec3::new(0.0, 1.0, 0.0)).unwrap();
    assert!((u - 319.5).abs() < 1e-9 && (v - 239.5).abs() < 1e-9);
    // World up is image up (smaller v); the camera's right is image right.
    let (_, v_up) = camera.project(Vec3::new(0.0, 2.0, 0.0)).unwrap();
    assert!(v_up < v);
    assert!((camera.center() - Vec3::new(1.0, 2.0, 30.0)).norm() < 1e-12);
    // Behind the camera.
    assert_eq!(camera.project(Vec3::new(1.0, 2.0, 40.0)), None);
    assert_eq!(camera.project(Vec3::new(f64::NAN, 0.0, 0.0)), None);
    let r = camera.rotation();
    assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
    let degenerate = |eye: Vec3, up: Vec3| {
        matches!(
            Camera::look_at(eye, Vec3::zeros(), up, 1.0, 1.0, 4, 4),
            Err(CameraError::DegenerateLookAt { .. })
        )
    };
    assert!(degenerate(Vec3::zeros(), Vec3::y()));
    assert!(degenerate(Vec3::new(0.0, 5.0, 0.0), Vec3::y()));
    assert!(degenerate(Vec3::new(0.0, 0.0, 5.0), Vec3::zeros()));
}

#[test]
fn projection_jacobian_matches_finite_differences() {
    let camera = demo_camera();
    let mut rng = SplitMix64::new(11);
    let h = 1e-6;
    for _ in 0..200 {
        let p = Vec3::new(
            rng.range(-5.0, 5.0),
            rng.range(-5.0, 8.0),
            rng.range(-10.0, 10.0),
        );
        let ((u, v), jac) = camera.project_with_jacobian(p).unwrap();
        assert_eq!(camera.project(p), Some((u, v)));
        for (k, (ju, jv)) in jac[0].iter().zip(&jac[1]).enumerate() {
            let e = Vec3::ith(k, h);
            let (up, vp) = camera.project(p + e).unwrap();
            let (um, vm) = camera.project(p - e).unwrap();
            let (du, dv) = ((up - um) / (2.0 * h), (vp - vm) / (2.0 * h));
            assert!(
                (du - ju).abs() < 1e-5 * (1.0 + du.abs()),
                "du/dp{k}: {du} vs {ju}"
            );
            assert!(
                (dv - jv).abs() < 1e-5 * (1.0 + dv.abs()),
                "dv/dp{k}: {dv} vs {jv}"
            );
        }
    }
}

#[test]
fn masks_from_png_of_every_colour_type() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (7u32, 5u32);
    let truth = |i: u32, j: u32| (i + 2 * j) % 3 == 0;
    let check = |name: &str, img: image::DynamicImage| {
        let path = dir.path().join(name);
        img.save(&path).unwrap();
        let mask = Mask::from_png(&path).unwrap();
        assert_eq!((mask.width(), mask.height()), (w, h), "{name}");
        for j in 0..h {
            for i in 0..w {
                assert_eq!(mask.get(i, j), Some(truth(i, j)), "{name} pixel ({i}, {j})");
            }
        }
    };
    check(
        "l8.png",
        image::GrayImage::from_fn(w, h, |i, j| {
            image::Luma([if truth(i, j) { 255 } else { 0 }])
        })
        .into(),
    );
    check(
        "l16.png",
        image::ImageBuffer::<image::Luma<u16>, _>::from_fn(w, h, |i, j| {
            image::Luma([if truth(i, j) { 40000 } else { 20000 }])
        })
        .into(),
    );
    check(
        "rgb8.png",
        image::RgbImage::from_fn(w, h, |i, j| {
            image::Rgb(if truth(i, j) {
                [250, 240, 230]
            } else {
                [30, 60, 20]
            })
        })
        .into(),
    );
    // A cut-out: alpha decides, whatever the colour.
    check(
        "rgba8.png",
        image::RgbaImage::from_fn(w, h, |i, j| {
            image::Rgba([0, 0, 0, if truth(i, j) { 255 } else { 0 }])
        })
        .into(),
    );
    // Opaque RGBA: luminance decides.
    check(
        "rgba8_opaque.png",
        image::RgbaImage::from_fn(w, h, |i, j| {
            let c = if truth(i, j) { 255 } else { 0 };
            image::Rgba([c, c, c, 255])
        })
        .into(),
    );
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    assert!(matches!(Mask::from_png(&bad), Err(CameraError::Png { .. })));
    assert!(matches!(
        Mask::from_png(&dir.path().join("missing.png")),
        Err(CameraError::Io { .. })
    ));
}

#[test]
fn mask_size_is_checked_against_the_camera() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.png");
    image::GrayImage::new(64, 48).save(&path).unwrap();
    let small = Camera::look_at(
        Vec3::z() * 5.0,
        Vec3::zeros(),
        Vec3::y(),
        50.0,
        50.0,
        64,
        48,
    )
    .unwrap();
    assert!(Mask::from_png_for_camera(&path, &small).is_ok());
    let e = Mask::from_png_for_camera(&path, &demo_camera()).unwrap_err();
    assert!(
        matches!(
            e,
            CameraError::MaskSize {
                mask_width: 64,
                mask_height: 48,
                camera_width: 640,
                camera_height: 480
            }
        ),
        "{e}"
    );
    assert!(matches!(
        Mask::new(3, 2, vec![true; 5]),
        Err(CameraError::MaskData {
            expected: 6,
            got: 5
        })
    ));
    assert!(matches!(
        Mask::new(0, 2, vec![]),
        Err(CameraError::ZeroSize { field: "width" })
    ));
}

fn brute_force_distance(mask: &Mask, class: bool) -> Vec<f64> {
    let (w, h) = (mask.width(), mask.height());
    let sites: Vec<(f64, f64)> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .filter(|&(i, j)| mask.get(i, j) == Some(class))
        .map(|(i, j)| (i as f64, j as f64))
        .collect();
    (0..h)
        .flat_map(|j| (0..w).map(move |i| (i as f64, j as f64)))
        .map(|(x, y)| {
            sites
                .iter()
                .map(|&(a, b)| ((x - a).powi(2) + (y - b).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

#[test]
fn edt_equals_brute_force_on_random_masks() {
    let mut rng = SplitMix64::new(12);
    for (w, h, density) in [
        (1, 1, 0.5),
        (1, 9, 0.3),
        (13, 1, 0.2),
        (31, 23, 0.02),
        (40, 37, 0.3),
        (17, 29, 0.9),
    ] {
        for _ in 0..4 {
            let mask = Mask::from_fn(w, h, |_, _| rng.unit() < density).unwrap();
            let n_fg = mask.count_foreground();
            let n = (w * h) as usize;
            let outside = mask.outside_distance();
            let inside = mask.inside_distance();
            if n_fg == 0 {
                assert!(matches!(
                    outside,
                    Err(CameraError::NoPixels {
                        class: "foreground"
                    })
                ));
            } else {
                let field = outside.unwrap();
                for (a, b) in field
                    .as_slice()
                    .iter()
                    .zip(brute_force_distance(&mask, true))
                {
                    assert!((a - b).abs() < 1e-12, "{w}x{h}: {a} vs {b}");
                }
            }
            if n_fg == n {
                assert!(matches!(
                    inside,
                    Err(CameraError::NoPixels {
                        class: "background"
                    })
                ));
            } else {
                let field = inside.unwrap();
                for (a, b) in field
                    .as_slice()
                    .iter()
                    .zip(brute_force_distance(&mask, false))
                {
                    assert!((a - b).abs() < 1e-12, "{w}x{h}: {a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn disk_sdf_is_near_the_analytic_distance() {
    let (w, h) = (120u32, 100u32);
    let (cx, cy, r) = (58.3, 47.6, 30.2);
    let analytic = |u: f64, v: f64| ((u - cx).powi(2) + (v - cy).powi(2)).sqrt() - r;
    let mask = Mask::from_fn(w, h, |i, j| analytic(i as f64, j as f64) <= 0.0).unwrap();
    let sdf = mask.signed_distance().unwrap();
    let mut worst: f64 = 0.0;
    for j in 0..h {
        for i in 0..w {
            let err = sdf.get(i, j).unwrap() - analytic(i as f64, j as f64);
            worst = worst.max(err.abs());
        }
    }
    assert!(worst <= 1.0, "worst error {worst} px");
}

#[test]
fn bilinear_sampling_and_gradient() {
    let mask = Mask::from_fn(23, 17, |i, j| (i as f64 - 9.0).hypot(j as f64 - 7.0) < 5.0).unwrap();
    let sdf = mask.signed_distance().unwrap();
    // Exact at pixel centres.
    for (i, j) in [(0, 0), (9, 7), (22, 16), (3, 12)] {
        let (value, _, _) = sdf.bilinear(i as f64, j as f64).unwrap();
        assert_eq!(value, sdf.get(i, j).unwrap());
    }
    // Gradient against finite differences, away from cell boundaries.
    let mut rng = SplitMix64::new(13);
    let h = 1e-6;
    for _ in 0..500 {
        let (ci, cj) = ((rng.next_u64() % 22) as f64, (rng.next_u64() % 16) as f64);
        let (u, v) = (ci + rng.range(0.01, 0.99), cj + rng.range(0.01, 0.99));
        let (_, du, dv) = sdf.bilinear(u, v).unwrap();
        let fd_u =
            (sdf.bilinear(u + h, v).unwrap().0 - sdf.bilinear(u - h, v).unwrap().0) / (2.0 * h);
        let fd_v =
            (sdf.bilinear(u, v + h).unwrap().0 - sdf.bilinear(u, v - h).unwrap().0) / (2.0 * h);
        assert!((du - fd_u).abs() < 1e-6, "({u}, {v}): d/du {du} vs {fd_u}");
        assert!((dv - fd_v).abs() < 1e-6, "({u}, {v}): d/dv {dv} vs {fd_v}");
    }
    // Clamping beyond the outermost centres: constant continuation, zero derivative across.
    let (inner, du_inner, _) = sdf.bilinear(0.0, 3.4).unwrap();
    let (outer, du_outer, dv_outer) = sdf.bilinear(-7.0, 3.4).unwrap();
    assert_eq!(inner, outer);
    assert_eq!(du_outer, 0.0);
    assert!(du_inner != 0.0 || inner == sdf.get(1, 3).unwrap());
    assert!(dv_outer.is_finite());
    let (far, du, dv) = sdf.bilinear(100.0, 100.0).unwrap();
    assert_eq!(far, sdf.get(22, 16).unwrap());
    assert_eq!((du, dv), (0.0, 0.0));
    assert!(matches!(
        sdf.bilinear(f64::NAN, 1.0),
        Err(CameraError::NonFiniteSample { .. })
    ));
    // A single-pixel-wide field.
    let line = Mask::from_fn(1, 5, |_, j| j == 2)
        .unwrap()
        .outside_distance()
        .unwrap();
    let (value, du, dv) = line.bilinear(0.3, 0.5).unwrap();
    assert_eq!((value, du, dv), (1.5, 0.0, -1.0));
}

/// `data/regress/camera.json` with `from` replaced by `to`, written as `bad_camera.json` in `dir`.
fn edited_camera(dir: &Path, from: &str, to: &str) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("data/regress/camera.json")).unwrap();
    assert!(text.contains(from), "{from}");
    let path = dir.join("bad_camera.json");
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path
}

/// Finite but absurd camera values (a focal length of 1e-30 or 1e30 pixels, a principal point
/// far off the image, a translation of 1e30, a rotation off by 1e-5 or a reflection) are refused
/// as the file is read, naming the file and the field.
#[test]
fn absurd_camera_values_are_refused_naming_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let fx = "\"fx\": 87.91927742254792";
    let fy = "\"fy\": 87.91927742254792";
    for (from, to, field) in [
        (fx, "\"fx\": 1e-30", "camera field fx = 1e-30 is outside"),
        (fx, "\"fx\": 1e30", "camera field fx = 1e30 is outside"),
        (fy, "\"fy\": 0.5", "camera field fy = 5e-1 is outside"),
        (
            "\"cx\": 31.5",
            "\"cx\": 1e9",
            "camera field cx = 1e9 is outside",
        ),
        (
            "\"cy\": 31.5",
            "\"cy\": -100",
            "camera field cy = -1e2 is outside",
        ),
        (
            "20.886187212285456",
            "1e30",
            "camera field world_to_camera[2][3] = 1e30 is outside",
        ),
        // A rotation entry off by 1e-5: not orthonormal within 1e-6.
        (
            "0.965685985086635",
            "0.965695985086635",
            "rotation part is not a rotation",
        ),
        // A reflection: the first row negated.
        (
            "0.965685985086635,\n      -0.0,\n      0.25971249143477",
            "-0.965685985086635,\n      0.0,\n      -0.25971249143477",
            "det R = -1",
        ),
    ] {
        let path = edited_camera(dir.path(), from, to);
        let msg = match Camera::from_json_file(&path) {
            Ok(_) => panic!("{to} was accepted"),
            Err(e @ CameraError::InFile { .. }) => e.to_string(),
            Err(e) => panic!("{to}: expected an error naming the file, got {e:?}"),
        };
        assert!(
            msg.starts_with(&format!("{}: ", path.display())) && msg.contains(field),
            "{to}: {field:?} not in {msg:?}"
        );
    }
    // The bundled camera itself passes.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    Camera::from_json_file(&root.join("data/regress/camera.json")).unwrap();
}

/// A camera inside the body, or one facing away from the garment, is refused when the fit uses
/// it (naming the camera file and the field), not reported as a diverged fit.
#[test]
fn a_camera_inside_the_body_or_facing_away_is_refused_by_the_fit() {
    use darts::fit::{fit_files, FitFiles, FitOptions};
    use darts::template::{Category, Template};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let skirt = Template::load(&root.join("data/templates"), Category::Skirt).unwrap();
    let lines = d.join("lines.json");
    darts::fit::files::write_target_lines(&lines, &skirt.lines).unwrap();
    let body_path = root.join("data/makehuman/body_apose.obj");
    let body = darts::io::read_trimesh(&body_path).unwrap();
    // A point inside the body: the centre of the skirt's waist line, in the body's belly.
    let waist = &skirt.lines[0].points;
    let inside = waist.iter().sum::<Vec3>() / waist.len() as f64;
    let query = darts::query::SurfaceQuery::new(&body).unwrap();
    assert!(query.winding_number(inside).unwrap() > 0.5, "{inside:?}");
    // A white square on black: a mask the silhouette term accepts.
    let (w, h) = (64u32, 64u32);
    let png = d.join("mask.png");
    image::GrayImage::from_fn(w, h, |i, j| {
        image::Luma([if (16..48).contains(&i) && (16..48).contains(&j) {
            255
        } else {
            0
        }])
    })
    .save(&png)
    .unwrap();
    let target = Vec3::new(0.0, inside.y, 0.0);
    for (eye, look, want) in [
        (inside, inside + Vec3::z(), "is inside the prior body"),
        (
            Vec3::new(0.0, inside.y, 60.0),
            Vec3::new(0.0, inside.y, 120.0),
            "is behind the camera",
        ),
    ] {
        let camera = Camera::look_at(eye, look, Vec3::y(), 80.0, 80.0, w, h).unwrap();
        let path = d.join("camera.json");
        std::fs::write(&path, serde_json::to_string(&camera).unwrap()).unwrap();
        let files = FitFiles {
            category: Category::Skirt,
            library: root.join("data/templates"),
            lines: lines.clone(),
            prior: Some(body_path.clone()),
            scan: None,
            mask: Some(png.clone()),
            camera: Some(path.clone()),
            output: d.join("out"),
        };
        let options = FitOptions {
            silhouette_weight: 1.0,
            max_iterations: 3,
            ..FitOptions::default()
        };
        let msg = match fit_files(&files, &options, None) {
            Ok(_) => panic!("the camera at {eye:?} looking at {look:?} was used"),
            Err(e) => e.to_string(),
        };
        assert!(
            msg.starts_with(&format!(
                "{}: camera field world_to_camera: ",
                path.display()
            )) && msg.contains(want),
            "{want:?} not in {msg:?}"
        );
        assert!(!d.join("out").exists());
    }
    // The same mask seen from in front of the skirt fits.
    let camera = Camera::look_at(
        Vec3::new(0.0, inside.y, 60.0),
        target,
        Vec3::y(),
        80.0,
        80.0,
        w,
        h,
    )
    .unwrap();
    let path = d.join("camera.json");
    std::fs::write(&path, serde_json::to_string(&camera).unwrap()).unwrap();
    let files = FitFiles {
        category: Category::Skirt,
        library: root.join("data/templates"),
        lines,
        prior: Some(body_path),
        scan: None,
        mask: Some(png),
        camera: Some(path),
        output: d.join("out"),
    };
    let options = FitOptions {
        silhouette_weight: 1.0,
        max_iterations: 3,
        ..FitOptions::default()
    };
    fit_files(&files, &options, None).unwrap();
    assert!(d.join("out/report.json").is_file());
}
