//! The named tensors of a network: trainable parameters and running statistics, their seeded
//! initialization, and their exchange with checkpoint files (safetensors, darts' own layout).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};

use crate::nets::NetsError;
use crate::rng::SplitMix64;

/// Tensors by name, as a checkpoint file holds them.
pub type NamedTensors = HashMap<String, Tensor>;

/// Whether a named tensor is learned by the optimizer or updated by batch norm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A trainable parameter (weights, biases, batch-norm affines).
    Param,
    /// A running statistic of batch norm (updated in training mode, not by the optimizer).
    Buffer,
}

/// The named tensors of a network, in name order (the order they are saved in).
#[derive(Clone, Default)]
pub struct Params {
    entries: BTreeMap<String, (Var, Role)>,
    /// Elements that may still be allocated (none: no limit).
    budget: Option<usize>,
    /// The tensors of a file every added tensor must match, and the file.
    expected: Option<(NamedTensors, std::path::PathBuf)>,
}

impl Params {
    /// No tensor yet, and at most `elements` elements in all: a network whose sizes come from a
    /// file is refused before it allocates more than the file can hold.
    pub fn with_budget(elements: usize) -> Self {
        Self {
            budget: Some(elements),
            ..Self::default()
        }
    }

    /// No tensor yet; every tensor added must be one of `tensors` (read from `path`), of the same
    /// shape: a network whose sizes come from a file's header is refused at the first tensor the
    /// file does not hold, before it allocates more than the file holds. [`Params::load`] then
    /// copies the values; [`Params::end_matching`] lets go of the file's tensors.
    pub fn matching(tensors: &NamedTensors, path: &Path) -> Self {
        Self {
            expected: Some((tensors.clone(), path.to_path_buf())),
            ..Self::default()
        }
    }

    /// Ends the matching of [`Params::matching`] (tensors added later are not checked).
    pub fn end_matching(&mut self) {
        self.expected = None;
    }

    /// Registers `name` with `shape`, filled by `init` (uniform in `[-bound, bound]` from `rng`, or
    /// a constant).
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when the shape's element count overflows or exceeds what is left of
    /// the budget ([`Params::with_budget`]); [`NetsError::MissingKey`] / [`NetsError::KeyShape`]
    /// when matching a file ([`Params::matching`]) that lacks `name` or holds it in another shape.
    /// Nothing is allocated then.
    pub(crate) fn add(
        &mut self,
        name: &str,
        shape: &[usize],
        role: Role,
        init: Init,
        rng: &mut SplitMix64,
    ) -> Result<Var, NetsError> {
        let n = shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|&n| self.budget.is_none_or(|b| n <= b))
            .ok_or_else(|| {
                NetsError::Invalid(format!(
                    "tensor `{name}` of shape {shape:?} exceeds the {} elements left of the \
                     network's budget",
                    self.budget.unwrap_or(usize::MAX)
                ))
            })?;
        if let Some(b) = &mut self.budget {
            *b -= n;
        }
        if let Some((tensors, path)) = &self.expected {
            tensor_of_shape(tensors, name, shape, path)?;
        }
        let values: Vec<f32> = match init {
            Init::Uniform(bound) => (0..n).map(|_| rng.range(-bound, bound) as f32).collect(),
            Init::Constant(c) => vec![c as f32; n],
        };
        let var = Var::from_tensor(&Tensor::from_vec(values, shape, &Device::Cpu)?)?;
        self.entries.insert(name.to_string(), (var.clone(), role));
        Ok(var)
    }

    /// The trainable parameters, in name order.
    pub fn trainable(&self) -> Vec<Var> {
        self.entries
            .values()
            .filter(|(_, r)| *r == Role::Param)
            .map(|(v, _)| v.clone())
            .collect()
    }

    /// Every named tensor with its role, in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Var, Role)> {
        self.entries.iter().map(|(k, (v, r))| (k.as_str(), v, *r))
    }

    /// The number of trainable scalars whose names start with `prefix`.
    pub fn count(&self, prefix: &str) -> usize {
        self.iter()
            .filter(|(k, _, r)| *r == Role::Param && k.starts_with(prefix))
            .map(|(_, v, _)| v.elem_count())
            .sum()
    }

    /// Copies into every named tensor the tensor of the same name in `tensors` (read from `path`),
    /// converted to `f32`. `num_batches_tracked` counters are ignored.
    ///
    /// # Errors
    /// [`NetsError::MissingKey`] when a name is absent, [`NetsError::KeyShape`] when its shape
    /// differs (naming the key and both shapes), [`NetsError::BadFile`] when the file holds a
    /// tensor the network does not have or a non-finite value.
    pub fn load(&self, tensors: &HashMap<String, Tensor>, path: &Path) -> Result<(), NetsError> {
        for key in tensors.keys() {
            if !self.entries.contains_key(key) && !key.ends_with("num_batches_tracked") {
                return Err(NetsError::BadFile {
                    path: path.to_path_buf(),
                    message: format!("tensor `{key}` is not part of the network"),
                });
            }
        }
        for (key, (var, _)) in &self.entries {
            let t = tensor_of_shape(tensors, key, var.dims(), path)?;
            let t = t.to_dtype(DType::F32)?;
            let finite = t
                .flatten_all()?
                .to_vec1::<f32>()?
                .iter()
                .all(|x| x.is_finite());
            if !finite {
                return Err(NetsError::BadFile {
                    path: path.to_path_buf(),
                    message: format!("tensor `{key}` holds a non-finite value"),
                });
            }
            var.set(&t)?;
        }
        Ok(())
    }

    /// The tensors by name, for saving.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.entries
            .iter()
            .map(|(k, (v, _))| (k.clone(), v.as_tensor().clone()))
            .collect()
    }

    /// Writes every named tensor into the safetensors file `path` (atomically), with `metadata`.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when serialization fails, [`NetsError::File`] when `path` cannot be
    /// written.
    pub fn save(&self, path: &Path, metadata: HashMap<String, String>) -> Result<(), NetsError> {
        save_safetensors(path, &self.tensors(), metadata)
    }
}

