//! Loading and saving SCALE weights: darts' own safetensors files, and the official code's
//! checkpoints (`torch.save({"epoch", "model_state", "optimizer_state"})`, or the same state
//! dict as safetensors) with their conditional batch norm folded to a per-channel affine.
//!
//! The official up blocks normalize without affine and then scale and shift by
//! `gamma = conv_gamma(c)`, `beta = conv_beta(c)`, two kernel-1 `Conv1d` of one latent code `c`
//! (`[256]`) that is the same for every input. Folding computes `gamma` and `beta` once:
//! `gamma[i] = sum_j conv_gamma.weight[i, j, 0] c[j] + conv_gamma.bias[i]`. The code lives in the
//! official latent file (`{"epoch", "latent_codes": {"weight": [1, 256]}}`); without it the code
//! is zero and `gamma`, `beta` are the biases.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Tensor};

use super::model::{ScaleConfig, ScaleNet};
use crate::nets::shared::{load_safetensors, safetensors_bytes, tensor_of_shape, NamedTensors};
use crate::nets::NetsError;

/// The up blocks that carry a (conditional) batch norm.
const NORMED_UP_BLOCKS: [&str; 4] = ["upconv1", "upconv2", "upconv3", "upconvC4"];

/// Metadata key of darts' files holding the [`ScaleConfig`] as JSON.
pub const CONFIG_KEY: &str = "darts.scale.config";

impl ScaleNet {
    /// Loads a checkpoint: darts' safetensors (`.safetensors`), or the official layout as
    /// safetensors or as a PyTorch file (`.pt`/`.pth`/`.tar`, key `model_state`). `latent`, for
    /// official checkpoints, is the official latent-code file (see the module docs). Sizes are
    /// read off the tensors' shapes.
    ///
    /// # Errors
    /// [`NetsError::BadFile`] when a file cannot be parsed or holds a tensor the network lacks,
    /// [`NetsError::MissingKey`] / [`NetsError::KeyShape`] naming the tensor (and both shapes)
    /// that does not fit, [`NetsError::File`] when a file cannot be read.
    pub fn load(path: &Path, latent: Option<&Path>) -> Result<Self, NetsError> {
        Self::from_tensors(read_tensors(path)?, latent, path)
    }

    /// The network of the tensors `tensors` read from `path` (see [`ScaleNet::load`]).
    ///
    /// # Errors
    /// As [`ScaleNet::load`], but for reading `path`.
    pub fn from_tensors(
        mut tensors: NamedTensors,
        latent: Option<&Path>,
        path: &Path,
    ) -> Result<Self, NetsError> {
        if tensors.contains_key("unet.upconv1.bn.conv_gamma.weight") {
            let code = match latent {
                Some(l) => Some(read_latent(l)?),
                None => None,
            };
            fold_conditional_norm(&mut tensors, code.as_ref(), path)?;
        }
        let config = infer_config(&tensors, path)?;
        let net = ScaleNet::new(config, 0)?;
        net.params.load(&tensors, path)?;
        Ok(net)
    }

    /// Saves every tensor into the safetensors file `path` (atomically), with the config and
    /// `metadata` in its header.
    ///
    /// # Errors
    /// [`NetsError::File`] when `path` cannot be written.
    pub fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), NetsError> {
        crate::nets::shared::checkpoint::write_model_file(path, &self.to_bytes(metadata)?)
    }

    /// The bytes of the file [`save`](Self::save) writes.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be serialized.
    pub fn to_bytes(&self, mut metadata: HashMap<String, String>) -> Result<Vec<u8>, NetsError> {
        let config =
            serde_json::to_string(&self.config).map_err(|e| NetsError::Invalid(e.to_string()))?;
        metadata.insert(CONFIG_KEY.into(), config);
        safetensors_bytes(&self.params.tensors(), metadata)
    }
}

/// Every tensor of a safetensors or PyTorch file, as `f32`.
fn read_tensors(path: &Path) -> Result<HashMap<String, Tensor>, NetsError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let bad = |m: String| NetsError::BadFile {
        path: path.to_path_buf(),
        message: m,
    };
    let raw: HashMap<String, Tensor> = match ext.as_str() {
        "safetensors" => load_safetensors(path)?.0,
        "pt" | "pth" | "tar" | "ckpt" => {
            if !path.is_file() {
                return Err(crate::io::FileError::io(
                    path,
                    std::io::Error::from(std::io::ErrorKind::NotFound),
                )
                .into());
            }
            crate::nets::shared::read_state_dict(path, Some("model_state"))?
                .into_iter()
                .collect()
        }
        _ => {
            return Err(bad(
                "unknown checkpoint format (use .safetensors, or .pt/.pth from PyTorch)".into(),
            ))
        }
    };
    raw.into_iter()
        .filter(|(k, _)| !k.ends_with("num_batches_tracked"))
        .map(|(k, t)| Ok((k, t.to_dtype(DType::F32)?)))
        .collect()
}

