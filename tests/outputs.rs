//! A command's outputs appear all together or not at all: a failure at any point (a file that
//! cannot be written, a rename that fails, an interrupt) leaves no output, no temporary file and
//! no folder the command made, and old outputs are kept.

mod common;

use std::path::Path;
use std::process::Command;

use common::{cli_args as args, darts_cli, listing, repo};

use darts::io::atomic::Transaction;
use darts::io::FileError;

/// `out` with a folder (holding a file) at `name`, where a command wants to write the file `name`:
/// its final rename fails.
fn blocked(out: &Path, name: &str) {
    std::fs::create_dir_all(out.join(name)).unwrap();
    std::fs::write(out.join(name).join("keep"), b"").unwrap();
}

/// Runs darts with `args` on an `out` [`blocked`] at `name`: it fails naming `name` and leaves
/// nothing in `out` but the blocking folder.
fn fails_leaving_nothing(out: &Path, name: &str, args: &[&std::ffi::OsStr]) {
    blocked(out, name);
    let (ok, err) = darts_cli(args);
    assert!(!ok && err.contains(name), "{err}");
    assert_eq!(listing(out), [name]);
}

#[test]
fn a_transaction_dropped_before_its_commit_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    {
        let mut tx = Transaction::new();
        tx.create_dir_all(&d.join("a/b")).unwrap();
        tx.write_bytes(&d.join("a/b/x.txt"), b"x").unwrap();
        tx.write_bytes(&d.join("y.txt"), b"y").unwrap();
        assert_eq!(tx.len(), 2);
        // Staged files are not at their paths yet.
        assert!(!d.join("y.txt").exists());
    }
    assert!(listing(d).is_empty(), "{:?}", listing(d));
}

#[test]
fn a_committed_transaction_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("y.txt"), b"old").unwrap();
    let mut tx = Transaction::new();
    tx.create_dir_all(&d.join("a")).unwrap();
    tx.write_bytes(&d.join("a/x.txt"), b"x").unwrap();
    tx.write_bytes(&d.join("y.txt"), b"new").unwrap();
    tx.commit().unwrap();
    assert_eq!(listing(d), ["a", "y.txt"]);
    assert_eq!(std::fs::read(d.join("a/x.txt")).unwrap(), b"x");
    assert_eq!(std::fs::read(d.join("y.txt")).unwrap(), b"new");
}

#[test]
fn a_failed_commit_gives_back_the_old_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("y.txt"), b"old").unwrap();
    std::fs::create_dir(d.join("z.txt")).unwrap();
    std::fs::write(d.join("z.txt/keep"), b"").unwrap();
    let mut tx = Transaction::new();
    tx.create_dir_all(&d.join("new")).unwrap();
    tx.write_bytes(&d.join("new/x.txt"), b"x").unwrap();
    tx.write_bytes(&d.join("y.txt"), b"new").unwrap();
    // A folder (not empty) where a file should go: its rename fails.
    tx.write_bytes(&d.join("z.txt"), b"z").unwrap();
    match tx.commit() {
        Err(e @ FileError::Io { .. }) => assert!(e.to_string().contains("z.txt"), "{e}"),
        other => panic!("expected an I/O error naming z.txt, got {other:?}"),
    }
    assert_eq!(listing(d), ["y.txt", "z.txt"]);
    assert_eq!(std::fs::read(d.join("y.txt")).unwrap(), b"old");
}

#[test]
fn one_file_staged_twice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut tx = Transaction::new();
    tx.write_bytes(&d.join("x.txt"), b"1").unwrap();
    match tx.write_bytes(&d.join(".").join("x.txt"), b"2") {
        Err(e @ FileError::SameOutput { .. }) => {
            assert!(e.to_string().contains("output 1 and output 2"), "{e}")
        }
        other => panic!("expected SameOutput, got {other:?}"),
    }
    drop(tx);
    assert!(listing(d).is_empty(), "{:?}", listing(d));
}

#[test]
fn a_fit_whose_picture_cannot_be_written_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fit");
    // The skirt's own lines as the targets.
    let skirt =
        darts::template::Template::load(&repo("data/templates"), darts::template::Category::Skirt)
            .unwrap();
    let lines = dir.path().join("targets.json");
    darts::fit::files::write_target_lines(&lines, &skirt.lines).unwrap();
    fails_leaving_nothing(
        &out,
        "fit.png",
        args![
            "fit",
            "--category",
            "skirt",
            "--lines",
            lines,
            "--iters",
            "2",
            "-o",
            out
        ],
    );
}

