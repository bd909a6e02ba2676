//! The feature-line regressor from the command line, as its users meet it: `darts regress data`,
//! `train` (resumable), `eval`, `predict`, `export`, `eval-reconstruct` and `darts reconstruct`
//! on a small dataset; clear errors for bad input; and the shipped model, which reconstructs the
//! bundled image out of the box and beats the untranslated template on garments it never saw.

#![cfg(feature = "nets")]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use darts::fit::files::read_target_lines;
use darts::lines::{chamfer, ChamferDistance, ChamferOptions, FeatureLine};
use darts::nets::regress::{RegressNet, RegressTemplates, LINE_SLOTS};
use darts::template::Category;

use common::differing_share;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn darts(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("darts runs")
}

/// Runs darts and returns its stdout; fails the test with stderr when it fails.
fn ok(args: &[&str]) -> String {
    let out = darts(args);
    assert!(
        out.status.success(),
        "darts {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs darts expecting a failure; returns stderr.
fn fails(args: &[&str]) -> String {
    let out = darts(args);
    assert!(!out.status.success(), "darts {args:?} should have failed");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 36-sample dataset of 32 x 32 images (the A-pose and one clip frame, 3 warps per category,
/// one held out) and 4 training steps on it, made once.
struct Small {
    _dir: tempfile::TempDir,
    data: PathBuf,
    weights: PathBuf,
    work: PathBuf,
}

fn small() -> &'static Small {
    static SMALL: OnceLock<Small> = OnceLock::new();
    SMALL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        let weights = dir.path().join("w.safetensors");
        ok(&[
            "regress",
            "data",
            "-o",
            s(&data),
            "--count",
            "36",
            "--size",
            "32",
            "--warps",
            "3",
            "--held-out",
            "1",
            "--poses",
            "a-pose,clip:1",
            "--sheet",
            "2",
        ]);
        ok(&[
            "regress",
            "train",
            "--data",
            s(&data),
            "--weights",
            s(&weights),
            "--max-steps",
            "4",
            "--batch",
            "4",
            "--checkpoint-every",
            "2",
        ]);
        Small {
            work: dir.path().to_path_buf(),
            _dir: dir,
            data,
            weights,
        }
    })
}

/// Sample `k` of the small dataset exported into the folder `name` (`darts regress export`).
fn export(sm: &Small, k: usize, name: &str) -> PathBuf {
    let ex = sm.work.join(name);
    let k = k.to_string();
    ok(&[
        "regress",
        "export",
        "--data",
        s(&sm.data),
        "--sample",
        &k,
        "-o",
        s(&ex),
    ]);
    ex
}

fn euclidean_chamfer(a: &[darts::math::Vec3], b: &[darts::math::Vec3]) -> f64 {
    let options = ChamferOptions {
        distance: ChamferDistance::Euclidean,
        ..ChamferOptions::default()
    };
    chamfer(a, b, &options).unwrap().value
}

/// The mean chamfer of `lines` to the same-named lines of `truth`.
fn mean_chamfer(lines: &[FeatureLine], truth: &[FeatureLine]) -> f64 {
    let mut sum = 0.0;
    for l in lines {
        let t = truth.iter().find(|t| t.name == l.name).expect("same names");
        sum += euclidean_chamfer(&l.points, &t.points);
    }
    sum / lines.len() as f64
}

#[test]
fn the_line_slots_are_the_librarys_thirteen_lines_in_spec_order() {
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo("data/templates/spec.json")).unwrap())
            .unwrap();
    let names: Vec<&str> = spec["lines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, LINE_SLOTS);
    let templates = RegressTemplates::load(&repo("")).unwrap();
    for c in Category::ALL {
        let lines = templates.of(c);
        assert!(!lines.is_empty(), "{c} has lines");
        for (slot, line) in lines {
            assert_eq!(LINE_SLOTS[*slot], line.name, "{c}: the slot names the line");
        }
    }
}

