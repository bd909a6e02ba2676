//! Where the bundled data (the repository's `data/`: template library, body, rig, skin weights,
//! motion clip) is found when a command runs outside the repository.
//!
//! Paths under `data/` (the command line's defaults) are taken as given when they exist from the
//! working folder; otherwise they are looked up, in order, under
//! 1. the folder named by `$DARTS_DATA`,
//! 2. `data/` beside the executable (a copied installation),
//! 3. the `data/` of the source tree the binary was built from (`cargo install --path .` keeps it),
//!
//! and the first that has the file wins.

use std::path::{Component, Path, PathBuf};

/// The bundled body, relative to a data folder (the file that says a folder is one).
pub const BODY_FILE: &str = "makehuman/body_apose.obj";

/// The rest body, relative to the repository root (its bundled data, found by [`resolve`]).
pub const BODY_PATH: &str = "data/makehuman/body_apose.obj";
/// The rig, relative to the repository root (its bundled data, found by [`resolve`]).
pub const RIG_PATH: &str = "data/makehuman/rig.cmu_mb.json";
/// The body's skin weights, relative to the repository root (its bundled data, found by [`resolve`]).
pub const WEIGHTS_PATH: &str = "data/makehuman/weights.cmu_mb.json";
/// The motion clip, relative to the repository root (its bundled data, found by [`resolve`]).
pub const MOTION_PATH: &str = "data/motion/01_01.bvh";
/// The rig's T-pose, relative to the repository root (its bundled data, found by [`resolve`]).
pub const TPOSE_PATH: &str = "data/makehuman/t-pose.cmu_mb.json";
/// The template library, relative to the repository root (its bundled data, found by [`resolve`]).
pub const LIBRARY_PATH: &str = "data/templates";
/// The body with its UV layout (SCALE's), relative to the repository root.
pub const UV_LAYOUT_PATH: &str = "data/makehuman/body_apose_uv.obj";

/// The environment variable naming a data folder (the repository's `data/` or a copy of it).
pub const DATA_ENV: &str = "DARTS_DATA";

/// The data folders searched, in order (see the module docs); only those that exist.
pub fn data_roots() -> Vec<PathBuf> {
    let mut roots = Vec::new();
    if let Some(dir) = std::env::var_os(DATA_ENV) {
        roots.push(PathBuf::from(dir));
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|p| p.join("data")))
    {
        roots.push(dir);
    }
    roots.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("data"));
    roots.retain(|r| r.is_dir());
    roots
}

/// The data folder of an installation that ships its own copy at `installed` (the Python
/// package's `data/`, in place of the one beside the executable): the first of `$DARTS_DATA`,
/// `installed` and the source tree's `data/` that holds the bundled body ([`BODY_FILE`]);
/// `installed` when none does (so the errors name it).
pub fn data_dir(installed: &Path) -> PathBuf {
    let env = std::env::var_os(DATA_ENV).map(PathBuf::from);
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    env.into_iter()
        .chain([installed.to_path_buf(), source])
        .find(|r| r.join(BODY_FILE).is_file())
        .unwrap_or_else(|| installed.to_path_buf())
}

/// `path` itself when it exists or does not start with `data/`; otherwise the same file under the
/// first data folder of [`data_roots`] that has it, or `path` unchanged when none has (so the error
/// names the path the user gave).
pub fn resolve(path: &Path) -> PathBuf {
    if path.exists() {
        return path.to_path_buf();
    }
    let mut parts = path.components();
    if parts.next() != Some(Component::Normal("data".as_ref())) {
        return path.to_path_buf();
    }
    let rest = parts.as_path();
    data_roots()
        .into_iter()
        .map(|root| root.join(rest))
        .find(|p| p.exists())
        .unwrap_or_else(|| path.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn existing_and_foreign_paths_are_kept() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
        assert_eq!(resolve(&here), here);
        assert_eq!(
            resolve(Path::new("no/such/file")),
            Path::new("no/such/file")
        );
        assert_eq!(
            resolve(Path::new("data/no-such-file")),
            Path::new("data/no-such-file")
        );
    }

    #[test]
    fn an_installed_copy_without_the_body_gives_way_to_one_with_it() {
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let empty = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        if std::env::var_os(DATA_ENV).is_none() {
            assert_eq!(data_dir(&empty), source);
            assert_eq!(data_dir(&source), source);
        }
        assert!(data_dir(Path::new("no/such/folder"))
            .join(BODY_FILE)
            .is_file());
    }

    #[test]
    fn bundled_paths_are_found_in_the_source_tree() {
        let p = resolve(Path::new("data/templates/skirt.obj"));
        assert!(p.is_file(), "{}", p.display());
    }
}
