//! A [`ScaleDataset`] as a safetensors file ([`ScaleDataset::save`], [`ScaleDataset::load`]);
//! the format is documented on [`DATASET_FORMAT`].

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;
use std::str::FromStr;

use safetensors::tensor::{Dtype, SafeTensors, View};

use crate::io::FileError;
use crate::math::Vec3;
use crate::nets::scale::OrientedPoints;
use crate::nets::scale::{DatasetOptions, ScaleDataset};
use crate::nets::shared::Split;
use crate::nets::shared::DATASET_UNITS;
use crate::nets::NetsError;
use crate::template::Category;

/// The format name of a SCALE dataset file, in its metadata's `format`.
///
/// **Tensors** (`F` frames, `V` body vertices, `T` body triangles, `N` points per frame; little
/// endian):
/// - `frames` i64 `[F]`: source frame indices, strictly increasing; `split` i64 `[F]`: 0 train,
///   1 test.
/// - `body_triangles` i64 `[T, 3]`: vertex indices `< V`; `rest_body` f32 `[V, 3]`; `bodies` f32
///   `[F, V, 3]`.
/// - `truth_points`, `truth_normals`, `truth_colors`, `skinned_points`, `skinned_normals`,
///   `skinned_colors` f32 `[F, N, 3]`: normals unit (to 1e-4), colors in `[0, 1]`.
///
/// **Metadata** (strings): `format` = [`DATASET_FORMAT`], `category` (kebab-case name), `units`
/// (= [`DATASET_UNITS`]), `origin` (JSON `[x, y, z]`), `options` (JSON of [`DatasetOptions`]).
///
/// Every value is checked on load (finite, in range, shapes consistent); safetensors' parser checks
/// the header and that every tensor's bytes are in the file, so nothing is allocated beyond what
/// the file holds.
pub const DATASET_FORMAT: &str = "darts-scale-dataset-1";

/// A tensor whose bytes are made when the serializer asks for them.
struct Lazy<'a> {
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: Box<dyn Fn() -> Vec<u8> + 'a>,
}

impl View for Lazy<'_> {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Owned((self.bytes)())
    }
    fn data_len(&self) -> usize {
        self.shape.iter().product::<usize>() * self.dtype.bitsize() / 8
    }
}

fn f32_bytes<'a, I: Iterator<Item = &'a Vec3>>(vs: I) -> Vec<u8> {
    vs.flat_map(|v| [v.x, v.y, v.z])
        .flat_map(|x| (x as f32).to_le_bytes())
        .collect()
}

fn vec3s<'a>(shape: Vec<usize>, rows: Vec<&'a [Vec3]>) -> Lazy<'a> {
    Lazy {
        dtype: Dtype::F32,
        shape,
        bytes: Box::new(move || f32_bytes(rows.iter().flat_map(|r| r.iter()))),
    }
}

fn i64s(values: Vec<i64>, shape: Vec<usize>) -> Lazy<'static> {
    Lazy {
        dtype: Dtype::I64,
        shape,
        bytes: Box::new(move || values.iter().flat_map(|x| x.to_le_bytes()).collect()),
    }
}

const SETS: [&str; 2] = ["truth", "skinned"];

