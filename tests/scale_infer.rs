//! `darts scale infer` and the patch seam on an untrained SCALE model: point counts of every
//! sampling, unit normals, the oriented PLY read back, both outputs or neither, typed errors for
//! bad inputs, and a fit onto a prediction.
#![cfg(feature = "nets")]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use darts::anim::Pose;
use darts::fit::{fit_files, FitFiles, FitOptions};
use darts::math::Vec3;
use darts::nets::scale::infer::{infer, write_inference, BodyFiles, PoseChoice, ScaleBody};
use darts::nets::scale::{Basis, Sampling, ScaleConfig, ScaleModel, ScaleNet};
use darts::nets::scale::{FrameConvention, PatchSource, SampledScale, UvRaster};
use darts::nets::NetsError;
use darts::template::{Category, Template};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn body() -> &'static ScaleBody {
    static BODY: OnceLock<ScaleBody> = OnceLock::new();
    BODY.get_or_init(|| ScaleBody::load(&BodyFiles::bundled(root())).expect("bundled body"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("darts-nets-infer-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temporary directory");
    dir
}

/// An untrained model (seeded) saved as a darts model file, and the file.
fn model() -> &'static (ScaleModel, PathBuf) {
    static MODEL: OnceLock<(ScaleModel, PathBuf)> = OnceLock::new();
    MODEL.get_or_init(|| {
        let net = ScaleNet::new(ScaleConfig::default(), 7).expect("network");
        let raster = UvRaster::new(&body().layout, 32).expect("raster");
        let m = ScaleModel::new(net, raster, FrameConvention::UnitEdges, 0.1).expect("model");
        let path = temp_dir("model").join("untrained.safetensors");
        m.save(&path, HashMap::new()).expect("save");
        (
            ScaleModel::load(&path, &body().layout).expect("load back"),
            path,
        )
    })
}

fn k() -> usize {
    model().0.raster.flat_indices().len()
}

fn rest_positions() -> Vec<Vec3> {
    body()
        .normalized_positions(&Pose::rest(body().rig.len()))
        .expect("rest pose")
}

#[test]
fn grid_sampling_gives_sixteen_points_per_patch_with_unit_normals_and_triangles() {
    let (m, _) = model();
    let r = infer(m, body(), &Pose::rest(body().rig.len()), Sampling::Grid(4)).unwrap();
    let p = &r.patches;
    assert_eq!(k(), 637, "darts' valid pixels at 32x32");
    assert_eq!(p.points.len(), k() * 16);
    assert_eq!(p.n_patches(), k());
    assert_eq!(p.triangles.len() + r.dropped_triangles, k() * 18);
    for n in &p.points.normals {
        assert!((n.norm() - 1.0).abs() < 1e-6, "normal {n:?} is not unit");
    }
    // The seam gives the same points for the default sampling.
    let seam = m.patches(&rest_positions()).unwrap();
    assert_eq!(seam.points.len(), k() * 16);
    assert_eq!(seam.triangles.len(), k() * 18);
}

