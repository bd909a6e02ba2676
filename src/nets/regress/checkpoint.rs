//! Saving and loading regressor weights: darts' safetensors files with the [`RegressConfig`] as
//! JSON in the header (key [`CONFIG_KEY`]).

use std::collections::HashMap;
use std::path::Path;

use super::config::RegressConfig;
use super::error::RegressError;
use super::model::RegressNet;
use crate::nets::shared::{load_safetensors, safetensors_bytes, Params};

/// Metadata key of the regressor's weights files holding its [`RegressConfig`] as JSON.
pub const CONFIG_KEY: &str = "darts.regress.config";

impl RegressNet {
    /// Saves every tensor into the safetensors file `path` (atomically), with the configuration
    /// and `metadata` in its header.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `path` cannot be written.
    pub fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), RegressError> {
        Ok(crate::nets::shared::checkpoint::write_model_file(
            path,
            &self.to_bytes(metadata)?,
        )?)
    }

    /// The bytes of the file [`RegressNet::save`] writes (for writing it inside a
    /// [`crate::io::atomic::Transaction`] with other files).
    ///
    /// # Errors
    /// [`RegressError::Nets`] when a tensor cannot be serialized.
    pub fn to_bytes(&self, mut metadata: HashMap<String, String>) -> Result<Vec<u8>, RegressError> {
        let config =
            serde_json::to_string(&self.config).map_err(|e| RegressError::Config(e.to_string()))?;
        metadata.insert(CONFIG_KEY.into(), config);
        Ok(safetensors_bytes(&self.params.tensors(), metadata)?)
    }

    /// Loads into this network the tensors of `tensors` read from `path` with header
    /// `metadata`, which must name this network's configuration.
    ///
    /// # Errors
    /// As [`RegressNet::load_expecting`].
    pub(crate) fn restore(
        &self,
        tensors: &HashMap<String, candle_core::Tensor>,
        metadata: &HashMap<String, String>,
        path: &Path,
    ) -> Result<(), RegressError> {
        let config = config_of(metadata, path)?;
        if config != self.config {
            return Err(mismatch(path, &self.config, &config));
        }
        Ok(self.params.load(tensors, path)?)
    }

    /// Loads the network saved in `path`, of the configuration its header names.
    ///
    /// # Errors
    /// [`RegressError::NotRegressWeights`] when the header has no or an unreadable
    /// configuration, [`RegressError::Config`] when it is out of range, [`RegressError::Nets`]
    /// when the file cannot be read or a tensor is missing, extra, of another shape (naming it
    /// and both shapes) or non-finite.
    pub fn load(path: &Path) -> Result<Self, RegressError> {
        Self::load_inner(path, None)
    }

    /// Loads the network saved in `path`, which must be of configuration `expected`.
    ///
    /// # Errors
    /// [`RegressError::ConfigMismatch`] when the file is for another configuration (both named),
    /// and the errors of [`RegressNet::load`].
    pub fn load_expecting(path: &Path, expected: &RegressConfig) -> Result<Self, RegressError> {
        Self::load_inner(path, Some(expected))
    }

    fn load_inner(path: &Path, expected: Option<&RegressConfig>) -> Result<Self, RegressError> {
        let (tensors, metadata) = load_safetensors(path)?;
        let config = config_of(&metadata, path)?;
        if let Some(want) = expected {
            if *want != config {
                return Err(mismatch(path, want, &config));
            }
        }
        // The configuration comes from the file: every tensor the network it describes registers
        // must be one of the file's, of the same shape (nothing larger than the file is
        // allocated).
        let net = RegressNet::build(config, 0, Params::matching(&tensors, path))?;
        net.params.load(&tensors, path)?;
        Ok(net)
    }
}

/// The configuration in the header `metadata` of `path`.
fn config_of(
    metadata: &HashMap<String, String>,
    path: &Path,
) -> Result<RegressConfig, RegressError> {
    let not_ours = |why: String| RegressError::NotRegressWeights {
        path: path.to_path_buf(),
        why,
    };
    let json = metadata
        .get(CONFIG_KEY)
        .ok_or_else(|| not_ours(format!("its header has no `{CONFIG_KEY}`")))?;
    serde_json::from_str(json).map_err(|e| not_ours(format!("`{CONFIG_KEY}`: {e}")))
}

/// The mismatch of `expected` and the configuration `found` in `path`.
fn mismatch(
    path: &std::path::Path,
    expected: &RegressConfig,
    found: &RegressConfig,
) -> RegressError {
    let json = |c: &RegressConfig| serde_json::to_string(c).unwrap_or_else(|e| e.to_string());
    RegressError::ConfigMismatch {
        path: path.to_path_buf(),
        expected: json(expected),
        found: json(found),
    }
}
