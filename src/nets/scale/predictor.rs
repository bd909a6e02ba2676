//! A trained SCALE model applied to a body: the positional map of the posed body, the UNet, the
//! decoder on every patch point, and the points and normals moved out of the patches' local
//! frames (S1.4) into the body's space. This is the plug-in that supplies patches.
//!
//! The network works in metres (as the official model): positions are scaled by
//! [`ScaleModel::meters_per_unit`] on the way in and back on the way out, so predictions are in
//! the body's units (decimetres for the bundled body).

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use candle_core::{Device, Tensor};

use super::fast::decoder::{DecodedPoints, FastDecoder};
use super::fast::unet::FastUnet;
use super::model::ScaleNet;
use crate::math::Vec3;
use crate::mesh::FaceId;
use crate::names::Named;
use crate::nets::scale::{
    adaptive_counts, face_frames, patch_areas, patch_areas_within_labels, patch_samples,
    pixel_frames, FrameConvention, OrientedPoints, UvLayout, UvRaster,
};
use crate::nets::shared::load_safetensors;
use crate::nets::NetsError;

/// Metadata keys of a model file besides the network's config.
pub const RESOLUTION_KEY: &str = "darts.scale.resolution";
/// The UV map resolution of the official SCALE models (32 x 32: 798 valid pixels on SMPL's
/// layout).
pub const OFFICIAL_RESOLUTION: usize = 32;

/// Metres per body unit with which official checkpoints are run: darts' bodies are in
/// decimetres, the official network works in metres.
pub const OFFICIAL_METERS_PER_UNIT: f64 = 0.1;

/// Frame convention key (`unit-edges` or `official`).
pub const CONVENTION_KEY: &str = "darts.scale.frames";
/// Metres per body unit key.
pub const UNITS_KEY: &str = "darts.scale.meters_per_unit";
/// Basis key (`pixel` or `surface`); a file without it has the pixel basis.
pub const BASIS_KEY: &str = "darts.scale.basis";

/// Where the points of a patch sit before their residuals move them (the basis points `t` of the
/// SCALE paper's Eq. 5: `x = t + T r`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Basis {
    /// Every point of patch `k` at its pixel's body point `t_k`, as the paper and the official
    /// code: the decoder spreads the points over the patch itself. Official checkpoints use it.
    #[default]
    Pixel,
    /// Each point at the body point under its own `(p, q)` in its pixel's UV square
    /// ([`UvRaster::surface_point`]), in the frame of the body face there: the patch starts as
    /// the piece of body surface it stands for, so a zero residual is the undressed body, a local
    /// normal `(0, 0, 1)` the body's face normal, and the decoder learns the clothing's offset
    /// from it (the per-point basis of SCALE's successor, POP).
    Surface,
}

crate::names::named! {
    Basis, "patch basis" {
        Pixel = "pixel": "every point of a patch at its pixel's body point (the paper, official checkpoints)",
        Surface = "surface": "each point at the body point under its own (p, q) (the shipped models)",
    }
}

/// How many points each patch gets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sampling {
    /// A regular `g x g` grid per patch (the official 4 x 4 = 16).
    Grid(usize),
    /// `total` points spread evenly over the patches (the first `total % K` patches get one more).
    Uniform(usize),
    /// `total` points with counts proportional to each patch's area (S1.5), measured on a first
    /// 4 x 4 prediction.
    Adaptive(usize),
}

impl std::fmt::Display for Sampling {
    /// `grid:G`, `uniform:N` or `adaptive:N`, as its `FromStr` reads it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sampling::Grid(g) => write!(f, "grid:{g}"),
            Sampling::Uniform(n) => write!(f, "uniform:{n}"),
            Sampling::Adaptive(n) => write!(f, "adaptive:{n}"),
        }
    }
}

/// `text` cut to its first 60 characters with `...` (a metadata value named in an error).
fn cut(text: &str) -> String {
    match text.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &text[..i]),
        None => text.to_string(),
    }
}

