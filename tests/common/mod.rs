//! Shared helpers of the integration tests: bundled data paths and the oracle's npz fixtures.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use darts::mesh::{BuildOptions, TriMesh};

/// A path inside the repository.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Reads a bundled mesh strictly.
pub fn load(rel: &str) -> TriMesh {
    darts::io::read_mesh(&repo(rel), BuildOptions::default())
        .unwrap_or_else(|e| panic!("{rel}: {e}"))
        .mesh
}

/// The directory of oracle fixtures of `kind` ("mesh", "arap"): `$DARTS_FIXTURE_DIR/<kind>` when set
/// (CI points it at freshly computed data), else the committed `tests/fixtures/<kind>`.
pub fn fixture_dir(kind: &str) -> PathBuf {
    match std::env::var_os("DARTS_FIXTURE_DIR") {
        Some(d) => PathBuf::from(d).join(kind),
        None => repo("tests/fixtures").join(kind),
    }
}

/// An opened npz fixture.
pub struct Npz {
    archive: npyz::npz::NpzArchive<std::io::BufReader<std::fs::File>>,
    path: PathBuf,
}

impl Npz {
    pub fn open(path: &Path) -> Self {
        let archive = npyz::npz::NpzArchive::open(path).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run tests/oracle/mesh_oracle.py to create it)",
                path.display()
            )
        });
        Self {
            archive,
            path: path.to_path_buf(),
        }
    }

    fn array(&mut self, name: &str) -> npyz::NpyFile<impl std::io::Read + '_> {
        let path = self.path.display().to_string();
        self.archive
            .by_name(name)
            .unwrap_or_else(|e| panic!("{path}: {name}: {e}"))
            .unwrap_or_else(|| panic!("{path}: no array {name}"))
    }

    pub fn f64s(&mut self, name: &str) -> Vec<f64> {
        self.array(name).into_vec::<f64>().expect("f64 array")
    }

    pub fn i64s(&mut self, name: &str) -> Vec<i64> {
        self.array(name).into_vec::<i64>().expect("i64 array")
    }

    pub fn shape(&mut self, name: &str) -> Vec<u64> {
        self.array(name).shape().to_vec()
    }
}

/// True when `a` is a cyclic rotation of `b`.
pub fn cyclic_eq<T: PartialEq>(a: &[T], b: &[T]) -> bool {
    a.len() == b.len()
        && (a.is_empty()
            || (0..b.len()).any(|s| (0..a.len()).all(|i| a[i] == b[(i + s) % b.len()])))
}

/// Asserts that `mesh`'s triangles are the fixture's `F` array (the triangles the oracle used).
pub fn assert_oracle_triangles(name: &str, mesh: &TriMesh, npz: &mut Npz) {
    let ours: Vec<i64> = mesh
        .triangle_indices()
        .iter()
        .flat_map(|t| t.map(i64::from))
        .collect();
    assert_eq!(
        ours,
        npz.i64s("F"),
        "{name}: triangles differ from the oracle's"
    );
}

/// `max |a - b| / max |b|` of two tensors of the same shape (the oracle tests' relative error).
#[cfg(feature = "nets")]
pub fn relative(a: &candle_core::Tensor, b: &candle_core::Tensor) -> f64 {
    use candle_core::DType;
    assert_eq!(a.dims(), b.dims(), "shapes differ");
    let a = a.to_dtype(DType::F64).unwrap();
    let b = b.to_dtype(DType::F64).unwrap();
    let max_abs = |t: &candle_core::Tensor| {
        t.abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap()
    };
    let (diff, scale) = (max_abs(&(&a - &b).unwrap()), max_abs(&b));
    diff / scale.max(f64::MIN_POSITIVE)
}

/// Runs the built `darts` from the repository with `args`; whether it succeeded, and its stderr.
pub fn darts_cli(args: &[&std::ffi::OsStr]) -> (bool, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the darts binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The names in `dir` (hidden and temporary ones too), sorted; empty when `dir` does not exist.
pub fn listing(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// `args` as OS strings, with paths.
#[allow(unused_macros)]
macro_rules! cli_args {
    ($($a:expr),* $(,)?) => { &[$(std::ffi::OsStr::new(&$a)),*] };
}
#[allow(unused_imports)]
pub(crate) use cli_args;

/// The share of pixels of `a` and `b` that differ by more than 24 in some channel (images of
/// different sizes differ everywhere).
pub fn differing_share(a: &Path, b: &Path) -> f64 {
    let (a, b) = (
        image::open(a).unwrap().to_rgb8(),
        image::open(b).unwrap().to_rgb8(),
    );
    if a.dimensions() != b.dimensions() {
        return 1.0;
    }
    let differ = a
        .pixels()
        .zip(b.pixels())
        .filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| x.abs_diff(y) > 24))
        .count();
    differ as f64 / (a.width() * a.height()) as f64
}

/// A command's stdout then stderr, as text.
#[allow(dead_code)]
pub fn output_text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The triangles of an `n x n` grid of vertices numbered row by row (vertex `j n + i` at column
/// `i`, row `j`), two per square, counter-clockwise seen from +Z when rows go along +Y.
pub fn grid_triangles(n: u32) -> Vec<[u32; 3]> {
    let mut t = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i;
            t.push([a, a + 1, a + n + 1]);
            t.push([a, a + n + 1, a + n]);
        }
    }
    t
}
