//! Training SCALE: a few seeded steps on a small fixed dataset lower the loss, repeat exactly,
//! and resume from a checkpoint to the same losses as an uninterrupted run; the trained model's
//! evaluation measures; bad options are refused by name.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use common::{cli_args, darts_cli};

use darts::nets::scale::{
    build_dataset, sample_surface, DatasetOptions, FrameConvention, ScaleDataset, UvLayout,
    UvRaster,
};
use darts::nets::scale::{
    cloud_metrics, train, untrained_model, Basis, Sampling, ScaleConfig, ScaleModel, ScaleNet,
    TrainOptions, SHIPPED_BASIS, SHIPPED_INIT_SEED, SHIPPED_RESOLUTION,
};
use darts::nets::shared::{load_safetensors, Split};
use darts::nets::NetsError;
use darts::template::Category;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A skirt over 4 frames (3 train, 1 test), 1,024 points each.
fn dataset() -> &'static ScaleDataset {
    static DATA: OnceLock<ScaleDataset> = OnceLock::new();
    DATA.get_or_init(|| {
        let options = DatasetOptions {
            category: Category::Skirt,
            frames: 0..400,
            stride: 100,
            points: 1024,
            blocks: 4,
            test_every: 4,
            ..DatasetOptions::default()
        };
        build_dataset(root(), &options, None).expect("the small dataset builds")
    })
}

fn raster() -> UvRaster {
    static RASTER: OnceLock<UvRaster> = OnceLock::new();
    RASTER
        .get_or_init(|| {
            let body =
                darts::io::read_trimesh(&root().join("data/makehuman/body_apose.obj")).unwrap();
            let layout =
                UvLayout::from_obj(&root().join("data/makehuman/body_apose_uv.obj"), &body)
                    .unwrap();
            UvRaster::new(&layout, 32).unwrap()
        })
        .clone()
}

/// A small network (the architecture at a quarter of the widths) so that the steps are quick.
fn small_model() -> ScaleModel {
    let config = ScaleConfig {
        filters: 8,
        features: 16,
        hidden: 32,
        color: true,
    };
    ScaleModel::new(
        ScaleNet::new(config, 5).unwrap(),
        raster(),
        FrameConvention::UnitEdges,
        0.1,
    )
    .unwrap()
}

fn options(steps: usize) -> TrainOptions {
    TrainOptions {
        steps,
        batch: 2,
        points_per_patch: 4,
        learning_rate: 1e-3,
        checkpoint_every: 3,
        ..TrainOptions::default()
    }
}

#[test]
fn a_few_seeded_steps_lower_the_loss_and_repeat_exactly() {
    let mut a = small_model();
    let la = train(&mut a, dataset(), &options(12), None, None).unwrap();
    assert_eq!(la.len(), 12);
    let first = la[0].s2m + la[0].m2s;
    let last = la[la.len() - 1].s2m + la[la.len() - 1].m2s;
    assert!(last < 0.5 * first, "chamfer terms {first:e} -> {last:e}");
    let mut b = small_model();
    let lb = train(&mut b, dataset(), &options(12), None, None).unwrap();
    let totals = |l: &[darts::nets::scale::StepLoss]| l.iter().map(|s| s.total).collect::<Vec<_>>();
    assert_eq!(totals(&la), totals(&lb), "seeded training is deterministic");
}

#[test]
fn started_at_the_body_the_surface_basis_begins_near_the_truth_and_training_goes_below_it() {
    let mut pixel = small_model();
    let lp = train(&mut pixel, dataset(), &options(1), None, None).unwrap();
    let mut surface = small_model();
    surface.basis = Basis::Surface;
    surface.net.start_at_body().unwrap();
    surface.refresh().unwrap();
    let o = TrainOptions {
        warmup_steps: 5,
        final_learning_rate: 0.1,
        ..options(24)
    };
    let ls = train(&mut surface, dataset(), &o, None, None).unwrap();
    let chamfer = |s: &darts::nets::scale::StepLoss| s.s2m + s.m2s;
    // The first step measures before any update: the body's own surface against a network's
    // random residuals gathered at the pixels.
    assert!(
        chamfer(&ls[0]) < 0.1 * chamfer(&lp[0]),
        "first step: surface {:e} vs pixel {:e}",
        chamfer(&ls[0]),
        chamfer(&lp[0])
    );
    let last = chamfer(&ls[ls.len() - 1]);
    assert!(
        last < 0.7 * chamfer(&ls[0]),
        "{:e} -> {last:e}",
        chamfer(&ls[0])
    );
}