impl Sampling {
    /// The largest grid side `G` of `grid:G` (64 x 64 = 4,096 points per patch).
    pub const MAX_GRID_SIDE: usize = 64;
    /// The most points a prediction makes in all (`uniform:N` and `adaptive:N` take at most this
    /// `N`; a grid over a model's patches may not exceed it either).
    pub const MAX_POINTS: usize = 10_000_000;
}

impl std::str::FromStr for Sampling {
    type Err = NetsError;

    /// Parses `grid:G`, `uniform:N` or `adaptive:N` (the command line's `--sampling`), `G` in
    /// `1..=`[`Sampling::MAX_GRID_SIDE`] and `N` in `1..=`[`Sampling::MAX_POINTS`].
    ///
    /// # Errors
    /// [`NetsError::Invalid`] naming the text when it is not of that form or its number is out
    /// of range.
    fn from_str(s: &str) -> Result<Self, NetsError> {
        let bad = || {
            NetsError::Invalid(format!(
                "expected grid:G, uniform:N or adaptive:N with a whole number, got {s:?}"
            ))
        };
        let (kind, n) = s.split_once(':').ok_or_else(bad)?;
        let n: u128 = n.trim().parse().map_err(|_| bad())?;
        let max = match kind {
            "grid" => Self::MAX_GRID_SIDE,
            "uniform" | "adaptive" => Self::MAX_POINTS,
            _ => return Err(bad()),
        };
        let n = match usize::try_from(n) {
            Ok(n) if (1..=max).contains(&n) => n,
            _ => {
                return Err(NetsError::Invalid(format!(
                    "{s:?}: out of range: {kind}:N takes N from 1 to {max}"
                )))
            }
        };
        Ok(match kind {
            "grid" => Sampling::Grid(n),
            "uniform" => Sampling::Uniform(n),
            _ => Sampling::Adaptive(n),
        })
    }
}

/// Wall time of the phases of one prediction, seconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct PhaseTimes {
    /// Positional map and local frames.
    pub posmap: f64,
    /// UNet.
    pub unet: f64,
    /// Decoder and the frame transform.
    pub mlp: f64,
}

/// What [`ScaleModel::predict`] returns.
pub struct Prediction {
    /// Points, unit normals and colors in the body's space.
    pub points: OrientedPoints,
    /// Where each point starts: the undressed body at the point's sample (its basis point) with
    /// its frame's normal, what a zero residual and a local normal of `(0, 0, 1)` would give;
    /// colors gray. In the surface basis this is the body sampled exactly as the prediction is.
    pub start: OrientedPoints,
    /// The patch (valid pixel) of each point.
    pub patch_of_point: Vec<u32>,
    /// For [`Sampling::Grid`], the grid side (points of a patch are its grid, p major).
    pub grid: Option<usize>,
    /// Phase times.
    pub times: PhaseTimes,
}

impl Prediction {
    /// For a grid prediction, the triangles of every patch's grid (two per cell), indices into
    /// the points; empty otherwise.
    pub fn patch_triangles(&self) -> Vec<[usize; 3]> {
        let Some(g) = self.grid.filter(|&g| g >= 2) else {
            return Vec::new();
        };
        let m = g * g;
        let k = self.points.len() / m;
        let mut t = Vec::with_capacity(k * (g - 1) * (g - 1) * 2);
        for patch in 0..k {
            let at = |i: usize, j: usize| patch * m + i * g + j;
            for i in 0..g - 1 {
                for j in 0..g - 1 {
                    t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                    t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
                }
            }
        }
        t
    }
}

/// A SCALE network with the body raster it was trained on.
pub struct ScaleModel {
    /// The network.
    pub net: ScaleNet,
    /// The valid pixels of the body's UV layout.
    pub raster: UvRaster,
    /// How local frames are built.
    pub convention: FrameConvention,
    /// Metres per body unit (0.1 for decimetres).
    pub meters_per_unit: f64,
    /// Where a patch's points start ([`Basis::Pixel`] unless set).
    pub basis: Basis,
    /// The surface points of every patch's samples, by count per patch, located on first use.
    located: Mutex<HashMap<usize, SurfacePlaces>>,
    fast: FastDecoder,
    fast_unet: FastUnet,
}