#[test]
fn training_writes_resumable_checkpoints_and_reports_its_throughput() {
    let sm = small();
    assert!(sm.weights.is_file());
    assert!(
        sm.weights.with_extension("safetensors.adam").is_file() || {
            let mut a = sm.weights.clone().into_os_string();
            a.push(".adam");
            Path::new(&a).is_file()
        }
    );
    let copy = sm.work.join("resumed.safetensors");
    std::fs::copy(&sm.weights, &copy).unwrap();
    let mut adam_from = sm.weights.clone().into_os_string();
    adam_from.push(".adam");
    let mut adam_to = copy.clone().into_os_string();
    adam_to.push(".adam");
    std::fs::copy(&adam_from, &adam_to).unwrap();
    let log = sm.work.join("resumed.json");
    let train_to_step_6 = |extra: &[&str]| {
        let mut args = vec![
            "regress",
            "train",
            "--data",
            s(&sm.data),
            "--weights",
            s(&copy),
            "--max-steps",
            "6",
            "--batch",
            "4",
        ];
        args.extend_from_slice(extra);
        ok(&args)
    };
    let out = train_to_step_6(&["--log", s(&log)]);
    assert!(
        out.contains("steps 5..=6 of 6"),
        "resumed after step 4: {out}"
    );
    assert!(out.contains("images/s"), "{out}");
    let steps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&log).unwrap()).unwrap();
    let steps = steps.as_array().unwrap();
    assert_eq!(steps.len(), 2);
    assert_eq!(steps[0]["step"], 5);
    assert!(steps[1]["terms"]["total"].as_f64().unwrap().is_finite());
    let again = train_to_step_6(&[]);
    assert!(again.contains("nothing to do"), "{again}");
}

#[test]
fn eval_reports_template_stm_and_prediction_per_line_and_accuracy_per_category() {
    let sm = small();
    let json = sm.work.join("eval.json");
    let out = ok(&[
        "regress",
        "eval",
        "--data",
        s(&sm.data),
        "--weights",
        s(&sm.weights),
        "-o",
        s(&json),
    ]);
    assert!(out.contains("template") && out.contains("prediction") && out.contains("accuracy"));
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let lines = eval["lines"].as_u64().unwrap();
    assert!(lines > 0);
    assert!(eval["template"].as_f64().unwrap() > 0.0);
    assert!(eval["prediction"].as_f64().unwrap().is_finite());
    let images: u64 = eval["categories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["samples"].as_u64().unwrap())
        .sum();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sm.data.join("manifest.json")).unwrap())
            .unwrap();
    let test = manifest["samples"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["split"] == "test")
        .count() as u64;
    assert!(test > 0);
    assert_eq!(images, test, "every held-out image is evaluated once");
}

#[test]
fn predict_and_reconstruct_run_on_an_exported_sample() {
    let sm = small();
    let ex = export(sm, 8, "export");
    let sample: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ex.join("sample.json")).unwrap()).unwrap();
    let category = sample["record"]["category"].as_str().unwrap().to_string();
    let lines = sm.work.join("predicted.json");
    let image = ex.join("image.png");
    let camera = ex.join("camera.json");
    let out = ok(&[
        "regress",
        "predict",
        "--image",
        s(&image),
        "--camera",
        s(&camera),
        "--weights",
        s(&sm.weights),
        "--category",
        &category,
        "-o",
        s(&lines),
    ]);
    assert!(out.contains(&category), "{out}");
    let predicted = read_target_lines(&lines).unwrap();
    let truth = read_target_lines(&ex.join("lines.json")).unwrap();
    let names = |ls: &[FeatureLine]| ls.iter().map(|l| l.name.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&predicted),
        names(&truth),
        "the category's lines, in template order"
    );
    let rec = sm.work.join("reconstructed");
    let out = ok(&[
        "reconstruct",
        s(&image),
        "--camera",
        s(&camera),
        "--weights",
        s(&sm.weights),
        "--category",
        &category,
        "--iters",
        "20",
        "-o",
        s(&rec),
    ]);
    assert!(
        out.contains("silhouette on"),
        "the alpha channel is the mask: {out}"
    );
    for f in [
        format!("{category}.obj"),
        format!("{category}.json"),
        "lines.json".into(),
        "camera.json".into(),
        "report.json".into(),
        "reconstruct.png".into(),
    ] {
        assert!(rec.join(&f).is_file(), "{f} written");
    }
    let picture = image::open(rec.join("reconstruct.png")).unwrap();
    assert!(picture.width() > 3 * 200, "three panels");
}