#[test]
fn a_model_started_at_the_body_first_measures_each_training_frame_s_own_body() {
    // Training frames 1 and 3 (not a prefix of the frames): the first step's loss comes before
    // any update, from the surface basis of the body of the frame it is measured against, so its
    // model-to-scan term is about the undressed body's of those frames (sampled densely here:
    // 0.57 of it, the patch grids being spread as the UV layout is; each frame measured
    // against another frame's body gives 1.75 of it).
    let mut data = dataset().clone();
    data.split = vec![Split::Test, Split::Train, Split::Test, Split::Train];
    let mut m = small_model();
    m.basis = Basis::Surface;
    m.net.start_at_body().unwrap();
    m.refresh().unwrap();
    let first = train(&mut m, &data, &options(1), None, None).unwrap()[0];
    let body_m2s = [1, 3]
        .iter()
        .map(|&i| {
            let mesh = data.body_mesh(i).unwrap();
            let sampled = sample_surface(&mesh, 4096, 3).unwrap();
            cloud_metrics(&sampled, &data.truth[i], 0.1).unwrap().m2s
        })
        .sum::<f64>()
        / 2.0;
    assert!(
        first.m2s < 1.2 * body_m2s && first.m2s > 0.25 * body_m2s,
        "first step m2s {:e} vs the bodies' {body_m2s:e}",
        first.m2s
    );
}

#[test]
fn a_checkpoint_of_the_other_basis_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt.safetensors");
    let mut pixel = small_model();
    train(&mut pixel, dataset(), &options(2), Some(&ckpt), None).unwrap();
    let mut surface = small_model();
    surface.basis = Basis::Surface;
    match train(&mut surface, dataset(), &options(4), Some(&ckpt), None) {
        Err(NetsError::BadFile { path, message }) => {
            assert_eq!(path, ckpt);
            assert!(message.contains("pixel basis"), "{message}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|l| l.len())),
    }
}

#[test]
fn a_checkpoint_resumes_to_the_losses_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt.safetensors");
    // The late terms from the first step, so that stopping at step 3 (a run of 3 steps) and
    // going on to 6 follow the same schedule as one run of 6.
    let o = |steps| TrainOptions {
        late_terms_from: 0.0,
        ..options(steps)
    };
    let mut whole = small_model();
    let all = train(&mut whole, dataset(), &o(6), None, None).unwrap();
    let mut part = small_model();
    train(&mut part, dataset(), &o(3), Some(&ckpt), None).unwrap();
    assert!(ckpt.is_file() && dir.path().join("ckpt.safetensors.adam").is_file());
    let mut resumed = small_model();
    let rest = train(&mut resumed, dataset(), &o(6), Some(&ckpt), None).unwrap();
    assert_eq!(rest.len(), 3, "resumed at step 3");
    for (a, b) in all[3..].iter().zip(&rest) {
        assert_eq!(a.step, b.step);
        assert_eq!(a.total, b.total, "step {}", a.step);
    }
}

#[test]
fn metrics_are_zero_on_the_truth_itself_and_positive_for_the_bare_body() {
    let d = dataset();
    let t = &d.truth[0];
    let same = cloud_metrics(t, t, 0.1).unwrap();
    assert_eq!((same.s2m, same.m2s, same.normal), (0.0, 0.0, 0.0));
    let body = sample_surface(&d.body_mesh(0).unwrap(), t.len(), 1).unwrap();
    let m = cloud_metrics(&body, t, 0.1).unwrap();
    assert!(m.chamfer > 0.0 && m.chamfer == m.s2m + m.m2s && m.normal > 0.0);
}

#[test]
fn a_trained_model_predicts_k_times_16_unit_normal_points() {
    let mut model = small_model();
    train(&mut model, dataset(), &options(2), None, None).unwrap();
    let p = model
        .predict(&dataset().bodies[0], Sampling::Grid(4))
        .unwrap();
    assert_eq!(p.points.len(), 16 * model.raster.n_patches());
    assert!(p
        .points
        .normals
        .iter()
        .all(|n| (n.norm() - 1.0).abs() < 1e-5));
    let u = model
        .predict(&dataset().bodies[0], Sampling::Adaptive(5000))
        .unwrap();
    assert_eq!(u.points.len(), 5000);
}

