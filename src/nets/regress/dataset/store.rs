//! The dataset folder: the manifest ([`Manifest`]), its checked reader ([`parse_manifest`],
//! [`RegressDataset::load`]) and a sample's files ([`RegressDataset::sample`]). The layout is in
//! the [module docs of the dataset](super).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

use super::views::ViewRecord;
use super::RegressDataOptions;
use crate::camera::Camera;
use crate::lines::FeatureLine;
use crate::nets::shared::Split;
use crate::nets::NetsError;
use crate::render::GBuffer;
use crate::template::Category;

/// The `format` entry of a dataset's manifest.
pub const DATASET_FORMAT: &str = "darts-regress-dataset-1";
/// The manifest's file name.
pub const MANIFEST_NAME: &str = "manifest.json";
/// The most samples a dataset may hold.
pub const MAX_SAMPLES: usize = 1_000_000;
/// The largest image side, pixels.
pub const MAX_SIDE: u32 = 2048;
/// The largest manifest read, bytes (a million samples take about 600 MB).
const MAX_MANIFEST_BYTES: u64 = 1 << 30;

/// The image files of a sample, in [`GBuffer`] order.
pub(super) const IMAGE_FILES: [&str; 4] = ["shaded.png", "albedo.png", "normal.png", "mask.png"];
/// The camera file of a sample.
pub(super) const CAMERA_FILE: &str = "camera.json";
/// The lines file of a sample.
pub(super) const LINES_FILE: &str = "lines.json";

/// One warp of one category.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarpRecord {
    /// The category.
    pub category: Category,
    /// The warp's index within its category.
    pub index: usize,
    /// Its split (every sample of it has this split).
    pub split: Split,
    /// Its seed (of [`super::warped_garment`]).
    pub seed: u64,
    /// Its flare, lengthening and RBF amplitude factors.
    pub factors: [f64; 3],
}

/// One sample of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleRecord {
    /// The garment category.
    pub category: Category,
    /// The warp's index within its category.
    pub warp: usize,
    /// The pose, an index into [`Manifest::poses`].
    pub pose: usize,
    /// The split (its warp's).
    pub split: Split,
    /// The camera's placement, the lights and the albedo.
    pub view: ViewRecord,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// The units of every position ([`crate::nets::shared::DATASET_UNITS`]).
    pub units: String,
    /// The world frame, in words.
    pub frame: String,
    /// The options the dataset was made with.
    pub options: RegressDataOptions,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Each category's line names, in template order.
    pub lines: BTreeMap<Category, Vec<String>>,
    /// Every warp, category-major.
    pub warps: Vec<WarpRecord>,
    /// The pose names.
    pub poses: Vec<String>,
    /// The samples; sample `k`'s files are in `samples/{k:06}/`.
    pub samples: Vec<SampleRecord>,
}

/// A sample's folder, relative to the dataset's.
pub(super) fn sample_dir(k: usize) -> PathBuf {
    Path::new("samples").join(format!("{k:06}"))
}

/// Whether the folder `dir` holds a dataset darts wrote: a `manifest.json` whose `format` entry is
/// [`DATASET_FORMAT`] (read up to the manifest's largest size; any other file named
/// `manifest.json` does not make a folder one `darts regress data` may replace).
pub fn is_dataset_folder(dir: &Path) -> bool {
    #[derive(Deserialize)]
    struct Format {
        format: String,
    }
    let path = dir.join(MANIFEST_NAME);
    let Ok(file) = std::fs::File::open(&path) else {
        return false;
    };
    if file
        .metadata()
        .map_or(true, |m| !m.is_file() || m.len() > MAX_MANIFEST_BYTES)
    {
        return false;
    }
    let reader = std::io::BufReader::new(file);
    serde_json::from_reader::<_, Format>(reader).is_ok_and(|f| f.format == DATASET_FORMAT)
}

fn bad(path: &Path, item: impl Into<String>, why: impl Into<String>) -> NetsError {
    NetsError::DatasetFile {
        path: path.to_path_buf(),
        item: item.into(),
        why: why.into(),
    }
}

