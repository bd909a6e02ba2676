//! Every `darts` line of the README works as written from an empty folder: the lines of its `sh`
//! blocks (`cargo run --release -- ...` read as `darts ...`) run in order in one empty temporary
//! folder, with `DARTS_DATA` naming the checkout's `data/`, so their `data/...` paths are found
//! through the bundled data lookup. Synopsis lines (placeholders such as `MESH`, `[options]`,
//! `a|b`) are not commands; the slow lines are shortened or skipped, each with its reason. And an
//! input found nowhere names its option and every place looked.

#![cfg(feature = "nets")]

mod common;

use common::output_text;

use std::path::Path;
use std::process::{Command, Output};

/// README lines skipped (by their start), with why.
const SKIPPED: &[(&str, &str)] = &[
    (
        "darts scale data ",
        "poses the body over the whole clip: about a minute",
    ),
    ("darts scale train ", "trains the model: 10-15 minutes"),
    (
        "darts scale eval --data skirt.safetensors ",
        "reads the dataset of the skipped `scale data`",
    ),
    (
        "darts scale eval --data skirt_sim.safetensors ",
        "reads the dataset of the skipped `scale data --simulate`",
    ),
];

/// Frames an animation line keeps of its `--frames A..B` (the whole clip takes minutes).
const FRAMES_KEPT: usize = 3;

/// The commands the README must show on bundled data.
const SHOWN: &[&str] = &[
    "darts demo",
    "darts info ",
    "darts laplacian ",
    "darts deform ",
    "darts fit ",
    "darts animate ",
    "darts scale infer ",
    "darts reconstruct ",
    "darts templates render",
    "darts templates list",
];

/// The command lines of the README's `sh` blocks, comments cut, `cargo run --release --` read as
/// `darts`.
fn readme_commands() -> Vec<String> {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md is readable");
    let mut in_sh = false;
    let mut out = Vec::new();
    for line in readme.lines() {
        if line.starts_with("```") {
            in_sh = !in_sh && line.trim() == "```sh";
            continue;
        }
        if !in_sh {
            continue;
        }
        let code = line.split(" #").next().unwrap_or_default().trim();
        let code = match code.strip_prefix("cargo run --release -- ") {
            Some(rest) => format!("darts {rest}"),
            None => code.to_string(),
        };
        if code.starts_with("darts ") {
            out.push(code);
        }
    }
    out
}

/// Whether `line` is a synopsis: optional parts, alternatives, ellipses or an upper-case
/// placeholder (`MESH`, `OUT.obj`).
fn is_synopsis(line: &str) -> bool {
    line.contains('[')
        || line.contains('|')
        || line.contains("...")
        || line
            .split(|c: char| !c.is_ascii_alphanumeric())
            .any(|w| w.len() >= 2 && w.chars().all(|c| c.is_ascii_uppercase()))
}

/// `line` with an animation's `--frames A..B` cut to [`FRAMES_KEPT`] frames.
fn shortened(line: &str) -> String {
    let mut words: Vec<String> = line.split_whitespace().map(str::to_string).collect();
    if line.starts_with("darts animate ") {
        if let Some(i) = words.iter().position(|w| w == "--frames") {
            if let Some((a, _)) = words.get(i + 1).and_then(|r| r.split_once("..")) {
                let a: usize = a.parse().expect("a frame number");
                words[i + 1] = format!("{a}..{}", a + FRAMES_KEPT);
            }
        }
    }
    words.join(" ")
}

fn darts_in(dir: &Path, args: &[&str], data: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(dir)
        .env(darts::io::bundled::DATA_ENV, data)
        .output()
        .expect("the binary runs")
}

#[test]
fn every_readme_command_runs_from_an_empty_folder() {
    let lines = readme_commands();
    let runnable: Vec<&String> = lines.iter().filter(|l| !is_synopsis(l)).collect();
    for shown in SHOWN {
        assert!(
            runnable.iter().any(|l| l.starts_with(shown)),
            "the README shows no runnable `{shown}` line"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    let mut ran = 0;
    for line in runnable {
        if let Some((_, why)) = SKIPPED.iter().find(|(s, _)| line.starts_with(s)) {
            eprintln!("skipped: {line} ({why})");
            continue;
        }
        let line = shortened(line);
        let words: Vec<&str> = line.split_whitespace().skip(1).collect();
        let out = darts_in(dir.path(), &words, &data);
        let t = output_text(&out);
        assert!(out.status.success(), "{line}: {t}");
        assert!(!t.contains("No such file"), "{line}: {t}");
        ran += 1;
    }
    assert!(ran >= SHOWN.len(), "only {ran} README lines ran");
}

#[test]
fn a_missing_input_names_its_option_and_every_place_looked() {
    let dir = tempfile::tempdir().unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    let elsewhere = dir.path().join("no-such-data");
    let run = |args: &[&str]| darts_in(dir.path(), args, &elsewhere);
    let out = run(&[
        "animate",
        "--category",
        "skirt",
        "--motion",
        "data/motion/no-such.bvh",
        "-o",
        "out",
    ]);
    let t = output_text(&out);
    assert!(!out.status.success(), "{t}");
    let env = format!("$DARTS_DATA={}", elsewhere.display());
    assert!(
        t.contains(&format!(
            "--motion data/motion/no-such.bvh: not found in ./, {env}, "
        )),
        "{t}"
    );
    assert!(t.contains(&data.display().to_string()), "{t}");
    assert!(!dir.path().join("out").exists());
    // A positional argument is named by its value name; a path outside data/ is only looked for
    // in the working folder.
    let t = output_text(&run(&["info", "mesh.obj"]));
    assert!(t.contains("<MESH> mesh.obj: not found in ./"), "{t}");
    // The shipped model of a garment that has none.
    let t = output_text(&run(&[
        "scale",
        "infer",
        "--garment",
        "long-pants",
        "-o",
        "p.ply",
    ]));
    assert!(
        t.contains("--garment long-pants (its shipped model) data/scale/long-pants.safetensors: not found in ./, "),
        "{t}"
    );
}