/// The tensor `key` of `tensors` (read from `path`), which must have shape `shape`.
///
/// # Errors
/// [`NetsError::MissingKey`] when it is absent, [`NetsError::KeyShape`] (naming the key and both
/// shapes) when its shape differs.
pub(crate) fn tensor_of_shape<'a>(
    tensors: &'a NamedTensors,
    key: &str,
    shape: &[usize],
    path: &Path,
) -> Result<&'a Tensor, NetsError> {
    let t = tensors.get(key).ok_or_else(|| NetsError::MissingKey {
        path: path.to_path_buf(),
        key: key.to_string(),
    })?;
    if t.dims() != shape {
        return Err(NetsError::KeyShape {
            path: path.to_path_buf(),
            key: key.to_string(),
            expected: shape.to_vec(),
            got: t.dims().to_vec(),
        });
    }
    Ok(t)
}

/// How a tensor starts.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Init {
    /// Uniform in `[-b, b]` (PyTorch's default for convolutions and linears is `b = 1/sqrt(fan_in)`).
    Uniform(f64),
    /// Every entry the same.
    Constant(f64),
}

/// Writes `tensors` (f32) with `metadata` into the safetensors file `path`, atomically.
///
/// # Errors
/// [`NetsError::Tensor`] when a tensor cannot be read back or serialized, [`NetsError::File`]
/// when `path` cannot be written.
pub fn save_safetensors(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    metadata: HashMap<String, String>,
) -> Result<(), NetsError> {
    let bytes = safetensors_bytes(tensors, metadata)?;
    crate::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, &bytes))?;
    Ok(())
}

/// The bytes of the safetensors file [`save_safetensors`] writes.
///
/// # Errors
/// [`NetsError::Tensor`] when a tensor cannot be read back or serialized.
pub fn safetensors_bytes(
    tensors: &BTreeMap<String, Tensor>,
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>, NetsError> {
    let mut raw: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(tensors.len());
    for (k, t) in tensors {
        let v = t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        raw.push((k.clone(), t.dims().to_vec(), bytes));
    }
    let views = raw
        .iter()
        .map(|(k, shape, bytes)| {
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
                .map(|v| (k.clone(), v))
                .map_err(|e| NetsError::Tensor(e.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    safetensors::serialize(views, Some(metadata)).map_err(|e| NetsError::Tensor(e.to_string()))
}

/// Reads every tensor of the safetensors file `path`, with its metadata.
///
/// # Errors
/// [`NetsError::File`] when the file cannot be read, [`NetsError::BadFile`] when it is not a
/// valid safetensors file.
pub fn load_safetensors(path: &Path) -> Result<(NamedTensors, HashMap<String, String>), NetsError> {
    let bytes = std::fs::read(path).map_err(|e| crate::io::FileError::io(path, e))?;
    let bad = |m: String| NetsError::BadFile {
        path: path.to_path_buf(),
        message: m,
    };
    let (_, meta) =
        safetensors::SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
    let metadata = meta.metadata().clone().unwrap_or_default();
    let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| bad(e.to_string()))?;
    Ok((tensors, metadata))
}