/// The name of a frame convention in model files.
pub fn convention_name(c: FrameConvention) -> &'static str {
    match c {
        FrameConvention::Official => "official",
        _ => "unit-edges",
    }
}

impl ScaleModel {
    /// Wraps `net` for the body raster `raster`.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] when `meters_per_unit` is not a positive finite number.
    pub fn new(
        net: ScaleNet,
        raster: UvRaster,
        convention: FrameConvention,
        meters_per_unit: f64,
    ) -> Result<Self, NetsError> {
        if !(meters_per_unit.is_finite() && meters_per_unit > 0.0) {
            return Err(NetsError::Invalid(format!(
                "metres per unit {meters_per_unit} is not positive"
            )));
        }
        let fast = FastDecoder::new(&net.decoder)?;
        let fast_unet = FastUnet::new(&net.unet)?;
        Ok(Self {
            net,
            raster,
            convention,
            meters_per_unit,
            basis: Basis::Pixel,
            located: Mutex::default(),
            fast,
            fast_unet,
        })
    }

    /// The decoder prepared for inference (folded from the network's current weights).
    pub fn decoder(&self) -> &FastDecoder {
        &self.fast
    }

    /// The UNet's features `[1, F, R, R]` of one positional map `[1, 3, R, R]` (as
    /// [`ScaleModel::inputs`] makes it), by the inference UNet: the network's `unet` in evaluation
    /// mode, folded and without a tensor library's per-operation overhead.
    ///
    /// # Errors
    /// [`NetsError::Shape`] for another input shape (a batch, a side that is not a multiple of 32).
    pub fn features(&self, posmap: &Tensor) -> Result<Tensor, NetsError> {
        self.fast_unet.forward(posmap)
    }

    /// Re-folds the decoder and the UNet after the network's weights changed (training), and
    /// forgets the located surface points of the patches (call it after changing `raster` too).
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be read.
    pub fn refresh(&mut self) -> Result<(), NetsError> {
        self.fast = FastDecoder::new(&self.net.decoder)?;
        self.fast_unet = FastUnet::new(&self.net.unet)?;
        self.located = Mutex::default();
        Ok(())
    }

    /// Loads a darts model file (safetensors with the raster's resolution, the frame convention
    /// and the units in its metadata) for the body UV layout `layout`.
    ///
    /// # Errors
    /// The errors of [`ScaleNet::load`] and [`UvRaster::new`]; [`NetsError::BadFile`] when the
    /// metadata lacks an entry or holds a bad one, or for a PyTorch file (`.pt`: an official
    /// checkpoint, see [`load_official`](Self::load_official)).
    pub fn load(path: &Path, layout: &UvLayout) -> Result<Self, NetsError> {
        let bad = |m: String| NetsError::BadFile {
            path: path.to_path_buf(),
            message: m,
        };
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ["pt", "pth", "tar", "ckpt"].contains(&ext.to_ascii_lowercase().as_str()) {
            return Err(bad(
                "a PyTorch checkpoint, not a darts SCALE model file: an official SCALE checkpoint \
                 loads with its latent file (--latent, ScaleModel::load_official)"
                    .into(),
            ));
        }
        let (tensors, meta) = load_safetensors(path)?;
        let get = |k: &str| {
            meta.get(k).ok_or_else(|| {
                bad(format!(
                    "metadata has no `{k}` (not a darts SCALE model file)"
                ))
            })
        };
        let text = get(RESOLUTION_KEY)?;
        let (lo, hi) = (
            crate::nets::scale::uv::posmap::MIN_RESOLUTION,
            crate::nets::scale::uv::posmap::MAX_RESOLUTION,
        );
        let resolution = text
            .parse::<usize>()
            .ok()
            .filter(|r| r.is_power_of_two() && (lo..=hi).contains(r))
            .ok_or_else(|| {
                bad(format!(
                    "metadata `{RESOLUTION_KEY}` = {:?} is not a power of two in {lo}..={hi}",
                    cut(text)
                ))
            })?;
        let convention = match get(CONVENTION_KEY)?.as_str() {
            "official" => FrameConvention::Official,
            "unit-edges" => FrameConvention::UnitEdges,
            other => return Err(bad(format!("unknown frame convention `{other}`"))),
        };
        let text = get(UNITS_KEY)?;
        let mpu = text
            .parse::<f64>()
            .ok()
            .filter(|m| m.is_finite() && *m > 0.0)
            .ok_or_else(|| {
                bad(format!(
                    "metadata `{UNITS_KEY}` = {:?} is not a finite number > 0 (metres per unit)",
                    cut(text)
                ))
            })?;
        let basis = match meta.get(BASIS_KEY) {
            None => Basis::Pixel,
            Some(name) => name.parse::<Basis>().map_err(|e| bad(e.to_string()))?,
        };
        let net = ScaleNet::from_tensors(tensors, None, path)?;
        let raster = UvRaster::new(layout, resolution)?;
        let mut model = Self::new(net, raster, convention, mpu)?;
        model.basis = basis;
        Ok(model)
    }