#[test]
fn bad_input_gives_clear_errors() {
    let sm = small();
    let ex = export(sm, 0, "export-bad");
    let camera = ex.join("camera.json");
    let image = ex.join("image.png");
    let out = sm.work.join("bad-out.json");
    let predict = |image: &Path, camera: &Path, weights: &Path| {
        fails(&[
            "regress",
            "predict",
            "--image",
            s(image),
            "--camera",
            s(camera),
            "--weights",
            s(weights),
            "-o",
            s(&out),
        ])
    };
    // An image of another size than the network's.
    let big = sm.work.join("big.png");
    image::RgbImage::new(40, 40).save(&big).unwrap();
    let e = predict(&big, &camera, &sm.weights);
    assert!(
        e.contains("big.png") && e.contains("40 x 40") && e.contains("32 x 32"),
        "{e}"
    );
    // An image with other channels.
    let gray = sm.work.join("gray.png");
    image::GrayImage::new(32, 32).save(&gray).unwrap();
    let e = predict(&gray, &camera, &sm.weights);
    assert!(e.contains("gray.png") && e.contains("RGB"), "{e}");
    // A missing camera.
    let e = predict(&image, Path::new("no-such-camera.json"), &sm.weights);
    assert!(e.contains("no-such-camera.json"), "{e}");
    // Weights that are not a regressor's.
    let e = predict(&image, &camera, &repo("data/scale/skirt.safetensors"));
    assert!(e.contains("not feature-line regressor weights"), "{e}");
    // An unknown category.
    let e = fails(&[
        "reconstruct",
        s(&image),
        "--camera",
        s(&camera),
        "--weights",
        s(&sm.weights),
        "--category",
        "cape",
        "-o",
        s(&sm.work.join("x")),
    ]);
    assert!(
        e.contains("cape") && e.contains("long-sleeve-dress"),
        "lists the known: {e}"
    );
    // Resuming weights of another configuration.
    let e = fails(&[
        "regress",
        "train",
        "--data",
        s(&sm.data),
        "--weights",
        s(&sm.weights),
        "--max-steps",
        "5",
        "--batch",
        "4",
        "--crbs",
        "1",
    ]);
    assert!(e.contains("another configuration"), "{e}");
    assert!(!out.exists(), "no output after a failure");
}

/// The shipped model and the bundled image.
fn shipped() -> RegressNet {
    RegressNet::load(&repo("data/regress/weights.safetensors")).expect("the shipped weights load")
}

#[test]
fn the_shipped_model_reconstructs_the_bundled_image_out_of_the_box() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let out = ok(&[
        "reconstruct",
        "data/regress/image.png",
        "--camera",
        "data/regress/camera.json",
        "-o",
        s(&out_dir),
    ]);
    let sample: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo("data/regress/sample.json")).unwrap())
            .unwrap();
    let category = sample["record"]["category"].as_str().unwrap();
    assert!(
        out.starts_with(&format!("reconstruct: {category} ")),
        "classified: {out}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["classified"], category);
    // The predicted lines (written in the library frame) are nearer the truth than the template's.
    let templates = RegressTemplates::load(&repo("")).unwrap();
    let origin = templates.origin;
    let truth: Vec<FeatureLine> = read_target_lines(&repo("data/regress/lines.json"))
        .unwrap()
        .into_iter()
        .map(|l| FeatureLine {
            points: l.points.iter().map(|p| p + origin).collect(),
            ..l
        })
        .collect();
    let predicted = read_target_lines(&out_dir.join("lines.json")).unwrap();
    let c: Category = category.parse().unwrap();
    let template = darts::template::Template::load(&repo("data/templates"), c).unwrap();
    let (p, t) = (
        mean_chamfer(&predicted, &truth),
        mean_chamfer(&template.lines, &truth),
    );
    assert!(
        p < 0.8 * t,
        "predicted lines {p:.3} dm vs template {t:.3} dm from the truth"
    );
    assert!(shipped().config.width == 64);
}

