//! The command line from any folder: bundled data found without the working folder, fits without a
//! body only when asked, and priors in another frame refused with both bounding boxes.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{load, output_text, repo};
use darts::template::{Category, Template};

/// Runs `darts args...` in `dir` (with `DARTS_DATA` unset).
fn darts_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(dir)
        .env_remove(darts::io::bundled::DATA_ENV)
        .output()
        .expect("the binary runs")
}

/// An empty folder holding the skirt's own lines as `L.json`.
fn folder_with_lines() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let skirt = Template::load(&repo("data/templates"), Category::Skirt).unwrap();
    darts::fit::files::write_target_lines(&dir.path().join("L.json"), &skirt.lines).unwrap();
    dir
}

/// `darts fit --category skirt --lines L.json -o <out> <extra>...` in `dir`.
fn fit_skirt_in(dir: &Path, out: &str, extra: &[&str]) -> Output {
    let mut args = vec!["fit", "--category", "skirt", "--lines", "L.json", "-o", out];
    args.extend_from_slice(extra);
    darts_in(dir, &args)
}

#[test]
fn the_bundled_library_and_body_are_found_from_any_folder() {
    let dir = folder_with_lines();
    let list = darts_in(dir.path(), &["templates", "list"]);
    assert!(list.status.success(), "{}", output_text(&list));
    for c in Category::ALL {
        assert!(
            output_text(&list).contains(c.name()),
            "{}",
            output_text(&list)
        );
    }
    let fit = fit_skirt_in(dir.path(), "out", &[]);
    assert!(fit.status.success(), "{}", output_text(&fit));
    assert!(output_text(&fit).contains("vertices inside the prior"));
    for f in ["skirt.obj", "skirt.json", "report.json", "fit.png"] {
        assert!(dir.path().join("out").join(f).is_file(), "{f}");
    }
}

/// SCALE's training data are built from the bundled body, rig, clip and templates from any
/// folder, as the other commands' defaults are found.
#[test]
fn scale_data_finds_the_bundled_body_and_clip_from_any_folder() {
    let dir = folder_with_lines();
    let data = darts_in(
        dir.path(),
        &[
            "scale",
            "data",
            "--garment",
            "skirt",
            "--frames",
            "0..24",
            "--points",
            "512",
            "-o",
            "frames.safetensors",
        ],
    );
    assert!(data.status.success(), "{}", output_text(&data));
    assert!(dir.path().join("frames.safetensors").is_file());
}

/// `darts reconstruct` finds its templates, body and rig (its `--root`) and the shipped regressor
/// from any folder.
#[test]
fn reconstruct_finds_the_bundled_templates_and_model_from_any_folder() {
    let dir = folder_with_lines();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/regress");
    let (image, camera) = (repo.join("image.png"), repo.join("camera.json"));
    let run = darts_in(
        dir.path(),
        &[
            "reconstruct",
            image.to_str().expect("a UTF-8 path"),
            "--camera",
            camera.to_str().expect("a UTF-8 path"),
            "-o",
            "out",
        ],
    );
    assert!(run.status.success(), "{}", output_text(&run));
    assert!(dir.path().join("out/reconstruct.png").is_file());
}

#[test]
fn a_data_folder_named_by_the_environment_is_used_first() {
    let dir = folder_with_lines();
    let list = || {
        Command::new(env!("CARGO_BIN_EXE_darts"))
            .args(["templates", "list"])
            .current_dir(dir.path())
            .env(darts::io::bundled::DATA_ENV, dir.path())
            .output()
            .unwrap()
    };
    // The folder has no templates/, so the lookup goes on to the source tree.
    let out = list();
    assert!(out.status.success(), "{}", output_text(&out));
    std::fs::create_dir_all(dir.path().join("templates")).unwrap();
    let out = list();
    assert!(
        !out.status.success(),
        "an empty library there wins: {}",
        output_text(&out)
    );
}

#[test]
fn fitting_without_a_body_is_asked_for_and_said() {
    let dir = folder_with_lines();
    let fit = fit_skirt_in(dir.path(), "out", &["--no-prior"]);
    assert!(fit.status.success(), "{}", output_text(&fit));
    assert!(
        output_text(&fit).contains("no prior (--no-prior)"),
        "{}",
        output_text(&fit)
    );
    let both = fit_skirt_in(dir.path(), "o2", &["--no-prior", "--prior", "x.obj"]);
    assert!(!both.status.success());
    assert!(!dir.path().join("o2").exists());
}

#[test]
fn a_prior_in_other_units_or_axes_is_refused_with_both_boxes() {
    let dir = folder_with_lines();
    let body = load("data/makehuman/body_apose.obj");
    let scaled = |f: &dyn Fn(darts::math::Vec3) -> darts::math::Vec3, name: &str| {
        let moved = body
            .with_positions(body.positions.as_slice().iter().map(|&p| f(p)).collect())
            .unwrap();
        darts::io::write_trimesh(&dir.path().join(name), &moved).unwrap();
    };
    scaled(&|p| p * 100.0, "mm.obj");
    scaled(&|p| darts::math::Vec3::new(p.x, -p.z, p.y), "zup.obj");
    for (name, why) in [
        ("mm.obj", "times the template's size: other units?"),
        ("zup.obj", "other units, another up axis or origin?"),
    ] {
        let fit = fit_skirt_in(dir.path(), "out", &["--prior", name]);
        let t = output_text(&fit);
        assert!(!fit.status.success(), "{name}: {t}");
        assert!(
            t.contains(&format!("{name}: ")) && t.contains(why),
            "{name}: {t}"
        );
        assert!(
            t.contains("the prior's bounding box is") && t.contains("the template's"),
            "{t}"
        );
        assert!(!dir.path().join("out").exists(), "{name}: nothing written");
    }
}

#[test]
fn every_command_taking_a_template_folder_calls_it_library_and_accepts_the_old_names() {
    let dir = tempfile::tempdir().unwrap();
    for cmd in [
        &["fit"][..],
        &["eval-fit"],
        &["animate"],
        &["templates", "render"],
        &["templates", "list"],
        &["templates", "add-collar"],
    ] {
        let mut args = cmd.to_vec();
        args.push("--help");
        let help = output_text(&darts_in(dir.path(), &args));
        assert!(help.contains("--library <LIBRARY>"), "{cmd:?}: {help}");
    }
    // The bundled library from an empty folder, by default, by the new name and by the old one.
    let library = repo("data/templates");
    for extra in [
        &[][..],
        &["--library", library.to_str().unwrap()],
        &["--dir", library.to_str().unwrap()],
    ] {
        let mut args = vec!["templates", "list"];
        args.extend_from_slice(extra);
        let o = darts_in(dir.path(), &args);
        assert!(o.status.success(), "{args:?}: {}", output_text(&o));
        assert!(output_text(&o).contains("long-sleeve-dress"), "{args:?}");
    }
}