#[test]
fn an_animation_whose_overview_cannot_be_written_writes_no_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("anim");
    // Neither the frames nor their folder: the folder was made by the failed run.
    fails_leaving_nothing(
        &out,
        "frames.png",
        args![
            "animate",
            "--garment",
            repo("data/templates"),
            "--category",
            "skirt",
            "--motion",
            repo("data/motion/01_01.bvh"),
            "--frames",
            "0..3",
            "-o",
            out
        ],
    );
}

#[test]
fn a_library_build_that_cannot_write_one_file_writes_no_template() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lib");
    fails_leaving_nothing(
        &out,
        "body_lines.json",
        args![
            "templates",
            "build",
            "--spec",
            repo("data/templates/spec.json"),
            "-o",
            out
        ],
    );
}

/// SIGINT while frames are being written: the run stops and removes what it staged (more files
/// than the handler has slots: it lists the folders that hold them), including the output folder
/// it created.
#[test]
fn an_interrupted_animation_leaves_no_file_and_no_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("anim");
    let mut child = Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args![
            "animate",
            "--garment",
            repo("data/templates"),
            "--category",
            "skirt",
            "--motion",
            repo("data/motion/01_01.bvh"),
            "--fps",
            "10",
            "-o",
            out
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the darts binary runs");
    // Wait until 300 of the 550 frame files are staged (or the run ends, which fails the test).
    let frames = out.join("frames");
    let staged = |p: &Path| listing(p).iter().filter(|n| n.contains(".tmp-")).count();
    while child.try_wait().unwrap().is_none() && staged(&frames) < 300 {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the animation ended before 300 frame files were staged"
    );
    // SAFETY: a plain kill(2) of the child we spawned.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(r, 0);
    let status = child.wait().unwrap();
    assert!(!status.success());
    assert!(
        !out.exists(),
        "left after the interrupt: {:?} / frames: {} entries",
        listing(&out),
        listing(&frames).len()
    );
    assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));
}

/// The cactus, and the skirt's own lines written as `targets.json` into `dir`.
fn cactus_and_lines(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let skirt =
        darts::template::Template::load(&repo("data/templates"), darts::template::Category::Skirt)
            .unwrap();
    let lines = dir.join("targets.json");
    darts::fit::files::write_target_lines(&lines, &skirt.lines).unwrap();
    (repo("data/cgal_arap/cactus.off"), lines)
}

/// `darts fit --category skirt --lines LINES --iters 2 -o OUT EXTRA...`.
fn fit_skirt(lines: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut a: Vec<&std::ffi::OsStr> = args![
        "fit",
        "--category",
        "skirt",
        "--lines",
        lines,
        "--iters",
        "2",
        "-o",
        out
    ]
    .to_vec();
    a.extend(extra.iter().map(std::ffi::OsStr::new));
    darts_cli(&a)
}

/// One rule in every command: an output's missing folder is created, with its missing parents.
#[test]
fn every_command_creates_the_missing_folder_of_its_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (cactus, lines) = cactus_and_lines(d);
    let new = d.join("new/er");
    let (ok, err) = darts_cli(args![
        "laplacian",
        cactus,
        "-o",
        new.join("l/L.mtx"),
        "--mass",
        new.join("m/M.mtx")
    ]);
    assert!(ok, "laplacian: {err}");
    assert!(new.join("l/L.mtx").is_file() && new.join("m/M.mtx").is_file());
    let (ok, err) = darts_cli(args![
        "deform",
        cactus,
        "--handles",
        repo("data/cgal_arap/cactus.sel"),
        "--iters",
        "2",
        "-o",
        new.join("d/out.obj"),
        "--png",
        new.join("p/out.png")
    ]);
    assert!(ok, "deform: {err}");
    assert!(new.join("d/out.obj").is_file() && new.join("p/out.png").is_file());
    let (ok, err) = darts_cli(args!["convert", cactus, new.join("c/cactus.ply")]);
    assert!(ok, "convert: {err}");
    assert!(new.join("c/cactus.ply").is_file());
    let (ok, err) = fit_skirt(&lines, &new.join("f/fit"), &[]);
    assert!(ok, "fit: {err}");
    assert!(new.join("f/fit/report.json").is_file());
}