#[test]
fn bad_training_options_are_refused_by_name() {
    let mut model = small_model();
    for (o, word) in [
        (
            TrainOptions {
                batch: 0,
                ..options(1)
            },
            "batch",
        ),
        (
            TrainOptions {
                learning_rate: f64::NAN,
                ..options(1)
            },
            "learning rate",
        ),
        (
            TrainOptions {
                w_m2s: -1.0,
                ..options(1)
            },
            "w_m2s",
        ),
        (
            TrainOptions {
                points_per_patch: 0,
                ..options(1)
            },
            "points per patch",
        ),
    ] {
        match train(&mut model, dataset(), &o, None, None) {
            Err(NetsError::Invalid(m)) => assert!(m.contains(word), "{m}"),
            other => panic!("{word}: {:?}", other.map(|l| l.len())),
        }
    }
    let mut nan_body = dataset().bodies[0].clone();
    nan_body[10].x = f64::NAN;
    assert!(matches!(
        model.predict(&nan_body, Sampling::Grid(4)),
        Err(NetsError::NonFinitePosition { .. })
    ));
}

#[test]
fn the_learning_rate_warms_up_then_follows_a_half_cosine_to_its_final_fraction() {
    let o = TrainOptions {
        steps: 111,
        learning_rate: 1e-3,
        warmup_steps: 10,
        final_learning_rate: 0.05,
        ..TrainOptions::default()
    };
    let lr: Vec<f64> = (0..o.steps).map(|s| o.learning_rate_at(s)).collect();
    assert!((lr[0] - 1e-4).abs() < 1e-18, "warmup starts at lr / warmup");
    assert!((lr[9] - 1e-3).abs() < 1e-18 && (lr[10] - 1e-3).abs() < 1e-18);
    assert!(
        (lr[60] - 1e-3 * (0.05 + 0.95 * 0.5)).abs() < 1e-15,
        "halfway"
    );
    assert!((lr[110] - 5e-5).abs() < 1e-15, "the last step");
    assert!(lr[..10].windows(2).all(|w| w[0] < w[1]));
    assert!(lr[10..].windows(2).all(|w| w[0] > w[1]));
    // The defaults are S1.2's constant rate.
    let d = TrainOptions::default();
    assert!((0..d.steps).all(|s| d.learning_rate_at(s) == d.learning_rate));
    let bad = TrainOptions {
        final_learning_rate: 0.0,
        ..TrainOptions::default()
    };
    assert!(matches!(bad.check(), Err(NetsError::Invalid(m)) if m.contains("final learning rate")));
}

/// Runs `darts scale train` for one step on the small dataset with `extra` options and reads
/// back its loss curve (the CSV of `--losses`).
fn one_cli_step(dir: &Path, name: &str, extra: &[&str]) -> Vec<Vec<f64>> {
    let data = dir.join("data.safetensors");
    if !data.exists() {
        dataset().save(&data).unwrap();
    }
    let csv = dir.join(format!("{name}.csv"));
    let (model, steps) = (dir.join(format!("{name}.safetensors")), "1");
    let mut args =
        cli_args!["scale", "train", "--steps", steps, "--batch", "1", "--data", data].to_vec();
    args.extend(cli_args!["--losses", csv, "-o", model]);
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    let (ok, err) = darts_cli(&args);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("step,total,s2m,m2s,normal"));
    lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn the_train_command_writes_its_loss_curve_and_weighs_the_normal_term_as_asked() {
    let dir = tempfile::tempdir().unwrap();
    let off = one_cli_step(dir.path(), "off", &["--late-from", "0", "--w-normal", "0"]);
    let on = one_cli_step(dir.path(), "on", &["--late-from", "0", "--w-normal", "2"]);
    let late = one_cli_step(dir.path(), "late", &["--late-from", "1", "--w-normal", "2"]);
    let late_off = one_cli_step(
        dir.path(),
        "late-off",
        &["--late-from", "1", "--w-normal", "0"],
    );
    for rows in [&off, &on, &late, &late_off] {
        assert_eq!(rows.len(), 1, "one row per step");
        assert_eq!(rows[0][0], 1.0);
        assert!(rows[0].iter().all(|v| v.is_finite()), "{rows:?}");
    }
    // The same seeds give the same first step; only the normal term's weight differs.
    let (normal, gap) = (on[0][4], on[0][1] - off[0][1]);
    assert!(
        normal > 0.01,
        "a network started at the body still has a normal error"
    );
    assert!(
        (gap - 2.0 * normal).abs() < 1e-4 * on[0][1],
        "total {} - {} is not 2 x normal {normal}",
        on[0][1],
        off[0][1]
    );
    // Never on: neither the normal nor the color term counts, whatever the normal's weight.
    assert_eq!(late[0][1], late_off[0][1]);
    assert!(late[0][1] < off[0][1], "the color term is off too");
    // Run again, the finished run trains nothing and keeps the curve of the run that trained.
    let again = one_cli_step(dir.path(), "on", &["--late-from", "0", "--w-normal", "2"]);
    assert_eq!(again, on, "the loss curve of the finished run is kept");
}