impl ScaleDataset {
    /// Writes the dataset to `path` (format: [`DATASET_FORMAT`]), atomically.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when the per-frame lists do not have one entry per frame of equal
    /// sizes; [`NetsError::DatasetFile`] when safetensors cannot serialize; a [`FileError`] when the
    /// file cannot be written.
    pub fn save(&self, path: &Path) -> crate::Result<()> {
        let (f, v, n) = (self.len(), self.rest_body.len(), self.points_per_frame());
        let consistent = self.split.len() == f
            && self.bodies.len() == f
            && self.truth.len() == f
            && self.skinned.len() == f
            && self.bodies.iter().all(|b| b.len() == v)
            && self
                .truth
                .iter()
                .chain(&self.skinned)
                .all(|p| p.points.len() == n && p.normals.len() == n && p.colors.len() == n);
        if !consistent {
            return Err(NetsError::Invalid(
                "the dataset's per-frame lists differ in length".into(),
            )
            .into());
        }
        let mut tensors: Vec<(String, Lazy)> = vec![
            (
                "frames".into(),
                i64s(self.frames.iter().map(|&x| x as i64).collect(), vec![f]),
            ),
            (
                "split".into(),
                i64s(
                    self.split
                        .iter()
                        .map(|&s| i64::from(s == Split::Test))
                        .collect(),
                    vec![f],
                ),
            ),
            (
                "body_triangles".into(),
                i64s(
                    self.body_triangles
                        .iter()
                        .flatten()
                        .map(|&i| i64::from(i))
                        .collect(),
                    vec![self.body_triangles.len(), 3],
                ),
            ),
            ("rest_body".into(), vec3s(vec![v, 3], vec![&self.rest_body])),
            (
                "bodies".into(),
                vec3s(
                    vec![f, v, 3],
                    self.bodies.iter().map(Vec::as_slice).collect(),
                ),
            ),
        ];
        for (name, set) in SETS.iter().zip([&self.truth, &self.skinned]) {
            let shape = vec![f, n, 3];
            tensors.push((
                format!("{name}_points"),
                vec3s(
                    shape.clone(),
                    set.iter().map(|p| p.points.as_slice()).collect(),
                ),
            ));
            tensors.push((
                format!("{name}_normals"),
                vec3s(
                    shape.clone(),
                    set.iter().map(|p| p.normals.as_slice()).collect(),
                ),
            ));
            tensors.push((
                format!("{name}_colors"),
                Lazy {
                    dtype: Dtype::F32,
                    shape,
                    bytes: Box::new(move || {
                        set.iter()
                            .flat_map(|p| p.colors.iter().flatten())
                            .flat_map(|x| x.to_le_bytes())
                            .collect()
                    }),
                },
            ));
        }
        let json = |what: &str, r: serde_json::Result<String>| {
            r.map_err(|e| dataset_error(path, what, format!("cannot write as JSON: {e}")))
        };
        let metadata = HashMap::from([
            ("format".to_string(), DATASET_FORMAT.to_string()),
            ("category".to_string(), self.category.name().to_string()),
            ("units".to_string(), self.units.clone()),
            (
                "origin".to_string(),
                json(
                    "origin",
                    serde_json::to_string(&[self.origin.x, self.origin.y, self.origin.z]),
                )?,
            ),
            (
                "options".to_string(),
                json("options", serde_json::to_string(&self.options))?,
            ),
        ]);
        let bytes = safetensors::serialize(tensors, Some(metadata))
            .map_err(|e| dataset_error(path, "header", e.to_string()))?;
        crate::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, &bytes))?;
        Ok(())
    }

    /// Points per frame (0 without frames).
    pub fn points_per_frame(&self) -> usize {
        self.truth.first().map_or(0, OrientedPoints::len)
    }

    /// Reads and validates a dataset written by [`ScaleDataset::save`].
    ///
    /// # Errors
    /// A [`FileError`] when the file cannot be read; [`NetsError::DatasetFile`] naming the file and
    /// the tensor or metadata entry when the file is not a safetensors file, a tensor or entry is
    /// missing, has the wrong type or shape, the shapes disagree, or a value is not finite or out
    /// of range (a normal not unit, a color outside `[0, 1]`, a triangle index not a vertex,
    /// frames not increasing, a split not 0 or 1, an unknown category, other units).
    pub fn load(path: &Path) -> crate::Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
        Ok(Reader::new(path, &bytes)?.dataset()?)
    }

    /// [`ScaleDataset::load`], then checks that the dataset's bodies are the body of the UV
    /// layout `layout` (one position per layout vertex), so that a dataset of another body is
    /// refused naming its file rather than failing later without it.
    ///
    /// # Errors
    /// As [`ScaleDataset::load`]; [`NetsError::DatasetFile`] naming the file and `rest_body`
    /// when the vertex counts differ.
    pub fn load_for(path: &Path, layout: &crate::nets::scale::UvLayout) -> crate::Result<Self> {
        let data = Self::load(path)?;
        let (got, want) = (data.rest_body.len(), layout.n_vertices());
        if got != want {
            return Err(dataset_error(
                path,
                "rest_body",
                format!(
                    "the dataset's body has {got} vertices, the UV layout's body {want}: a dataset of another body"
                ),
            )
            .into());
        }
        Ok(data)
    }
}

