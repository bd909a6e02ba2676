//! Training checkpoints, one format for both plug-ins: the model file (safetensors, whose header
//! carries the step and whatever the trainer needs to resume exactly) and, beside it,
//! `NAME.adam` with Adam's moments. Both are written in one [`Transaction`], so a resumed run
//! never pairs a model with the moments of another step.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::adam::Adam;
use super::params::{load_safetensors, safetensors_bytes, NamedTensors};
use crate::io::atomic::{write_atomic, Transaction};
use crate::nets::NetsError;

/// Writes a model file's `bytes` to `path` atomically (the `save` of every network).
///
/// # Errors
/// [`NetsError::File`] when the file cannot be written.
pub(crate) fn write_model_file(path: &Path, bytes: &[u8]) -> Result<(), NetsError> {
    write_atomic(path, |w| std::io::Write::write_all(w, bytes))?;
    Ok(())
}

/// The optimizer file beside a checkpoint: `NAME.adam`.
pub(crate) fn adam_path(checkpoint: &Path) -> PathBuf {
    let mut name = checkpoint
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".adam");
    checkpoint.with_file_name(name)
}

/// Writes the checkpoint `path`: the model file's `model` bytes (its header already holding the
/// step and the trainer's state) and Adam's moments beside it, together.
///
/// # Errors
/// [`NetsError::Tensor`] when the moments cannot be serialized; [`NetsError::File`] when a file
/// cannot be written (then neither is).
pub(crate) fn write_checkpoint(path: &Path, model: &[u8], adam: &Adam) -> Result<(), NetsError> {
    let moments = safetensors_bytes(&adam.tensors(), HashMap::new())?;
    let mut tx = Transaction::new();
    tx.write_bytes(&adam_path(path), &moments)?;
    tx.write_bytes(path, model)?;
    tx.commit()?;
    Ok(())
}

/// A checkpoint read back: the model file's tensors and header.
pub(crate) struct Checkpoint {
    /// The model file.
    pub path: PathBuf,
    /// Its tensors.
    pub tensors: NamedTensors,
    /// Its header's metadata.
    pub metadata: HashMap<String, String>,
}

impl Checkpoint {
    /// Reads the model file of the checkpoint `path`.
    ///
    /// # Errors
    /// As [`load_safetensors`].
    pub(crate) fn read(path: &Path) -> Result<Self, NetsError> {
        let (tensors, metadata) = load_safetensors(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            tensors,
            metadata,
        })
    }

    /// The header's value of `key`, parsed.
    ///
    /// # Errors
    /// [`NetsError::BadFile`] naming the file and the key when it is missing or does not parse.
    pub(crate) fn value<T: FromStr>(&self, key: &str) -> Result<T, NetsError> {
        self.metadata
            .get(key)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| NetsError::BadFile {
                path: self.path.clone(),
                message: format!("checkpoint metadata lacks a valid `{key}`"),
            })
    }

    /// Restores `adam` from the moments file beside the checkpoint, `step` steps in.
    ///
    /// # Errors
    /// As [`load_safetensors`]; [`NetsError::MissingKey`] / [`NetsError::KeyShape`] when the
    /// moments do not match the parameters.
    pub(crate) fn restore_adam(&self, adam: &mut Adam, step: usize) -> Result<(), NetsError> {
        let apath = adam_path(&self.path);
        adam.restore(&load_safetensors(&apath)?.0, step, &apath)
    }
}