#[test]
fn the_surface_basis_starts_each_point_on_the_body_under_its_own_uv() {
    // The same network with both bases, so the same residuals r: a pixel-basis point is
    // `t_k + T_k r` (its pixel's point and frame), a surface-basis one `s + T_s r` with `s` the
    // body point under its (p, q) in the pixel's UV square and `T_s` the frame of the face there.
    let (pixel, path) = model();
    let mut surface = ScaleModel::load(path, &body().layout).unwrap();
    assert_eq!(
        surface.basis,
        Basis::Pixel,
        "the file was saved with the pixel basis"
    );
    surface.basis = Basis::Surface;
    let saved = temp_dir("surface").join("surface.safetensors");
    surface.save(&saved, HashMap::new()).unwrap();
    let mut surface = ScaleModel::load(&saved, &body().layout).unwrap();
    assert_eq!(
        surface.basis,
        Basis::Surface,
        "the basis is kept in the file"
    );
    let x = rest_positions();
    let a = pixel.predict(&x, Sampling::Grid(4)).unwrap();
    let b = surface.predict(&x, Sampling::Grid(4)).unwrap();
    let base = pixel.raster.posmap(&x).unwrap().points;
    let grid = darts::nets::scale::regular_grid(4);
    let pixel_frames =
        darts::nets::scale::pixel_frames(&pixel.raster, &x, FrameConvention::UnitEdges).unwrap();
    let mut spread = Vec::new();
    assert_eq!(base.len(), k());
    for (k, pixel_point) in base.iter().enumerate() {
        let places: Vec<_> = grid
            .iter()
            .map(|&pq| surface.raster.surface_point(k, pq))
            .collect();
        let faces: Vec<_> = places.iter().map(|p| p.0).collect();
        let frames = darts::nets::scale::face_frames(
            &surface.raster,
            &x,
            &faces,
            FrameConvention::UnitEdges,
        )
        .unwrap();
        let on_body: Vec<Vec3> = places
            .iter()
            .map(|&(face, bary)| {
                let [i, j, l] = body().layout.triangles()[face.idx()];
                x[i.idx()] * bary[0] + x[j.idx()] * bary[1] + x[l.idx()] * bary[2]
            })
            .collect();
        let to_local = pixel_frames[k].try_inverse().unwrap();
        for (m, t) in on_body.iter().enumerate() {
            let i = 16 * k + m;
            let r = to_local * (a.points.points[i] - pixel_point);
            let expected = t + frames[m] * r;
            assert!(
                (b.points.points[i] - expected).norm() < 1e-6,
                "patch {k} point {m}: {:?} vs {expected:?}",
                b.points.points[i]
            );
        }
        spread.push((on_body[0] - on_body[15]).norm());
    }
    // With the residual output zeroed, the untrained network predicts the basis itself: the
    // undressed body's surface under the patches' grids.
    surface.net.start_at_body().unwrap();
    surface.refresh().unwrap();
    let c = surface.predict(&x, Sampling::Grid(4)).unwrap();
    for (i, (p, q)) in c.points.points.iter().zip(&b.points.points).enumerate() {
        let (k, m) = (i / 16, i % 16);
        let (face, bary) = surface.raster.surface_point(k, grid[m]);
        let [u, v, w] = body().layout.triangles()[face.idx()];
        let t = x[u.idx()] * bary[0] + x[v.idx()] * bary[1] + x[w.idx()] * bary[2];
        assert!(
            (p - t).norm() < 1e-12,
            "point {i} is {:e} off the body",
            (p - t).norm()
        );
        assert!(
            (q - t).norm() > 0.0,
            "the seeded residuals did move point {i}"
        );
        // Its normal is the body face's there: the frame's third axis.
        let n = darts::nets::scale::face_frames(
            &surface.raster,
            &x,
            &[face],
            FrameConvention::UnitEdges,
        )
        .unwrap()[0]
            .column(2)
            .into_owned();
        assert!(
            (c.points.normals[i] - n).norm() < 1e-6,
            "normal of point {i}"
        );
        // `start` is that undressed body at the samples, for the trained network as well: the
        // seeded prediction `b` starts where the zeroed one lands.
        for start in [&c.start, &b.start] {
            assert!((start.points[i] - t).norm() < 1e-12, "start of point {i}");
            assert!((start.normals[i] - n).norm() < 1e-6, "start normal {i}");
        }
    }
    assert_eq!(c.start.len(), c.points.len());
    // Every sampling starts each point on the body under its own place: uniform (two counts,
    // located once per model and reused) and adaptive (counts by area, located per point).
    for sampling in [
        Sampling::Uniform(1000),
        Sampling::Uniform(1000),
        Sampling::Adaptive(999),
    ] {
        let p = surface.predict(&x, sampling).unwrap();
        let mut seen = vec![0usize; k()];
        for i in 0..p.points.len() {
            seen[p.patch_of_point[i] as usize] += 1;
        }
        let mut i = 0;
        for (k, &count) in seen.iter().enumerate() {
            for pq in darts::nets::scale::patch_samples(count) {
                let (face, bary) = surface.raster.surface_point(k, pq);
                let [u, v, w] = body().layout.triangles()[face.idx()];
                let t = x[u.idx()] * bary[0] + x[v.idx()] * bary[1] + x[w.idx()] * bary[2];
                assert!(
                    (p.points.points[i] - t).norm() < 1e-12,
                    "{sampling:?} point {i}"
                );
                i += 1;
            }
        }
        assert_eq!(i, p.points.len());
    }
    // A patch's basis spans about a pixel of the layout on the body: about 1 cm to 10 cm for
    // the 32 x 32 map of a 1.7 m body (decimetres).
    spread.sort_by(f64::total_cmp);
    let median = spread[spread.len() / 2];
    assert!((0.1..1.0).contains(&median), "median diagonal {median} dm");
    assert!("corner".parse::<Basis>().is_err());
}