    /// Loads an official SCALE checkpoint (`.pt` with `model_state`, or the same state as
    /// safetensors: [`ScaleNet::load`]) with its latent-code file `latent`, for the body UV layout
    /// `layout`: at the official UV resolution ([`OFFICIAL_RESOLUTION`]), in the official frame
    /// convention, every patch's points at its pixel ([`Basis::Pixel`]), the body's decimetres
    /// given to the network in metres ([`OFFICIAL_METERS_PER_UNIT`]).
    ///
    /// # Errors
    /// The errors of [`ScaleNet::load`] (naming the checkpoint or the latent file) and of
    /// [`UvRaster::new`].
    pub fn load_official(path: &Path, latent: &Path, layout: &UvLayout) -> Result<Self, NetsError> {
        let net = ScaleNet::load(path, Some(latent))?;
        let raster = UvRaster::new(layout, OFFICIAL_RESOLUTION)?;
        let mut model = Self::new(
            net,
            raster,
            FrameConvention::Official,
            OFFICIAL_METERS_PER_UNIT,
        )?;
        model.basis = Basis::Pixel;
        Ok(model)
    }

    /// The model of the command-line pair `--weights path [--latent latent]`: with `latent`, an
    /// official checkpoint ([`load_official`](Self::load_official)); without, a darts model file
    /// ([`load`](Self::load)).
    ///
    /// # Errors
    /// As [`load_official`](Self::load_official) or [`load`](Self::load).
    pub fn load_weights(
        path: &Path,
        latent: Option<&Path>,
        layout: &UvLayout,
    ) -> Result<Self, NetsError> {
        match latent {
            Some(latent) => Self::load_official(path, latent, layout),
            None => Self::load(path, layout),
        }
    }

    /// Saves the network with the raster's resolution, the convention, the units and `extra`.
    ///
    /// # Errors
    /// [`NetsError::File`] when `path` cannot be written.
    pub fn save(&self, path: &Path, extra: HashMap<String, String>) -> Result<(), NetsError> {
        crate::nets::shared::checkpoint::write_model_file(path, &self.to_bytes(extra)?)
    }

    /// The bytes of the file [`save`](Self::save) writes.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be serialized.
    pub fn to_bytes(&self, mut extra: HashMap<String, String>) -> Result<Vec<u8>, NetsError> {
        extra.insert(RESOLUTION_KEY.into(), self.raster.resolution().to_string());
        extra.insert(
            CONVENTION_KEY.into(),
            convention_name(self.convention).into(),
        );
        extra.insert(UNITS_KEY.into(), self.meters_per_unit.to_string());
        extra.insert(BASIS_KEY.into(), self.basis.name().into());
        self.net.to_bytes(extra)
    }

