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

use super::FileError;

/// The bundled body, relative to a data folder (the file that says a folder is one).
pub const BODY_FILE: &str = "makehuman/body_apose.obj";

/// The rest body, relative to the repository root (its bundled data, found by [`locate`]).
pub const BODY_PATH: &str = "data/makehuman/body_apose.obj";
/// The rig, relative to the repository root (its bundled data, found by [`locate`]).
pub const RIG_PATH: &str = "data/makehuman/rig.cmu_mb.json";
/// The body's skin weights, relative to the repository root (its bundled data, found by [`locate`]).
pub const WEIGHTS_PATH: &str = "data/makehuman/weights.cmu_mb.json";
/// The motion clip, relative to the repository root (its bundled data, found by [`locate`]).
pub const MOTION_PATH: &str = "data/motion/01_01.bvh";
/// The rig's T-pose, relative to the repository root (its bundled data, found by [`locate`]).
pub const TPOSE_PATH: &str = "data/makehuman/t-pose.cmu_mb.json";
/// The template library, relative to the repository root (its bundled data, found by [`locate`]).
pub const LIBRARY_PATH: &str = "data/templates";
/// The body with its UV layout (SCALE's), relative to the repository root.
pub const UV_LAYOUT_PATH: &str = "data/makehuman/body_apose_uv.obj";

/// The shipped SCALE model of the garment category named `category` (e.g. `skirt`), relative to
/// the repository root (its bundled data, found by [`locate`]); only the skirt's is shipped.
pub fn scale_model(category: &str) -> PathBuf {
    Path::new("data/scale").join(format!("{category}.safetensors"))
}

/// The environment variable naming a data folder (the repository's `data/` or a copy of it).
pub const DATA_ENV: &str = "DARTS_DATA";

/// Every candidate data folder, in order (see the module docs), each with how an error names it;
/// whether or not it exists.
fn candidate_roots() -> Vec<(String, PathBuf)> {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|p| p.join("data")));
    roots_with(beside)
}

/// `$DARTS_DATA`, then `beside` (an installation's own copy), then the source tree's `data/`,
/// each with how an error names it.
fn roots_with(beside: Option<PathBuf>) -> Vec<(String, PathBuf)> {
    let env = std::env::var_os(DATA_ENV).map(|dir| {
        let dir = PathBuf::from(dir);
        (format!("${DATA_ENV}={}", dir.display()), dir)
    });
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    env.into_iter()
        .chain(beside.map(|dir| (dir.display().to_string(), dir)))
        .chain([(source.display().to_string(), source)])
        .collect()
}

/// The data folders searched, in order (see the module docs); only those that exist.
pub fn data_roots() -> Vec<PathBuf> {
    candidate_roots()
        .into_iter()
        .map(|(_, r)| r)
        .filter(|r| r.is_dir())
        .collect()
}

/// The folder holding the first data folder of [`data_roots`] that is named `data` and has the
/// bundled body ([`BODY_FILE`]): a repository root (`--root`'s default when the working folder
/// has none); `None` when no such folder exists.
pub fn repository_root() -> Option<PathBuf> {
    data_roots()
        .into_iter()
        .filter(|r| r.join(BODY_FILE).is_file() && r.file_name() == Some("data".as_ref()))
        .find_map(|r| r.parent().map(Path::to_path_buf))
}

/// The data folder of an installation that ships its own copy at `installed` (the Python
/// package's `data/`, in place of the one beside the executable): the first of `$DARTS_DATA`,
/// `installed` and the source tree's `data/` that holds the bundled body ([`BODY_FILE`]);
/// `installed` when none does (so the errors name it).
pub fn data_dir(installed: &Path) -> PathBuf {
    roots_with(Some(installed.to_path_buf()))
        .into_iter()
        .map(|(_, r)| r)
        .find(|r| r.join(BODY_FILE).is_file())
        .unwrap_or_else(|| installed.to_path_buf())
}

/// The folders an input path is looked for in, each with how it is named in an error: the
/// working folder (`./`), then for a path under `data/` the candidate data folders of
/// [`data_roots`] (all of them, including those that do not exist, so an error names them).
fn places(path: &Path) -> Vec<(String, Option<PathBuf>)> {
    if path.is_absolute() {
        return vec![(
            path.parent()
                .map_or_else(String::new, |p| p.display().to_string()),
            None,
        )];
    }
    let mut out = vec![("./".to_string(), None)];
    let mut parts = path.components();
    if parts.next() != Some(Component::Normal("data".as_ref())) {
        return out;
    }
    let rest = parts.as_path();
    out.extend(
        candidate_roots()
            .into_iter()
            .map(|(name, root)| (name, Some(root.join(rest)))),
    );
    out
}

/// Finds the input `path` given as `option` (e.g. `--motion`, or `<MESH>` for a positional
/// argument): `path` itself when it exists from the working folder; otherwise, for a relative path
/// under `data/`, the same file under the first data folder that has it (`$DARTS_DATA`, `data/`
/// beside the executable, the source tree's `data/`).
///
/// # Errors
///
/// [`FileError::NotFound`] naming `option`, `path` and every place looked when none has it.
pub fn locate(option: &str, path: &Path) -> Result<PathBuf, FileError> {
    if path.exists() {
        return Ok(path.to_path_buf());
    }
    let places = places(path);
    if let Some(found) = places
        .iter()
        .filter_map(|(_, p)| p.as_ref())
        .find(|p| p.exists())
    {
        return Ok(found.clone());
    }
    Err(FileError::NotFound {
        option: option.to_string(),
        path: path.to_path_buf(),
        places: places.into_iter().map(|(name, _)| name).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn existing_paths_are_kept_and_missing_ones_refused() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
        assert_eq!(locate("<FILE>", &here).unwrap(), here);
        assert!(locate("<FILE>", Path::new("no/such/file")).is_err());
        assert!(locate("<FILE>", Path::new("data/no-such-file")).is_err());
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
    fn a_missing_input_names_the_option_and_every_place_looked() {
        let e = locate("--motion", Path::new("data/motion/no-such.bvh")).unwrap_err();
        let FileError::NotFound {
            option,
            path,
            places,
        } = &e
        else {
            panic!("{e:?}")
        };
        assert_eq!(option, "--motion");
        assert_eq!(path, Path::new("data/motion/no-such.bvh"));
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let exe = std::env::current_exe().unwrap();
        let beside = exe.parent().unwrap().join("data");
        assert_eq!(places.first().map(String::as_str), Some("./"));
        assert!(places.contains(&source.display().to_string()), "{places:?}");
        assert!(places.contains(&beside.display().to_string()), "{places:?}");
        if let Some(env) = std::env::var_os(DATA_ENV) {
            let named = format!("${DATA_ENV}={}", PathBuf::from(env).display());
            assert!(places.contains(&named), "{places:?}");
        }
        let text = e.to_string();
        assert!(
            text.starts_with("--motion data/motion/no-such.bvh: not found in ./, "),
            "{text}"
        );
        for p in places {
            assert!(text.contains(p.as_str()), "{text}");
        }
        // Outside data/ only the working folder is looked in.
        let e = locate("<MESH>", Path::new("no/such.obj")).unwrap_err();
        assert_eq!(e.to_string(), "<MESH> no/such.obj: not found in ./");
    }

    #[test]
    fn bundled_paths_are_found_in_the_source_tree() {
        let p = locate("--library", Path::new("data/templates/skirt.obj")).unwrap();
        assert!(p.is_file(), "{}", p.display());
        assert!(repository_root().is_some_and(|r| r.join("data").join(BODY_FILE).is_file()));
    }
}