#[test]
fn uniform_and_adaptive_sampling_give_exactly_n_points() {
    let (m, _) = model();
    let positions = rest_positions();
    for sampling in [
        Sampling::Uniform(12768),
        Sampling::Uniform(1000),
        Sampling::Adaptive(12768),
        Sampling::Adaptive(999),
    ] {
        let n = match sampling {
            Sampling::Uniform(n) | Sampling::Adaptive(n) => n,
            Sampling::Grid(_) => unreachable!("only totals here"),
        };
        let p = SampledScale { model: m, sampling }
            .patches(&positions)
            .unwrap();
        assert_eq!(p.points.len(), n, "{sampling:?}");
        assert_eq!(p.patch_of_point.len(), n);
        assert!(p.triangles.is_empty(), "no triangles without a grid");
        assert!(p
            .points
            .normals
            .iter()
            .all(|v| (v.norm() - 1.0).abs() < 1e-6));
    }
}

#[test]
fn the_ply_reads_back_as_a_valid_mesh() {
    let (m, _) = model();
    let r = infer(m, body(), &Pose::rest(body().rig.len()), Sampling::Grid(4)).unwrap();
    let dir = temp_dir("ply");
    let ply = dir.join("points.ply");
    let png = dir.join("points.png");
    write_inference(&r, &ply, Some(&png)).unwrap();
    let file = darts::io::read_mesh_file(&ply).unwrap();
    assert_eq!(
        file.positions, r.patches.points.points,
        "positions are written as doubles"
    );
    assert_eq!(file.faces.len(), r.patches.triangles.len());
    for (f, t) in file.faces.iter().zip(&r.patches.triangles) {
        assert_eq!(f, t.map(|i| i as u32).as_slice());
    }
    let mesh = darts::io::read_trimesh(&ply).expect("the strict reader accepts the patch soup");
    assert_eq!(mesh.n_vertices(), r.patches.points.len());
    let img = image::open(&png).unwrap();
    assert!(img.width() > 0 && img.height() > 0);
}

#[test]
fn oriented_ply_round_trips_points_without_faces() {
    let dir = temp_dir("oriented");
    let path = dir.join("few.ply");
    let points = vec![Vec3::new(0.1, 0.2, 0.3), Vec3::new(-1.0, 2.5, 1e-9)];
    let normals = vec![Vec3::z(), Vec3::x()];
    darts::io::ply::write_oriented_ply(&path, &points, &normals, &[[0.0, 0.5, 1.0]; 2], &[])
        .unwrap();
    let file = darts::io::read_mesh_file(&path).unwrap();
    assert_eq!(file.positions, points);
    assert_eq!(file.faces.len(), 0);
    // Mismatched lengths and a foreign index are refused, and nothing is written.
    let bad = dir.join("bad.ply");
    assert!(
        darts::io::ply::write_oriented_ply(&bad, &points, &normals[..1], &[[0.0; 3]; 2], &[])
            .is_err()
    );
    assert!(darts::io::ply::write_oriented_ply(
        &bad,
        &points,
        &normals,
        &[[0.0; 3]; 2],
        &[[0, 1, 2]]
    )
    .is_err());
    assert!(!bad.exists());
}