    /// The network's inputs for the body at `positions`: the positional map `[1, 3, R, R]`
    /// (metres), the valid pixels' flat indices `u32 [K]`, their `(u, v)` `[K, 2]`, the pixel
    /// points (body units) and their local frames (in metres, see [`ModelInputs::frames`]).
    ///
    /// # Errors
    /// The errors of [`UvRaster::posmap`] and [`pixel_frames`].
    pub fn inputs(&self, positions: &[Vec3]) -> Result<ModelInputs, NetsError> {
        let r = self.raster.resolution();
        let map = self.raster.posmap(positions)?;
        let s = self.meters_per_unit as f32;
        let mut planar = vec![0f32; 3 * r * r];
        for (i, p) in map.image.iter().enumerate() {
            for c in 0..3 {
                planar[c * r * r + i] = p[c] * s;
            }
        }
        let dev = Device::Cpu;
        let posmap = Tensor::from_vec(planar, (1, 3, r, r), &dev)?;
        let flat: Vec<u32> = self
            .raster
            .flat_indices()
            .iter()
            .map(|&f| f as u32)
            .collect();
        let k = flat.len();
        let pixels = Tensor::from_vec(flat, k, &dev)?;
        let uv: Vec<f32> = self.raster.uv_coords().into_iter().flatten().collect();
        let uv = Tensor::from_vec(uv, (k, 2), &dev)?;
        let to_m = self.frame_units();
        let frames = pixel_frames(&self.raster, positions, self.convention)?
            .into_iter()
            .map(|t| t * to_m)
            .collect();
        Ok(ModelInputs {
            posmap,
            pixels,
            uv,
            base: map.points,
            frames,
        })
    }

    /// Predicts the clothed body for the body at `positions` (the layout's vertex order, body
    /// units), `sampling` points per patch.
    ///
    /// # Errors
    /// The errors of [`ScaleModel::inputs`]; [`NetsError::Invalid`] for a zero grid or total.
    pub fn predict(&self, positions: &[Vec3], sampling: Sampling) -> Result<Prediction, NetsError> {
        let t0 = Instant::now();
        let x = self.inputs(positions)?;
        let t1 = Instant::now();
        let features = self.features(&x.posmap)?;
        let t2 = Instant::now();
        let (k, f) = (x.base.len(), features.dim(1)?);
        let r = self.raster.resolution();
        let per_pixel = features
            .reshape((f, r * r))?
            .index_select(&x.pixels, 1)?
            .t()?;
        let patch = Tensor::cat(&[&per_pixel, &x.uv], 1)?.contiguous()?;
        let total_points = match sampling {
            Sampling::Grid(g) => g.checked_mul(g).and_then(|n| n.checked_mul(k)),
            Sampling::Uniform(n) | Sampling::Adaptive(n) => Some(n),
        };
        if total_points.is_none_or(|n| n > Sampling::MAX_POINTS) {
            return Err(NetsError::Invalid(format!(
                "sampling {sampling} over {k} patches makes more than {} points",
                Sampling::MAX_POINTS
            )));
        }
        let counts: Vec<usize> = match sampling {
            Sampling::Grid(g) if g >= 1 => vec![g * g; k],
            Sampling::Uniform(total) | Sampling::Adaptive(total) if total >= 1 && k > 0 => {
                if let Sampling::Adaptive(_) = sampling {
                    let (first, _, _) = self.decode(positions, &patch, &x, &vec![16; k])?;
                    let areas = match self.basis {
                        Basis::Pixel => patch_areas(&first.points, 4)?,
                        // A grid cell across a seam of the layout joins distant places of the
                        // body: only cells within one chart are the patch's.
                        Basis::Surface => {
                            let charts: Vec<u32> = self
                                .located(16)
                                .iter()
                                .map(|&(f, _)| self.raster.chart(f))
                                .collect();
                            patch_areas_within_labels(&first.points, 4, &charts)?
                        }
                    };
                    adaptive_counts(&areas, total)?
                } else {
                    (0..k)
                        .map(|i| total / k + usize::from(i < total % k))
                        .collect()
                }
            }
            _ => {
                return Err(NetsError::Invalid(format!(
                    "sampling {sampling:?} gives no points"
                )))
            }
        };
        let (decoded, start, patch_of_point) = self.decode(positions, &patch, &x, &counts)?;
        let t3 = Instant::now();
        Ok(Prediction {
            points: decoded,
            start,
            patch_of_point,
            grid: match sampling {
                Sampling::Grid(g) => Some(g),
                _ => None,
            },
            times: PhaseTimes {
                posmap: (t1 - t0).as_secs_f64(),
                unet: (t2 - t1).as_secs_f64(),
                mlp: (t3 - t2).as_secs_f64(),
            },
        })
    }