/// The official latent code `[256]` from its file (`latent_codes.weight`, `[1, 256]`).
fn read_latent(path: &Path) -> Result<Tensor, NetsError> {
    if !path.is_file() {
        return Err(crate::io::FileError::io(
            path,
            std::io::Error::from(std::io::ErrorKind::NotFound),
        )
        .into());
    }
    let tensors = crate::nets::shared::read_state_dict(path, Some("latent_codes"))?;
    let (_, w) = tensors
        .into_iter()
        .find(|(k, _)| k == "weight")
        .ok_or_else(|| NetsError::MissingKey {
            path: path.to_path_buf(),
            key: "latent_codes.weight".into(),
        })?;
    let dims = w.dims().to_vec();
    if dims.len() != 2 || dims[0] < 1 {
        return Err(NetsError::KeyShape {
            path: path.to_path_buf(),
            key: "latent_codes.weight".into(),
            expected: vec![1, 256],
            got: dims,
        });
    }
    Ok(w.to_dtype(DType::F32)?.get(0)?)
}

/// Replaces each up block's `conv_gamma` / `conv_beta` by the folded `gamma` / `beta`.
fn fold_conditional_norm(
    tensors: &mut HashMap<String, Tensor>,
    code: Option<&Tensor>,
    path: &Path,
) -> Result<(), NetsError> {
    for block in NORMED_UP_BLOCKS {
        for (conv, folded) in [("conv_gamma", "gamma"), ("conv_beta", "beta")] {
            let wk = format!("unet.{block}.bn.{conv}.weight");
            let bk = format!("unet.{block}.bn.{conv}.bias");
            let take = |t: &mut HashMap<String, Tensor>, k: &str| {
                t.remove(k).ok_or_else(|| NetsError::MissingKey {
                    path: path.to_path_buf(),
                    key: k.to_string(),
                })
            };
            let w = take(tensors, &wk)?;
            let b = take(tensors, &bk)?;
            let (c_out, c_dim) = match *w.dims() {
                [o, i, 1] => (o, i),
                _ => {
                    return Err(NetsError::KeyShape {
                        path: path.to_path_buf(),
                        key: wk,
                        expected: vec![b.elem_count(), 256, 1],
                        got: w.dims().to_vec(),
                    })
                }
            };
            if b.dims() != [c_out] {
                return Err(NetsError::KeyShape {
                    path: path.to_path_buf(),
                    key: bk,
                    expected: vec![c_out],
                    got: b.dims().to_vec(),
                });
            }
            let value = match code {
                Some(c) => {
                    if c.dims() != [c_dim] {
                        return Err(NetsError::KeyShape {
                            path: path.to_path_buf(),
                            key: "latent_codes.weight".into(),
                            expected: vec![1, c_dim],
                            got: c.dims().to_vec(),
                        });
                    }
                    (w.squeeze(2)?.matmul(&c.unsqueeze(1)?)?.squeeze(1)? + &b)?
                }
                None => b,
            };
            tensors.insert(format!("unet.{block}.bn.{folded}"), value);
        }
    }
    Ok(())
}

/// The sizes, from the shapes of three tensors and the presence of the color head.
fn infer_config(tensors: &HashMap<String, Tensor>, path: &Path) -> Result<ScaleConfig, NetsError> {
    let dim = |key: &str, axis: usize| -> Result<usize, NetsError> {
        let t = tensors.get(key).ok_or_else(|| NetsError::MissingKey {
            path: path.to_path_buf(),
            key: key.to_string(),
        })?;
        t.dims()
            .get(axis)
            .copied()
            .ok_or_else(|| NetsError::KeyShape {
                path: path.to_path_buf(),
                key: key.to_string(),
                expected: vec![0; axis + 1],
                got: t.dims().to_vec(),
            })
    };
    let config = ScaleConfig {
        filters: dim("unet.conv1.conv.weight", 0)?,
        features: dim("unet.upconvC5.up.weight", 1)?,
        hidden: dim("map2Dto3D.conv1.weight", 0)?,
        color: tensors.contains_key("map2Dto3D.conv8T.weight"),
    };
    config.check().map_err(|e| NetsError::BadFile {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    // The sizes come from single axes; the largest tensors of each part must also be in the file
    // with their full shapes, so that the network allocated for them is bounded by the file.
    let (f, h) = (config.filters, config.hidden);
    for (key, expected) in [
        ("unet.conv1.conv.weight", vec![f, 3, 4, 4]),
        ("unet.conv5.conv.weight", vec![8 * f, 8 * f, 4, 4]),
        (
            "unet.upconvC5.up.weight",
            vec![2 * f, config.features, 4, 4],
        ),
        ("map2Dto3D.conv1.weight", vec![h, config.mlp_input(), 1]),
        ("map2Dto3D.conv2.weight", vec![h, h, 1]),
    ] {
        tensor_of_shape(tensors, key, &expected, path)?;
    }
    Ok(config)
}
