//! `darts animate` and `darts templates add-collar`, at the library level: the collar on the
//! long-sleeve upper, rest-pose skinning of a garment, transferred weights, the glTF of a short
//! clip and frame-range errors, through the library (`darts::anim`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use darts::anim::{animate, animate_frames, animate_from, motion_for, parse_frame_range};
use darts::anim::{pose_frame, pose_frame_warm, AnimError, AnimateOptions, Bvh, CorrectionStart};
use darts::anim::{Dressed, Motion, Pose};
use darts::fit::{fit, FitError, FitInputs, FitOptions};
use darts::math::Vec3;
use darts::template::collar::{add_collar, CollarOptions};
use darts::template::{Category, Template, TemplateError};

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data").join(p)
}

fn template(category: Category) -> Template {
    Template::load(&data("templates"), category).expect("bundled template")
}

/// The long-sleeve upper on the body with the cmu_mb rig, loaded once.
fn dressed() -> &'static Dressed {
    static D: OnceLock<Dressed> = OnceLock::new();
    D.get_or_init(|| {
        Dressed::load(
            &data("makehuman/body_apose.obj"),
            &data("makehuman/rig.cmu_mb.json"),
            &data("makehuman/weights.cmu_mb.json"),
            template(Category::LongSleeveUpper),
        )
        .expect("bundled body, rig and weights")
    })
}

fn mean_y(t: &Template, line: &str) -> f64 {
    let l = t.line(line).expect("line");
    l.points.iter().map(|p| p.y).sum::<f64>() / l.points.len() as f64
}

#[test]
fn collar_on_the_long_sleeve_upper_validates_and_raises_the_neck() {
    let t = template(Category::LongSleeveUpper);
    let options = CollarOptions::default();
    let c = add_collar(&t, &options).expect("collar");
    c.validate().expect("valid template");
    assert_eq!(c.seams.len(), t.seams.len() + 1);
    let seam = c.seams.last().expect("a seam");
    assert_eq!(seam.name, "collar");
    assert!(seam.closed);
    assert_eq!(
        Some(&seam.vertices),
        t.line("neck").and_then(|l| l.vertices.as_ref())
    );
    assert_eq!(c.line_names(), t.line_names());
    let rise = mean_y(&c, "neck") - mean_y(&t, "neck");
    assert!(
        (rise - options.height).abs() < 1e-9,
        "neck rose by {rise} dm"
    );
    let n_neck = seam.vertices.len();
    assert_eq!(
        c.mesh.n_vertices(),
        t.mesh.n_vertices() + options.rows * n_neck
    );
    assert_eq!(c.body_map.len(), c.mesh.n_vertices());
    assert!(c.springs.len() > t.springs.len());
    // Round trip through the files.
    let dir = tempfile::tempdir().unwrap();
    c.save(dir.path()).unwrap();
    let back = Template::load(dir.path(), Category::LongSleeveUpper).unwrap();
    assert_eq!(back.mesh.n_vertices(), c.mesh.n_vertices());
    assert_eq!(back.seams, c.seams);
}

#[test]
fn collar_needs_a_neck_line() {
    let err = add_collar(&template(Category::Skirt), &CollarOptions::default()).unwrap_err();
    assert!(matches!(err, TemplateError::Invalid(_)), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("neck") && msg.contains("skirt"), "{msg}");
    let bad = CollarOptions {
        height: -1.0,
        ..CollarOptions::default()
    };
    assert!(add_collar(&template(Category::LongSleeveUpper), &bad).is_err());
}

#[test]
fn transferred_garment_weights_sum_to_one() {
    let d = dressed();
    let w = &d.garment_weights;
    assert_eq!(w.n_vertices(), d.garment.mesh.n_vertices());
    for v in 0..w.n_vertices() {
        let sum: f64 = w.influences(v).map(|(_, x)| x).sum();
        assert!((sum - 1.0).abs() < 1e-12, "vertex {v}: {sum}");
        assert!(w.influences(v).all(|(_, x)| x > 0.0));
    }
}