    /// Decodes `counts[k]` points on patch `k` at [`patch_samples`]`(counts[k])` (the regular
    /// grid for a square count) and moves them to body space; also returns where each point
    /// starts ([`Prediction::start`]) and the patch of each point.
    fn decode(
        &self,
        positions: &[Vec3],
        patch: &Tensor,
        x: &ModelInputs,
        counts: &[usize],
    ) -> Result<(OrientedPoints, OrientedPoints, Vec<u32>), NetsError> {
        let n: usize = counts.iter().sum();
        let mut rows = Vec::with_capacity(n);
        let mut pq = Vec::with_capacity(n);
        let mut cache: HashMap<usize, Vec<[f32; 2]>> = HashMap::new();
        for (k, &c) in counts.iter().enumerate() {
            let samples = cache.entry(c).or_insert_with(|| patch_samples(c));
            for s in samples.iter() {
                rows.push(k as u32);
                pq.push(*s);
            }
        }
        let DecodedPoints {
            residuals: res,
            normals: nrm,
            colors: col,
        } = self.fast.forward(patch, &rows, &pq)?;
        let bases = self.point_bases(positions, &x.base, (&rows, &pq, counts))?;
        let unit = 1.0 / self.meters_per_unit;
        let mut out = OrientedPoints {
            points: Vec::with_capacity(n),
            normals: Vec::with_capacity(n),
            colors: Vec::with_capacity(n),
        };
        let mut start_normals = Vec::with_capacity(n);
        for (i, &k) in rows.iter().enumerate() {
            let t = bases
                .frames
                .as_ref()
                .map_or(&x.frames[k as usize], |f| &f[i]);
            let r = Vec3::new(
                f64::from(res[3 * i]),
                f64::from(res[3 * i + 1]),
                f64::from(res[3 * i + 2]),
            );
            let nv = Vec3::new(
                f64::from(nrm[3 * i]),
                f64::from(nrm[3 * i + 1]),
                f64::from(nrm[3 * i + 2]),
            );
            out.points.push(bases.points[i] + t * r * unit);
            start_normals.push(
                t.column(2)
                    .into_owned()
                    .try_normalize(0.0)
                    .unwrap_or_else(Vec3::zeros),
            );
            let normal = (t * nv).try_normalize(0.0).unwrap_or_else(Vec3::zeros);
            out.normals.push(normal);
            out.colors.push(match &col {
                Some(c) => [c[3 * i], c[3 * i + 1], c[3 * i + 2]],
                None => [
                    0.5 + 0.5 * normal.x as f32,
                    0.5 + 0.5 * normal.y as f32,
                    0.5 + 0.5 * normal.z as f32,
                ],
            });
        }
        // The basis points are the start's own: moved, not copied.
        let start = OrientedPoints {
            points: bases.points,
            normals: start_normals,
            colors: vec![[0.5; 3]; n],
        };
        Ok((out, start, rows))
    }
}