/// Parses and checks a manifest's bytes; `path` names it in errors.
///
/// # Errors
/// [`NetsError::DatasetFile`] naming `path` and the entry: not JSON of the [`Manifest`] form,
/// another format, an option out of range, sizes that differ from the options, more than
/// [`MAX_SAMPLES`] samples, or a sample naming a category, warp or pose the manifest does not
/// have, or with another split than its warp's.
pub fn parse_manifest(bytes: &[u8], path: &Path) -> Result<Manifest, NetsError> {
    let m: Manifest =
        serde_json::from_slice(bytes).map_err(|e| bad(path, "json", e.to_string()))?;
    if m.format != DATASET_FORMAT {
        return Err(bad(
            path,
            "format",
            format!("{:?}, expected {DATASET_FORMAT:?}", m.format),
        ));
    }
    m.options
        .check()
        .map_err(|e| bad(path, "options", e.to_string()))?;
    let o = &m.options;
    if m.width != o.size || m.height != o.size {
        let why = format!("{} x {}, the options say {}", m.width, m.height, o.size);
        return Err(bad(path, "width/height", why));
    }
    if m.samples.len() != o.count {
        let why = format!("{} samples, the options say {}", m.samples.len(), o.count);
        return Err(bad(path, "samples", why));
    }
    let n_warps = o.categories.len() * o.warps;
    if m.warps.len() != n_warps {
        let why = format!("{} warps, the options say {n_warps}", m.warps.len());
        return Err(bad(path, "warps", why));
    }
    for (k, w) in m.warps.iter().enumerate() {
        let (c, i) = (o.categories[k / o.warps], k % o.warps);
        if w.category != c || w.index != i {
            let why = format!("{} warp {}, expected {c} warp {i}", w.category, w.index);
            return Err(bad(path, format!("warps[{k}]"), why));
        }
        if !w.factors.iter().all(|f| f.is_finite()) {
            return Err(bad(path, format!("warps[{k}].factors"), "not finite"));
        }
    }
    if let Some(c) = o.categories.iter().find(|c| !m.lines.contains_key(c)) {
        return Err(bad(path, "lines", format!("no line names for {c}")));
    }
    for (k, s) in m.samples.iter().enumerate() {
        let item = |field: &str| format!("samples[{k}].{field}");
        let Some(c) = o.categories.iter().position(|&c| c == s.category) else {
            let why = format!("{} is not among the dataset's categories", s.category);
            return Err(bad(path, item("category"), why));
        };
        if s.warp >= o.warps {
            let why = format!("{}, the dataset has {} warps per category", s.warp, o.warps);
            return Err(bad(path, item("warp"), why));
        }
        if s.pose >= m.poses.len() {
            let why = format!("{}, the dataset has {} poses", s.pose, m.poses.len());
            return Err(bad(path, item("pose"), why));
        }
        let warp_split = m.warps[c * o.warps + s.warp].split;
        if s.split != warp_split {
            let why = format!("{:?}, its warp is {warp_split:?}", s.split);
            return Err(bad(path, item("split"), why));
        }
        let v = &s.view;
        let lights = v
            .lights
            .iter()
            .flat_map(|l| l.position.iter().chain([&l.intensity]));
        let finite = [
            v.azimuth_degrees,
            v.elevation_degrees,
            v.distance,
            v.ambient,
        ]
        .iter()
        .chain(lights)
        .all(|x| x.is_finite());
        if !finite || v.lights.len() > 16 {
            return Err(bad(
                path,
                item("view"),
                "a non-finite number or over 16 lights",
            ));
        }
    }
    Ok(m)
}

/// A dataset folder with its checked manifest; samples are read on demand.
#[derive(Clone, Debug, PartialEq)]
pub struct RegressDataset {
    /// The folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
}

/// One sample read back.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Its index.
    pub index: usize,
    /// Its manifest record.
    pub record: SampleRecord,
    /// Its camera.
    pub camera: Camera,
    /// Its ground-truth lines (world frame).
    pub lines: Vec<FeatureLine>,
    /// Its four images.
    pub images: GBuffer,
}

fn read_png(path: &Path, width: u32, height: u32) -> Result<image::DynamicImage, NetsError> {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| bad(path, "image", e.to_string()))?
        .with_guessed_format()
        .map_err(|e| bad(path, "image", e.to_string()))?;
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| bad(path, "image", e.to_string()))?;
    if (img.width(), img.height()) != (width, height) {
        let why = format!(
            "{} x {}, expected {width} x {height}",
            img.width(),
            img.height()
        );
        return Err(bad(path, "image size", why));
    }
    Ok(img)
}

/// The decoded PNG at `path` as the image type `pick` accepts (`want` names it in the error).
fn decoded<T>(
    path: &Path,
    (w, h): (u32, u32),
    want: &str,
    pick: impl FnOnce(image::DynamicImage) -> Result<T, image::DynamicImage>,
) -> Result<T, NetsError> {
    pick(read_png(path, w, h)?).map_err(|other| {
        bad(
            path,
            "image",
            format!("{:?}, expected {want}", other.color()),
        )
    })
}

fn rgb(path: &Path, size: (u32, u32)) -> Result<RgbImage, NetsError> {
    decoded(path, size, "RGB8", |i| match i {
        image::DynamicImage::ImageRgb8(i) => Ok(i),
        other => Err(other),
    })
}

fn gray(path: &Path, size: (u32, u32)) -> Result<GrayImage, NetsError> {
    decoded(path, size, "L8", |i| match i {
        image::DynamicImage::ImageLuma8(i) => Ok(i),
        other => Err(other),
    })
}