#[test]
fn the_shipped_model_beats_the_template_on_garments_and_views_it_never_saw() {
    // A fresh dataset with another seed: other warps, other viewpoints, other lights.
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    ok(&[
        "regress",
        "data",
        "-o",
        s(&data),
        "--count",
        "54",
        "--size",
        "64",
        "--warps",
        "3",
        "--held-out",
        "2",
        "--seed",
        "99",
        "--sheet",
        "1",
    ]);
    let json = dir.path().join("eval.json");
    let png = dir.path().join("lines.png");
    ok(&[
        "regress",
        "eval",
        "--data",
        s(&data),
        "-o",
        s(&json),
        "--png",
        s(&png),
    ]);
    let share = differing_share(&png, &repo("docs/regress_lines.png"));
    assert!(
        share < 0.01,
        "docs/regress_lines.png is stale ({:.2}% of its pixels differ): run scripts/docs_pictures.sh",
        100.0 * share
    );
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let (t, p) = (
        eval["template"].as_f64().unwrap(),
        eval["prediction"].as_f64().unwrap(),
    );
    assert!(p < 0.85 * t, "prediction {p:.3} dm vs template {t:.3} dm");
    let (correct, n) = eval["categories"]
        .as_array()
        .unwrap()
        .iter()
        .fold((0, 0), |(c, n), x| {
            (
                c + x["correct"].as_u64().unwrap(),
                n + x["samples"].as_u64().unwrap(),
            )
        });
    assert!(
        correct * 2 > n,
        "the classifier is right on most images: {correct}/{n}"
    );
}

#[test]
fn the_train_command_with_its_defaults_trains_what_the_library_recipe_trains() {
    // `darts regress train` adds nothing but parsing: with its defaults (and the small set-up's
    // steps, batch and checkpoints) it trains `RegressTrainOptions::shipped()` on the `small`
    // configuration, so the library gives the same tensors.
    use darts::nets::regress::dataset::RegressDataset;
    use darts::nets::regress::{train, ConfigOverrides, RegressConfig, RegressTrainOptions};
    use darts::nets::shared::{load_safetensors, Split};
    let sm = small();
    let data = RegressDataset::load(&sm.data).unwrap();
    let samples = darts::nets::regress::load_split(&data, Split::Train, &|_, _| {}).unwrap();
    let templates = RegressTemplates::load(&repo("")).unwrap();
    let (w, h) = (data.manifest.width, data.manifest.height);
    let config = RegressConfig::named("small", w, h, &ConfigOverrides::default()).unwrap();
    let options = RegressTrainOptions {
        max_steps: Some(4),
        batch: 4,
        checkpoint_every: 2,
        ..RegressTrainOptions::shipped()
    };
    let mut net = RegressNet::new(config, options.seed).unwrap();
    let lib = sm.work.join("library.safetensors");
    train(
        &mut net,
        &samples,
        &templates.lines,
        &options,
        Some(&lib),
        &mut |_| {},
    )
    .unwrap();
    let (a, meta_a) = load_safetensors(&sm.weights).unwrap();
    let (b, meta_b) = load_safetensors(&lib).unwrap();
    assert_eq!(meta_a, meta_b, "the files' headers");
    assert_eq!(a.len(), b.len());
    for (name, t) in &a {
        let x: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        let y: Vec<f32> = b[name].flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(x, y, "tensor {name}");
    }
}