/// The body face and barycentric coordinates of each sample of every patch, shared by predictions.
type SurfacePlaces = Arc<Vec<(FaceId, [f64; 3])>>;

/// Where each decoded point starts and the frame its residual and normal are in.
struct PointBases {
    /// Body units.
    points: Vec<Vec3>,
    /// Per point (the surface basis), or `None`: the pixels' frames ([`ModelInputs::frames`]).
    frames: Option<Vec<nalgebra::Matrix3<f64>>>,
}

impl ScaleModel {
    /// The basis of each decoded point, `rows[i]` its patch and `pq[i]` its place, patch after
    /// patch with `counts[k]` points on patch `k` at [`patch_samples`]`(counts[k])`, for the body at
    /// `positions` whose pixel points are `base`. When at most two counts occur (grid and uniform
    /// sampling), the surface points of each count are located once per model.
    fn point_bases(
        &self,
        positions: &[Vec3],
        base: &[Vec3],
        (rows, pq, counts): (&[u32], &[[f32; 2]], &[usize]),
    ) -> Result<PointBases, NetsError> {
        if self.basis == Basis::Pixel {
            return Ok(PointBases {
                points: rows.iter().map(|&k| base[k as usize]).collect(),
                frames: None,
            });
        }
        let distinct: std::collections::BTreeSet<usize> = counts.iter().copied().collect();
        let places: Vec<(FaceId, [f64; 3])> = if distinct.len() <= 2 {
            let tables: HashMap<usize, SurfacePlaces> =
                distinct.into_iter().map(|c| (c, self.located(c))).collect();
            counts
                .iter()
                .enumerate()
                .flat_map(|(k, c)| tables[c][k * c..(k + 1) * c].iter().copied())
                .collect()
        } else {
            rows.iter()
                .zip(pq)
                .map(|(&k, &s)| self.raster.surface_point(k as usize, s))
                .collect()
        };
        let faces: Vec<FaceId> = places.iter().map(|&(f, _)| f).collect();
        let to_m = self.frame_units();
        let frames = face_frames(&self.raster, positions, &faces, self.convention)?
            .into_iter()
            .map(|t| t * to_m)
            .collect();
        Ok(PointBases {
            points: places
                .iter()
                .map(|&at| self.raster.interpolate(positions, at))
                .collect(),
            frames: Some(frames),
        })
    }

    /// The surface points of [`patch_samples`]`(count)` on every patch, patch after patch, located
    /// on first use and kept.
    fn located(&self, count: usize) -> SurfacePlaces {
        // A poisoned lock only means another thread panicked while locating: the map holds
        // complete entries only, so it is still sound to use.
        let mut cache = self.located.lock().unwrap_or_else(|e| e.into_inner());
        cache
            .entry(count)
            .or_insert_with(|| {
                let samples = patch_samples(count);
                Arc::new(
                    (0..self.raster.n_patches())
                        .flat_map(|k| samples.iter().map(move |&s| (k, s)))
                        .map(|(k, s)| self.raster.surface_point(k, s))
                        .collect(),
                )
            })
            .clone()
    }

    /// The factor that makes the convention's frames metres: the official frame's edges are
    /// lengths and scale with the units; the seed's unit frame does not.
    pub(crate) fn frame_units(&self) -> f64 {
        match self.convention {
            FrameConvention::Official => self.meters_per_unit,
            _ => 1.0,
        }
    }
}

/// The network's inputs for one body (see [`ScaleModel::inputs`]).
pub struct ModelInputs {
    /// `[1, 3, R, R]`, metres.
    pub posmap: Tensor,
    /// `u32 [K]`.
    pub pixels: Tensor,
    /// `[K, 2]`.
    pub uv: Tensor,
    /// The body point of each valid pixel (body units).
    pub base: Vec<Vec3>,
    /// The local frame of each valid pixel, in metres: `T r` is the residual `r` in metres.
    pub frames: Vec<nalgebra::Matrix3<f64>>,
}