#[test]
fn rest_pose_animation_leaves_every_garment_vertex_in_place() {
    let d = dressed();
    let frame = pose_frame(d, &Pose::rest(d.rig.len()), None).unwrap();
    let err = frame
        .garment
        .iter()
        .zip(d.garment.mesh.positions.as_slice())
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "garment moved by {err} dm");
    let body_err = frame
        .body
        .positions
        .as_slice()
        .iter()
        .zip(d.body.positions.as_slice())
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max);
    assert!(body_err < 1e-9, "body moved by {body_err} dm");

    // The whole pipeline on a two-frame rest motion writes unmoved garment frames.
    let motion = Motion {
        frame_time: 0.5,
        poses: vec![Pose::rest(d.rig.len()); 2],
    };
    let out = tempfile::tempdir().unwrap();
    let result = animate(d, &motion, None, out.path(), None).unwrap();
    assert_eq!(result.frames.len(), 2);
    let written = darts::io::read_trimesh(&out.path().join("frames/garment_0001.obj")).unwrap();
    let err = written
        .positions
        .as_slice()
        .iter()
        .zip(d.garment.mesh.positions.as_slice())
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "written garment moved by {err} dm");
}

#[test]
fn five_frame_animation_writes_a_loadable_glb_and_the_reports() {
    let out = tempfile::tempdir().unwrap();
    // What `darts animate --frames 100..105 --correct --correct-iters 10` runs.
    let garment = Template::load(&data("templates"), Category::LongSleeveUpper).unwrap();
    let d = Dressed::load(
        &data("makehuman/body_apose.obj"),
        &data("makehuman/rig.cmu_mb.json"),
        &data("makehuman/weights.cmu_mb.json"),
        garment,
    )
    .unwrap();
    let clip_path = data("motion/01_01.bvh");
    let clip = Bvh::from_file(&clip_path).unwrap();
    let frames = Some(parse_frame_range("100..105").unwrap());
    let motion = motion_for(&clip, &clip_path, &d.rig, frames, None).unwrap();
    let correct = FitOptions {
        max_iterations: 10,
        ..FitOptions::default()
    };
    let result = animate(&d, &motion, Some(&correct), out.path(), None).unwrap();
    assert_eq!(result.frames.len(), 5);
    for (k, r) in result.frames.iter().enumerate() {
        let after = r.after.expect("corrected");
        assert!(after.max.is_finite() && r.before.max.is_finite());
        // The correction never leaves a frame deeper inside the body than skinning did.
        assert!(
            after.max <= r.before.max,
            "frame {k}: {} dm corrected vs {} dm skinned",
            after.max,
            r.before.max
        );
        let jitter = r.jitter.expect("a correction reports its jitter");
        assert!(jitter.is_finite() && (k > 0 || jitter == 0.0), "{jitter}");
    }

    let (doc, _, _) = gltf::import(out.path().join("garment.glb")).expect("valid glb");
    let skin = doc.skins().next().expect("a skin");
    assert_eq!(skin.joints().count(), dressed().rig.len());
    let anim = doc.animations().next().expect("an animation");
    for channel in anim.channels() {
        let input = channel.sampler().input();
        assert_eq!(input.count(), 5);
    }

    for name in [
        "penetration.json",
        "simulation.json",
        "frames.png",
        "body_rest.obj",
        "garment_rest.obj",
        "frames/body_0004.obj",
        "frames/garment_0004.obj",
    ] {
        assert!(out.path().join(name).is_file(), "{name} missing");
    }
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("simulation.json")).unwrap())
            .unwrap();
    assert_eq!(sim["pinned"]["line"], "waist");
    assert_eq!(sim["collision_body"]["rest"], "body_rest.obj");
    assert_eq!(sim["seams"].as_array().unwrap().len(), 6);
    assert!(sim["springs"][0]["rest_length"].as_f64().unwrap() > 0.0);
}

/// The vertices of an OBJ file as written (every `v` line, in order).
fn obj_vertices(path: &Path) -> Vec<Vec3> {
    darts::io::read_mesh_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .positions
}