impl RegressDataset {
    /// Reads and checks the manifest of the dataset folder `dir` ([`parse_manifest`]).
    ///
    /// # Errors
    /// [`NetsError::DatasetFile`] naming the manifest: it cannot be read, is over 1 GiB, or fails
    /// [`parse_manifest`].
    pub fn load(dir: &Path) -> Result<Self, NetsError> {
        let path = dir.join(MANIFEST_NAME);
        let mut bytes = Vec::new();
        std::fs::File::open(&path)
            .and_then(|f| f.take(MAX_MANIFEST_BYTES + 1).read_to_end(&mut bytes))
            .map_err(|e| bad(&path, "file", e.to_string()))?;
        if bytes.len() as u64 > MAX_MANIFEST_BYTES {
            return Err(bad(&path, "file", "over 1 GiB"));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest: parse_manifest(&bytes, &path)?,
        })
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.manifest.samples.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.manifest.samples.is_empty()
    }

    /// The indices of the samples of `split`.
    pub fn indices(&self, split: Split) -> Vec<usize> {
        let s = &self.manifest.samples;
        (0..s.len()).filter(|&k| s[k].split == split).collect()
    }

    /// The folder of sample `k`.
    pub fn sample_dir(&self, k: usize) -> PathBuf {
        self.dir.join(sample_dir(k))
    }

    /// Reads sample `k` and checks it against the manifest: images of the manifest's size (RGB8,
    /// the mask L8), a valid camera of that size, lines named as the category's.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when `k` is not a sample; [`NetsError::DatasetFile`] naming the file
    /// that cannot be read or does not fit.
    pub fn sample(&self, k: usize) -> Result<Sample, NetsError> {
        let record = self.manifest.samples.get(k).cloned().ok_or_else(|| {
            NetsError::Invalid(format!("sample {k} of a {}-sample dataset", self.len()))
        })?;
        let dir = self.sample_dir(k);
        let (w, h) = (self.manifest.width, self.manifest.height);
        let camera_path = dir.join(CAMERA_FILE);
        let camera = Camera::from_json_file(&camera_path)
            .map_err(|e| bad(&camera_path, "camera", e.to_string()))?;
        if (camera.width(), camera.height()) != (w, h) {
            let why = format!(
                "{} x {}, expected {w} x {h}",
                camera.width(),
                camera.height()
            );
            return Err(bad(&camera_path, "camera size", why));
        }
        let lines_path = dir.join(LINES_FILE);
        let lines = crate::fit::files::read_target_lines(&lines_path)
            .map_err(|e| bad(&lines_path, "lines", e.to_string()))?;
        let names: Vec<&str> = lines.iter().map(|l| l.name.as_str()).collect();
        let expected = self.manifest.lines.get(&record.category);
        if expected.is_none_or(|e| e.iter().map(String::as_str).ne(names.iter().copied())) {
            let why = format!("lines {names:?}, expected {expected:?}");
            return Err(bad(&lines_path, "line names", why));
        }
        let [shaded, albedo, normals, mask] = IMAGE_FILES.map(|f| dir.join(f));
        let images = GBuffer {
            shaded: rgb(&shaded, (w, h))?,
            albedo: rgb(&albedo, (w, h))?,
            normals: rgb(&normals, (w, h))?,
            mask: gray(&mask, (w, h))?,
        };
        Ok(Sample {
            index: k,
            record,
            camera,
            lines,
            images,
        })
    }
}

/// What [`RegressDataset::stage_export`] writes as `sample.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExportedSample {
    /// The dataset sample it was.
    pub sample: usize,
    /// Its pose's name.
    pub pose: String,
    /// Its record (category, warp, split, view).
    pub record: SampleRecord,
}

impl Sample {
    /// The shaded render with the mask as its alpha channel (RGBA): the image form
    /// `darts reconstruct` reads, garment and silhouette in one file.
    pub fn rgba(&self) -> image::RgbaImage {
        let GBuffer { shaded, mask, .. } = &self.images;
        image::RgbaImage::from_fn(shaded.width(), shaded.height(), |x, y| {
            let [r, g, b] = shaded.get_pixel(x, y).0;
            image::Rgba([r, g, b, mask.get_pixel(x, y).0[0]])
        })
    }
}

impl RegressDataset {
    /// Stages sample `k` as an input of `darts reconstruct` in the folder `dir`: `image.png`
    /// ([`Sample::rgba`]), `camera.json`, `lines.json` (its ground-truth lines, the dataset's
    /// frame) and `sample.json` ([`ExportedSample`]).
    ///
    /// # Errors
    /// The errors of [`RegressDataset::sample`] and of staging the files.
    pub fn stage_export(
        &self,
        k: usize,
        tx: &mut crate::io::atomic::Transaction,
        dir: &Path,
    ) -> crate::Result<()> {
        let s = self.sample(k)?;
        tx.create_dir_all(dir)?;
        let image_path = dir.join("image.png");
        let png = crate::render::encode_rgba_png(&s.rgba())
            .map_err(|e| crate::io::FileError::io(&image_path, e))?;
        tx.write_bytes(&image_path, &png)?;
        crate::template::stage_json(tx, &dir.join(CAMERA_FILE), &s.camera)?;
        crate::fit::files::stage_target_lines(tx, &dir.join(LINES_FILE), &s.lines)?;
        let pose = self
            .manifest
            .poses
            .get(s.record.pose)
            .cloned()
            .unwrap_or_default();
        let exported = ExportedSample {
            sample: k,
            pose,
            record: s.record,
        };
        crate::template::stage_json(tx, &dir.join("sample.json"), &exported)?;
        Ok(())
    }
}
