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