#[test]
fn the_frames_in_memory_are_the_frames_darts_animate_writes() {
    let out = tempfile::tempdir().unwrap();
    let clip_path = data("motion/01_01.bvh");
    let path = |p: &str| data(p).display().to_string();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_darts"))
        .args([
            "animate",
            "--category",
            "long-sleeve-upper",
            "--frames",
            "100..112",
        ])
        .args(["--fps", "40", "--correct", "--warm", "--correct-iters", "5"])
        .args([
            "--library",
            &path("templates"),
            "--motion",
            &path("motion/01_01.bvh"),
        ])
        .args(["--body", &path("makehuman/body_apose.obj")])
        .args(["--rig", &path("makehuman/rig.cmu_mb.json")])
        .args(["--weights", &path("makehuman/weights.cmu_mb.json"), "-o"])
        .arg(out.path())
        .status()
        .expect("darts runs");
    assert!(status.success(), "darts animate failed: {status}");

    let d = dressed();
    let clip = Bvh::from_file(&clip_path).unwrap();
    let motion = motion_for(&clip, &clip_path, &d.rig, Some(100..112), Some(40.0)).unwrap();
    let options = AnimateOptions::corrected(5, CorrectionStart::Warm);
    let frames = animate_frames(d, &motion, &options, None, None).unwrap();
    assert_eq!(frames.len(), 4, "12 frames at 120 fps are 4 at 40 fps");
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.report.frame, k);
        let file = |name: &str| out.path().join(format!("frames/{name}_{k:04}.obj"));
        assert_eq!(
            obj_vertices(&file("garment")),
            f.garment,
            "garment frame {k}"
        );
        assert_eq!(obj_vertices(&file("body")), f.body, "body frame {k}");
    }
    let written: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("penetration.json")).unwrap(),
    )
    .unwrap();
    let reports: Vec<_> = frames.iter().map(|f| &f.report).collect();
    assert_eq!(written["frames"], serde_json::to_value(&reports).unwrap());
    assert!(frames[1..].iter().all(|f| f.report.jitter > Some(0.0)));
}

#[test]
fn an_interrupt_stops_the_animation_between_frames() {
    let d = dressed();
    let motion = Motion {
        frame_time: 0.5,
        poses: vec![Pose::rest(d.rig.len()); 3],
    };
    let stop = darts::interrupt::Interrupt::new(|| true);
    let err = animate_frames(d, &motion, &AnimateOptions::default(), Some(&stop), None)
        .expect_err("interrupted");
    assert!(
        matches!(
            err,
            darts::Error::Anim(AnimError::Interrupted { frames: 0 })
        ),
        "{err:?}"
    );
    let empty = Motion {
        frame_time: 0.5,
        poses: Vec::new(),
    };
    let err =
        animate_frames(d, &empty, &AnimateOptions::default(), None, None).expect_err("no frames");
    assert!(
        matches!(err, darts::Error::Anim(AnimError::InvalidOption(_))),
        "{err:?}"
    );
}

#[test]
fn bad_frame_ranges_give_clear_errors() {
    for bad in [
        "5..2", "3..3", "0-10", "a..b", "..10", "1..", " 1..2", "-1..2", "1..2..3",
    ] {
        let err = parse_frame_range(bad).unwrap_err();
        assert!(
            err.contains(bad.trim()) || err.contains("empty"),
            "{bad}: {err}"
        );
    }
    assert_eq!(parse_frame_range("0..240").unwrap(), 0..240);

    let clip = Bvh::from_file(&data("motion/01_01.bvh")).unwrap();
    let path = data("motion/01_01.bvh");
    let n = clip.n_frames();
    let err = motion_for(&clip, &path, &dressed().rig, Some(0..n + 1), None).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&format!("{n} frames")), "{msg}");
    assert!(motion_for(&clip, &path, &dressed().rig, Some(n - 2..n), None).is_ok());
}