#[test]
fn the_tangential_term_weighs_the_residual_s_part_in_the_face_plane() {
    // One step of a random network in both bases: the first step's total is measured before any
    // update, so the totals differ by the weighted term alone.
    for basis in [Basis::Pixel, Basis::Surface] {
        let first_total = |w_rgl: f64, w_tangent: f64| {
            let mut m = small_model();
            m.basis = basis;
            m.refresh().unwrap();
            let o = TrainOptions {
                w_rgl,
                w_tangent,
                ..options(1)
            };
            train(&mut m, dataset(), &o, None, None).unwrap()[0].total
        };
        let none = first_total(0.0, 0.0);
        let whole = first_total(1e2, 0.0) - none;
        let tangent = first_total(0.0, 1e2) - none;
        let tangent2 = first_total(0.0, 2e2) - none;
        // |T r|^2 = |T (x, y, 0)|^2 + |T (0, 0, z)|^2: the normal is orthogonal to the plane.
        assert!(
            tangent > 0.0 && tangent < whole,
            "{basis:?}: tangential {tangent:e}, whole {whole:e}"
        );
        assert!(
            (tangent2 - 2.0 * tangent).abs() < 1e-3 * tangent2,
            "{basis:?}: linear in its weight ({tangent:e}, {tangent2:e})"
        );
    }
}

#[test]
fn the_train_command_with_its_defaults_trains_what_the_library_recipe_trains() {
    // `darts scale train` adds nothing but parsing: its defaults are `TrainOptions::shipped()`
    // on the shipped recipe's untrained model, so three steps of each give the same tensors.
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data.safetensors");
    dataset().save(&data).unwrap();
    let cli = dir.path().join("cli.safetensors");
    let (ok, err) = darts_cli(cli_args![
        "scale", "train", "--steps", "3", "--data", data, "-o", cli
    ]);
    assert!(ok, "{err}");

    let body = darts::io::read_trimesh(&root().join("data/makehuman/body_apose.obj")).unwrap();
    let layout =
        UvLayout::from_obj(&root().join("data/makehuman/body_apose_uv.obj"), &body).unwrap();
    let raster = UvRaster::new(&layout, SHIPPED_RESOLUTION).unwrap();
    let mut model = untrained_model(raster, SHIPPED_BASIS, SHIPPED_INIT_SEED).unwrap();
    let lib = dir.path().join("lib.safetensors");
    let options = TrainOptions {
        steps: 3,
        ..TrainOptions::shipped()
    };
    let data = ScaleDataset::load(&data).unwrap();
    train(&mut model, &data, &options, Some(&lib), None).unwrap();

    let (a, meta_a) = load_safetensors(&cli).unwrap();
    let (b, meta_b) = load_safetensors(&lib).unwrap();
    assert_eq!(meta_a, meta_b, "the files' headers");
    assert_eq!(
        a.keys().collect::<std::collections::BTreeSet<_>>(),
        b.keys().collect::<std::collections::BTreeSet<_>>()
    );
    for (name, t) in &a {
        let x: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        let y: Vec<f32> = b[name].flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(x, y, "tensor {name}");
    }
}
