//! The error of mesh and data files: which file, and where it applies which line.

use std::path::PathBuf;

use crate::mesh::MeshError;

/// A problem with a file, naming the file and, where it applies, the 1-based line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// The operating system refused to read or write.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The text does not follow the format.
    #[error("{path}:{line}: {}", crate::names::shortened_in(message))]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the file ended early).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file parsed, but the mesh it holds is invalid.
    #[error("{path}{}: {source}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the offending face or vertex, when one is named.
        line: Option<usize>,
        /// The mesh problem.
        source: MeshError,
    },
    /// The file parsed, but a value in it is unusable (e.g. a point far beyond the scale of what
    /// it goes with).
    #[error("{path}: {}", crate::names::shortened_in(message))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the element.
        message: String,
    },
    /// Two outputs of one command name the same file: one would overwrite the other.
    #[error("{path}: given as both {first} and {second}; every output needs its own file")]
    SameOutput {
        /// The file (as the second output names it).
        path: PathBuf,
        /// What names it first (an option, e.g. `-o/--output`).
        first: String,
        /// What names it again.
        second: String,
    },
    /// An input file given on the command line is neither where it was named nor, for a path
    /// under `data/`, in any bundled data folder ([`crate::io::bundled::locate`]).
    #[error("{option} {}: not found in {}", path.display(), places.join(", "))]
    NotFound {
        /// The option that named it (`--motion`, or `<MESH>` for a positional argument).
        option: String,
        /// The path as given.
        path: PathBuf,
        /// Every place looked, in order (`./`, `$DARTS_DATA=...`, the folders' paths).
        places: Vec<String>,
    },
    /// An output's folder (or one of its parents) is a file.
    #[error("{option} {}: {} is a file, not a folder", path.display(), file.display())]
    NotAFolder {
        /// The option that named the output (`-o/--output`).
        option: String,
        /// The output as given.
        path: PathBuf,
        /// The file where a folder should be.
        file: PathBuf,
    },
    /// An output folder holds another run's outputs, which this run would overwrite.
    #[error(
        "{option} {}: the folder holds another run's outputs ({file}); give another folder, or --force to write over them",
        path.display()
    )]
    OtherRun {
        /// The option that named the folder (`-o/--output`).
        option: String,
        /// The folder.
        path: PathBuf,
        /// The file of another run found in it.
        file: String,
    },
    /// The extension names no format darts reads or writes.
    #[error("{path}: unknown mesh format (use .obj, .off or .ply)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
}

impl FileError {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
    /// A parse error on `path` at 1-based `line`.
    pub fn parse(path: &std::path::Path, line: usize, message: impl Into<String>) -> Self {
        Self::Parse {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}