#[test]
fn warm_start_never_deepens_a_frame_and_carries_the_correction_over() {
    let d = dressed();
    let clip_path = data("motion/01_01.bvh");
    let clip = Bvh::from_file(&clip_path).unwrap();
    // What `darts animate --frames 100..130 --fps 10 --correct --correct-iters 10` runs (and
    // with `--warm`).
    let frames = Some(parse_frame_range("100..130").unwrap());
    let motion = motion_for(&clip, &clip_path, &d.rig, frames, Some(10.0)).unwrap();
    let correct = FitOptions {
        max_iterations: 10,
        ..FitOptions::default()
    };
    let run = |start| {
        let out = tempfile::tempdir().unwrap();
        let a = animate_from(d, &motion, Some(&correct), start, out.path(), None).unwrap();
        let file: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("penetration.json")).unwrap(),
        )
        .unwrap();
        (a, file["correction_start"].clone())
    };
    let (warm, warm_json) = run(CorrectionStart::Warm);
    let (cold, cold_json) = run(CorrectionStart::Cold);
    assert_eq!(warm.correction_start, Some(CorrectionStart::Warm));
    assert_eq!(cold.correction_start, Some(CorrectionStart::Cold));
    assert_eq!(warm_json, "warm");
    assert_eq!(cold_json, "cold");
    assert!(warm.frames.len() >= 3, "{} frames", warm.frames.len());
    for r in &warm.frames {
        let after = r.after.expect("corrected");
        assert!(
            after.max <= r.before.max,
            "frame {}: {} dm corrected vs {} dm skinned",
            r.frame,
            after.max,
            r.before.max
        );
    }
    // The first frame has nothing to carry over: both start cold and agree; later frames start
    // from the carried correction and differ. (The warm start does not lower the jitter on this
    // clip, so no test claims it does.)
    let jitter = |a: &darts::anim::Animation, k: usize| a.frames[k].jitter.expect("corrected");
    let first = |a: &darts::anim::Animation| a.frames[0].after.expect("corrected");
    assert!((first(&warm).mean - first(&cold).mean).abs() < 1e-12);
    assert_eq!(jitter(&warm, 0), 0.0);
    assert!(
        (1..warm.frames.len()).any(|k| (jitter(&warm, k) - jitter(&cold, k)).abs() > 1e-4),
        "the warm start changed nothing"
    );
}

#[test]
fn bad_warm_starts_are_typed_errors() {
    let d = dressed();
    let pose = Pose::rest(d.rig.len());
    let correct = FitOptions {
        max_iterations: 2,
        ..FitOptions::default()
    };
    let n = d.garment.mesh.n_vertices();
    let short = vec![Vec3::zeros(); n - 1];
    let err = pose_frame_warm(d, &pose, Some(&correct), Some(&short))
        .err()
        .expect("a short warm start is refused");
    assert!(
        matches!(
            err,
            darts::Error::Anim(AnimError::LengthMismatch { expected, got, .. })
                if expected == n && got == n - 1
        ),
        "{err:?}"
    );

    // The fit's own check of its initial positions.
    let t = &d.garment;
    let inputs = |initial| FitInputs {
        targets: &t.lines,
        prior: None,
        scan: None,
        silhouette: None,
        progress: None,
        interrupt: None,
        initial,
    };
    let err = fit(t, inputs(Some(&short)), &correct)
        .err()
        .expect("a short initial is refused");
    assert!(
        matches!(err, FitError::InitialLength { expected, got } if expected == n && got == n - 1),
        "{err:?}"
    );
    let mut nan = t.mesh.positions.as_slice().to_vec();
    nan[7].y = f64::NAN;
    let err = fit(t, inputs(Some(&nan)), &correct)
        .err()
        .expect("a non-finite initial is refused");
    assert!(
        matches!(err, FitError::InitialNotFinite { vertex: 7 }),
        "{err:?}"
    );
    assert!(err.to_string().contains("vertex 7"), "{err}");
    // The template's own positions as the start are the template's start: the fit runs.
    fit(t, inputs(Some(t.mesh.positions.as_slice())), &correct).expect("a valid initial");
}