/// An output whose folder (or a parent of it) is a file is refused before any work, naming the
/// option, the output and the file in the way.
#[test]
fn an_output_folder_that_is_a_file_is_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (cactus, lines) = cactus_and_lines(d);
    let file = d.join("file");
    std::fs::write(&file, b"not a folder").unwrap();
    let said = |err: &str, option: &str, output: &Path| {
        let want = format!(
            "{option} {}: {} is a file, not a folder",
            output.display(),
            file.display()
        );
        assert!(err.contains(&want), "{want:?} not in {err:?}");
    };
    let m = file.join("M.mtx");
    let (ok, err) = darts_cli(args![
        "laplacian",
        cactus,
        "-o",
        d.join("L.mtx"),
        "--mass",
        m
    ]);
    assert!(!ok);
    said(&err, "--mass", &m);
    let png = file.join("sub/x.png");
    let (ok, err) = darts_cli(args![
        "deform",
        cactus,
        "--handles",
        repo("data/cgal_arap/cactus.sel"),
        "-o",
        d.join("out.obj"),
        "--png",
        png
    ]);
    assert!(!ok);
    said(&err, "--png", &png);
    let ply = file.join("c.ply");
    let (ok, err) = darts_cli(args!["convert", cactus, ply]);
    assert!(!ok);
    said(&err, "OUTPUT", &ply);
    // A folder output that is itself a file, or lies in one.
    for out in [file.clone(), file.join("fit")] {
        let (ok, err) = fit_skirt(&lines, &out, &[]);
        assert!(!ok);
        said(&err, "-o/--output", &out);
    }
    assert_eq!(listing(d), ["file", "targets.json"]);
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
}

/// A fit into a folder holding another run's outputs is refused unless --force is given; the
/// message names the folder, the file found and --force.
#[test]
fn a_fit_over_another_fit_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, lines) = cactus_and_lines(d);
    let out = d.join("fit");
    // A new folder and an empty one are written as before.
    let (ok, err) = fit_skirt(&lines, &out, &[]);
    assert!(ok, "{err}");
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let (ok, err) = fit_skirt(&lines, &empty, &[]);
    assert!(ok, "{err}");
    let report = std::fs::read(out.join("report.json")).unwrap();
    let before = listing(&out);
    let (ok, err) = fit_skirt(&lines, &out, &["--handle-weight", "5"]);
    assert!(!ok, "a second fit into {} was written", out.display());
    assert!(
        err.contains(&format!(
            "-o/--output {}: the folder holds another run's outputs (skirt.obj)",
            out.display()
        )) && err.contains("--force"),
        "{err}"
    );
    assert_eq!(listing(&out), before);
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    // Another run's report alone (a reconstruction, say) is another run too.
    let other = d.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("report.json"), b"{}").unwrap();
    let (ok, err) = fit_skirt(&lines, &other, &[]);
    assert!(!ok && err.contains("(report.json)"), "{err}");
    // With --force the fit is written over the old one.
    // darts reconstruct refuses a fit's folder the same way.
    let (ok, err) = darts_cli(args![
        "reconstruct",
        "data/regress/image.png",
        "--camera",
        "data/regress/camera.json",
        "-o",
        out
    ]);
    assert!(
        !ok && err.contains("holds another run's outputs (report.json)") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(listing(&out), before);
    // With --force the fit is written over the old one.
    let (ok, err) = fit_skirt(&lines, &out, &["--handle-weight", "5", "--force"]);
    assert!(ok, "{err}");
    assert_ne!(std::fs::read(out.join("report.json")).unwrap(), report);
}

/// `darts animate` into a folder holding another animation's outputs (whose stale frames a
/// shorter run would leave beside its own) is refused unless --force is given.
#[test]
fn an_animation_over_another_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("anim");
    let animate = |extra: &[&str]| {
        let mut a: Vec<&std::ffi::OsStr> = args![
            "animate",
            "--category",
            "skirt",
            "--frames",
            "0..2",
            "-o",
            out
        ]
        .to_vec();
        a.extend(extra.iter().map(std::ffi::OsStr::new));
        darts_cli(&a)
    };
    let (ok, err) = animate(&[]);
    assert!(ok, "{err}");
    let before = listing(&out);
    let (ok, err) = animate(&[]);
    assert!(
        !ok && err.contains(&format!(
            "-o/--output {}: the folder holds another run's outputs (frames.png)",
            out.display()
        )) && err.contains("--force"),
        "{err}"
    );
    assert_eq!(listing(&out), before);
    let (ok, err) = animate(&["--force"]);
    assert!(ok, "{err}");
}