#[test]
fn outputs_are_all_or_none_when_the_png_cannot_be_written() {
    let (m, _) = model();
    let r = infer(m, body(), &Pose::rest(body().rig.len()), Sampling::Grid(2)).unwrap();
    let dir = temp_dir("all-or-none");
    let ply = dir.join("points.ply");
    // A folder where the PNG should go: its temporary is written, the rename onto it fails.
    let png = dir.join("points.png");
    std::fs::create_dir(&png).unwrap();
    let e = write_inference(&r, &ply, Some(&png)).unwrap_err();
    assert!(
        matches!(e, darts::Error::File(darts::io::FileError::Io { .. })),
        "{e}"
    );
    assert!(!ply.exists(), "the PLY must not appear without the PNG");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n != "points.png")
        .collect();
    assert!(left.is_empty(), "temporaries left: {left:?}");
}

#[test]
fn bad_inputs_give_typed_errors() {
    let (m, path) = model();
    let mut positions = rest_positions();
    positions[5].y = f64::NAN;
    let e = m.predict(&positions, Sampling::Grid(4)).err().unwrap();
    assert!(matches!(e, NetsError::NonFinitePosition { .. }), "{e}");

    let motion = root().join("data/motion/01_01.bvh");
    let e = PoseChoice::parse(Some("100000"), &motion)
        .pose(&body().rig)
        .unwrap_err();
    assert!(
        matches!(&e, darts::Error::Nets(NetsError::Invalid(m)) if m.contains("pose frame 100000") && m.contains("0..2752")),
        "{e}"
    );

    let dir = temp_dir("bad-inputs");
    let pose = dir.join("nan.json");
    std::fs::write(&pose, r#"{"bone_rotations": {"Hips": [NaN, 0, 0]}}"#).unwrap();
    assert!(matches!(
        PoseChoice::parse(pose.to_str(), &motion).pose(&body().rig),
        Err(darts::Error::Anim(_))
    ));
    let missing = dir.join("missing.safetensors");
    assert!(ScaleModel::load(&missing, &body().layout).is_err());
    let not_model = dir.join("not-a-model.safetensors");
    std::fs::write(&not_model, b"this is not a model").unwrap();
    assert!(ScaleModel::load(&not_model, &body().layout).is_err());
    assert!(path.exists());
}

#[test]
fn a_motion_frame_is_predicted_in_the_body_frame() {
    let (m, _) = model();
    let motion = root().join("data/motion/01_01.bvh");
    let pose = PoseChoice::parse(Some("120"), &motion)
        .pose(&body().rig)
        .unwrap();
    let r = infer(m, body(), &pose, Sampling::Grid(4)).unwrap();
    // Points stay near the body: within its bounding box grown by a metre.
    let b = body().body.positions.as_slice();
    let (lo, hi) = b
        .iter()
        .fold((b[0], b[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    for p in &r.patches.points.points {
        assert!(p.iter().all(|x| x.is_finite()));
        assert!(
            (0..3).all(|a| p[a] > lo[a] - 10.0 && p[a] < hi[a] + 10.0),
            "{p:?}"
        );
    }
}

#[test]
fn the_fit_runs_on_a_prediction_as_scan() {
    let (m, _) = model();
    let r = infer(m, body(), &Pose::rest(body().rig.len()), Sampling::Grid(4)).unwrap();
    let dir = temp_dir("fit");
    let scan = dir.join("points.ply");
    write_inference(&r, &scan, None).unwrap();
    let library = root().join("data/templates");
    let skirt = Template::load(&library, Category::Skirt).unwrap();
    let lines = dir.join("lines.json");
    darts::fit::files::write_target_lines(&lines, &skirt.lines).unwrap();
    let mut files = FitFiles::new(
        Category::Skirt,
        library,
        lines,
        root().join("data/makehuman/body_apose.obj"),
        dir.join("fit"),
    );
    files.scan = Some(scan);
    let options = FitOptions {
        max_iterations: 3,
        ..FitOptions::default()
    };
    let fit = fit_files(&files, &options, None).expect("the fit accepts a SCALE prediction");
    assert!(fit.report.iterations <= 3);
    assert!(dir.join("fit").join("skirt.obj").exists());
}

#[test]
fn the_command_line_writes_both_files_or_fails_cleanly() {
    let (_, weights) = model();
    let dir = temp_dir("cli");
    let darts = env!("CARGO_BIN_EXE_darts");
    let ply = dir.join("p.ply");
    let png = dir.join("p.png");
    let out = Command::new(darts)
        .current_dir(root())
        .args(["scale", "infer", "--pose", "30", "--sampling", "grid:3"])
        .arg("--weights")
        .arg(weights)
        .arg("-o")
        .arg(&ply)
        .arg("--png")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&format!("{} points on {} patches", k() * 9, k())),
        "{stdout}"
    );
    assert!(ply.exists() && png.exists());
    for bad in [
        vec!["--weights", "/nonexistent/w.safetensors"],
        vec!["--weights", "Cargo.toml"],
        vec!["--pose", "99999"],
        vec!["--sampling", "grid:0"],
    ] {
        let mut args = vec!["scale", "infer", "-o"];
        let target = dir.join("bad.ply");
        let target = target.to_str().unwrap();
        args.push(target);
        let w = weights.to_str().unwrap();
        if !bad.contains(&"--weights") {
            args.extend(["--weights", w]);
        }
        args.extend(bad.iter());
        let out = Command::new(darts)
            .current_dir(root())
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(!dir.join("bad.ply").exists());
    }
}

/// The official-format fixtures of `tests/oracle/scale_oracle.py`: a checkpoint (`model_state`,
/// conditional batch norm) and its latent-code file.
fn official() -> (PathBuf, PathBuf) {
    let d = root().join("tests/fixtures/scale");
    (d.join("official.pt"), d.join("official_latent.pt"))
}

/// `darts scale infer --weights official.pt --latent latent.pt` predicts what the library's
/// official loader predicts (the rest pose, grid:4); `darts scale eval` measures the same model;
/// without `--latent` the checkpoint is refused, saying so.
#[test]
fn an_official_checkpoint_with_its_latent_file_runs_from_the_command_line() {
    let (pt, latent) = official();
    let dir = temp_dir("official");
    let ply = dir.join("official.ply");
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_darts"))
            .current_dir(root())
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(&[
        "scale".as_ref(),
        "infer".as_ref(),
        "--weights".as_ref(),
        pt.as_os_str(),
        "--latent".as_ref(),
        latent.as_os_str(),
        "-o".as_ref(),
        ply.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let model = ScaleModel::load_official(&pt, &latent, &body().layout).unwrap();
    assert_eq!(model.convention, FrameConvention::Official);
    let expected = infer(
        &model,
        body(),
        &Pose::rest(body().rig.len()),
        Sampling::Grid(4),
    )
    .unwrap();
    let written = darts::io::read_mesh_file(&ply).unwrap();
    let want = &expected.patches.points.points;
    assert_eq!(written.positions.len(), want.len());
    let worst = written
        .positions
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "the written points differ by {worst}");
    // Without the latent code (zero), the folded batch norm is another: the points differ.
    let zero = ScaleModel::new(
        ScaleNet::load(&pt, None).unwrap(),
        UvRaster::new(&body().layout, 32).unwrap(),
        FrameConvention::Official,
        0.1,
    )
    .unwrap();
    let z = infer(
        &zero,
        body(),
        &Pose::rest(body().rig.len()),
        Sampling::Grid(4),
    )
    .unwrap();
    assert!(
        z.patches.points.points != *want,
        "the latent file is not used"
    );

    // scale eval on a two-frame dataset.
    let data = dir.join("d.safetensors");
    let out = run(&[
        "scale".as_ref(),
        "data".as_ref(),
        "--frames".as_ref(),
        "0..24".as_ref(),
        "--points".as_ref(),
        "512".as_ref(),
        "-o".as_ref(),
        data.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = dir.join("eval.json");
    let out = run(&[
        "scale".as_ref(),
        "eval".as_ref(),
        "--data".as_ref(),
        data.as_os_str(),
        "--weights".as_ref(),
        pt.as_os_str(),
        "--latent".as_ref(),
        latent.as_os_str(),
        "--json".as_ref(),
        json.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(json.is_file());

    // A PyTorch checkpoint without its latent file.
    let out = run(&[
        "scale".as_ref(),
        "infer".as_ref(),
        "--weights".as_ref(),
        pt.as_os_str(),
        "-o".as_ref(),
        dir.join("no.ply").as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("official.pt: a PyTorch checkpoint") && err.contains("--latent"),
        "{err}"
    );
    assert!(!dir.join("no.ply").exists());
}