fn dataset_error(path: &Path, item: &str, why: impl Into<String>) -> NetsError {
    NetsError::DatasetFile {
        path: path.to_path_buf(),
        item: item.to_string(),
        why: why.into(),
    }
}

/// A parsed file with the checks of [`ScaleDataset::load`].
struct Reader<'a> {
    path: &'a Path,
    tensors: SafeTensors<'a>,
    metadata: HashMap<String, String>,
}

impl<'a> Reader<'a> {
    fn new(path: &'a Path, bytes: &'a [u8]) -> Result<Self, NetsError> {
        let bad = |e: safetensors::SafeTensorError| dataset_error(path, "header", e.to_string());
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(bad)?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let tensors = SafeTensors::deserialize(bytes).map_err(bad)?;
        Ok(Self {
            path,
            tensors,
            metadata,
        })
    }

    fn error(&self, item: &str, why: impl Into<String>) -> NetsError {
        dataset_error(self.path, item, why)
    }

    fn entry(&self, key: &str) -> Result<&str, NetsError> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| self.error(key, "missing metadata entry"))
    }

    /// The raw bytes of tensor `name`, checked to have `dtype` and a shape of `rank` dimensions.
    fn raw(
        &self,
        name: &str,
        dtype: Dtype,
        rank: usize,
    ) -> Result<(Vec<usize>, &'a [u8]), NetsError> {
        let t = self
            .tensors
            .tensor(name)
            .map_err(|_| self.error(name, "missing tensor"))?;
        if t.dtype() != dtype {
            return Err(self.error(name, format!("dtype {:?}, expected {dtype:?}", t.dtype())));
        }
        if t.shape().len() != rank {
            return Err(self.error(
                name,
                format!(
                    "shape {:?} has rank {}, expected {rank}",
                    t.shape(),
                    t.shape().len()
                ),
            ));
        }
        Ok((t.shape().to_vec(), t.data()))
    }

    fn expect_shape(&self, name: &str, got: &[usize], expected: &[usize]) -> Result<(), NetsError> {
        if got == expected {
            Ok(())
        } else {
            Err(self.error(name, format!("shape {got:?}, expected {expected:?}")))
        }
    }

    fn i64s(&self, name: &str, rank: usize) -> Result<(Vec<usize>, Vec<i64>), NetsError> {
        let (shape, data) = self.raw(name, Dtype::I64, rank)?;
        let values = data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().expect("chunks of 8 bytes")))
            .collect();
        Ok((shape, values))
    }

    /// Tensor `name` as f32 triples of shape `expected` (last dimension 3), every value finite.
    fn triples(&self, name: &str, expected: &[usize]) -> Result<Vec<[f32; 3]>, NetsError> {
        let (shape, data) = self.raw(name, Dtype::F32, expected.len())?;
        self.expect_shape(name, &shape, expected)?;
        let values: Vec<f32> = data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("chunks of 4 bytes")))
            .collect();
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(self.error(
                name,
                format!("value {} at flat index {i} is not finite", values[i]),
            ));
        }
        Ok(values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    }

    fn vec3s(&self, name: &str, expected: &[usize]) -> Result<Vec<Vec3>, NetsError> {
        Ok(self
            .triples(name, expected)?
            .into_iter()
            .map(|c| Vec3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
            .collect())
    }

    fn metadata_values(&self) -> Result<(Category, String, Vec3, DatasetOptions), NetsError> {
        let format = self.entry("format")?;
        if format != DATASET_FORMAT {
            return Err(self.error("format", format!("{format:?}, expected {DATASET_FORMAT:?}")));
        }
        let category = Category::from_str(self.entry("category")?)
            .map_err(|e| self.error("category", e.to_string()))?;
        let units = self.entry("units")?;
        if units != DATASET_UNITS {
            return Err(self.error("units", format!("{units:?}, expected {DATASET_UNITS:?}")));
        }
        let origin: [f64; 3] = serde_json::from_str(self.entry("origin")?)
            .map_err(|e| self.error("origin", e.to_string()))?;
        if origin.iter().any(|x| !x.is_finite()) {
            return Err(self.error("origin", "not finite"));
        }
        let options: DatasetOptions = serde_json::from_str(self.entry("options")?)
            .map_err(|e| self.error("options", e.to_string()))?;
        if options.category != category {
            return Err(self.error(
                "options",
                format!(
                    "category {} differs from the file's {category}",
                    options.category
                ),
            ));
        }
        Ok((category, units.to_string(), Vec3::from(origin), options))
    }

    fn dataset(&self) -> Result<ScaleDataset, NetsError> {
        let (category, units, origin, options) = self.metadata_values()?;
        let (shape, frames) = self.i64s("frames", 1)?;
        let f = shape[0];
        if f == 0 {
            return Err(self.error("frames", "no frame"));
        }
        if frames.iter().any(|&x| x < 0) || frames.windows(2).any(|w| w[0] >= w[1]) {
            return Err(self.error("frames", "not non-negative and strictly increasing"));
        }
        let (shape, split) = self.i64s("split", 1)?;
        self.expect_shape("split", &shape, &[f])?;
        let split = split
            .iter()
            .map(|&s| match s {
                0 => Ok(Split::Train),
                1 => Ok(Split::Test),
                _ => Err(self.error(
                    "split",
                    format!("value {s}, expected 0 (train) or 1 (test)"),
                )),
            })
            .collect::<Result<_, _>>()?;
        let (shape, _) = self.raw("rest_body", Dtype::F32, 2)?;
        let v = shape[0];
        if v == 0 {
            return Err(self.error("rest_body", "no vertex"));
        }
        let rest_body = self.vec3s("rest_body", &[v, 3])?;
        let (shape, triangles) = self.i64s("body_triangles", 2)?;
        self.expect_shape("body_triangles", &shape, &[shape[0], 3])?;
        if shape[0] == 0 {
            return Err(self.error("body_triangles", "no triangle"));
        }
        if let Some(&i) = triangles.iter().find(|&&i| i < 0 || i as usize >= v) {
            return Err(self.error(
                "body_triangles",
                format!("index {i} is not one of {v} vertices"),
            ));
        }
        let body_triangles = triangles
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]].map(|i| i as u32))
            .collect();
        let bodies = self.vec3s("bodies", &[f, v, 3])?;
        let (shape, _) = self.raw("truth_points", Dtype::F32, 3)?;
        let n = shape[1];
        if n == 0 {
            return Err(self.error("truth_points", "no point per frame"));
        }
        let truth = self.points("truth", f, n)?;
        let skinned = self.points("skinned", f, n)?;
        Ok(ScaleDataset {
            category,
            units,
            origin,
            options,
            frames: frames.iter().map(|&x| x as usize).collect(),
            split,
            body_triangles,
            rest_body,
            bodies: bodies.chunks_exact(v).map(<[Vec3]>::to_vec).collect(),
            truth,
            skinned,
        })
    }

    fn points(&self, set: &str, f: usize, n: usize) -> Result<Vec<OrientedPoints>, NetsError> {
        let shape = [f, n, 3];
        let points = self.vec3s(&format!("{set}_points"), &shape)?;
        let name = format!("{set}_normals");
        let normals = self.vec3s(&name, &shape)?;
        if let Some(i) = normals.iter().position(|m| (m.norm() - 1.0).abs() > 1e-4) {
            return Err(self.error(
                &name,
                format!("normal {i} has length {}", normals[i].norm()),
            ));
        }
        let name = format!("{set}_colors");
        let colors = self.triples(&name, &shape)?;
        if let Some(i) = colors
            .iter()
            .position(|c| c.iter().any(|x| !(0.0..=1.0).contains(x)))
        {
            return Err(self.error(
                &name,
                format!("color {i} {:?} is outside [0, 1]", colors[i]),
            ));
        }
        Ok((0..f)
            .map(|k| {
                let r = k * n..(k + 1) * n;
                OrientedPoints {
                    points: points[r.clone()].to_vec(),
                    normals: normals[r.clone()].to_vec(),
                    colors: colors[r].to_vec(),
                }
            })
            .collect())
    }
}
