//! Making a dataset: each sample's plan ([`plan_sample`]), its render ([`render_sample`]) and the
//! whole folder ([`generate`]).

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::garments::{Garments, PosedGarment};
use super::store::{is_dataset_folder, DATASET_FORMAT, MANIFEST_NAME};
use super::store::{sample_dir, Manifest, SampleRecord, CAMERA_FILE, IMAGE_FILES, LINES_FILE};
use super::views::View;
use super::RegressDataOptions;
use crate::camera::CameraFile;
use crate::fit::files::TargetLines;
use crate::io::atomic::{check_replaceable_dir, write_atomic_dir};
use crate::io::FileError;
use crate::mesh::TriMesh;
use crate::nets::shared::{DATASET_UNITS, SKIN_COLOR};
use crate::nets::NetsError;
use crate::render::{encode_gray_png, encode_png, render_gbuffer, GBuffer};
use crate::render::{GBufferMesh, GBufferScene};
use crate::rng::SplitMix64;

/// The world frame, as the manifest states it.
pub(super) const FRAME: &str = "body root frame: decimetres, Y up, the body facing +Z, its left \
    at +X; the root bone's global rotation and translation removed from every pose, positions \
    shifted so that the root bone's rest head is the origin";

/// What sample `k` is made of, before any geometry: the category index, warp and pose, and the
/// state of its generator for the view.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlannedSample {
    /// Index into the options' categories.
    pub category: usize,
    /// The warp.
    pub warp: usize,
    /// Index into the resolved poses.
    pub pose: usize,
    /// The generator state the view is drawn from.
    pub view_state: u64,
}

/// The plan of sample `k` of a dataset of `options` with `n_poses` resolved poses.
pub fn plan_sample(options: &RegressDataOptions, n_poses: usize, k: usize) -> PlannedSample {
    let mut rng = SplitMix64::new(
        SplitMix64::new(options.seed ^ (k as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)).next_u64(),
    );
    let category = k % options.categories.len().max(1);
    let warp = rng.below(options.warps as u64) as usize;
    let pose = rng.below(n_poses as u64) as usize;
    PlannedSample {
        category,
        warp,
        pose,
        view_state: rng.next_u64(),
    }
}

/// Draws the view of a planned sample and renders its garment (and `body`, when given).
///
/// # Errors
/// The errors of [`View::draw`].
pub fn render_sample(
    plan: &PlannedSample,
    garment: &PosedGarment,
    body: Option<&TriMesh>,
    options: &RegressDataOptions,
) -> crate::Result<(View, GBuffer)> {
    let mut rng = SplitMix64::new(plan.view_state);
    let view = View::draw(
        &mut rng,
        garment.mesh.positions.as_slice(),
        options.size,
        options.elevation_degrees,
        options.fill,
    )?;
    let mut meshes = vec![GBufferMesh {
        mesh: &garment.mesh,
        albedo: view.record.albedo,
        in_mask: true,
    }];
    if let Some(body) = body {
        meshes.push(GBufferMesh {
            mesh: body,
            albedo: SKIN_COLOR.map(|c| (255.0 * c).round() as u8),
            in_mask: false,
        });
    }
    let scene = GBufferScene {
        meshes,
        lights: view.record.lights.clone(),
        ambient: view.record.ambient,
        background: [0, 0, 0],
    };
    let images = render_gbuffer(&scene, &view.camera);
    Ok((view, images))
}

/// `value` as JSON, pretty (two-space indent) or compact, with a trailing newline.
fn json_bytes<T: serde::Serialize>(value: &T, pretty: bool) -> Result<Vec<u8>, NetsError> {
    let bytes = if pretty {
        serde_json::to_vec_pretty(value)
    } else {
        serde_json::to_vec(value)
    };
    let mut out = bytes.map_err(|e| NetsError::Invalid(e.to_string()))?;
    out.push(b'\n');
    Ok(out)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(bytes))
        .map_err(|e| FileError::io(path, e))
}

/// Writes sample `k`'s files into the dataset folder `dir`.
fn write_sample(
    dir: &Path,
    k: usize,
    view: &View,
    garment: &PosedGarment,
    images: &GBuffer,
) -> crate::Result<()> {
    let folder = dir.join(sample_dir(k));
    std::fs::create_dir_all(&folder).map_err(|e| FileError::io(&folder, e))?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e: std::io::Error| FileError::io(&path, e)
    };
    let [shaded, albedo, normals, mask] = IMAGE_FILES.map(|f| folder.join(f));
    write_file(&shaded, &encode_png(&images.shaded).map_err(io(&shaded))?)?;
    write_file(&albedo, &encode_png(&images.albedo).map_err(io(&albedo))?)?;
    write_file(
        &normals,
        &encode_png(&images.normals).map_err(io(&normals))?,
    )?;
    write_file(&mask, &encode_gray_png(&images.mask).map_err(io(&mask))?)?;
    let camera = CameraFile::from(view.camera.clone());
    write_file(&folder.join(CAMERA_FILE), &json_bytes(&camera, true)?)?;
    let lines = TargetLines {
        lines: garment.lines.clone(),
    };
    write_file(&folder.join(LINES_FILE), &json_bytes(&lines, false)?)?;
    Ok(())
}

/// Makes the dataset of `options` from the bundled data under `root` and writes it to the folder
/// `output` as a whole (see the [module docs](super)): the garments are warped and posed, then
/// the samples drawn, rendered and written in parallel (rayon). `progress`, when given, is called
/// with (samples done, samples) after each sample. Returns the manifest.
///
/// # Errors
/// [`NetsError::Invalid`] for an option out of range ([`RegressDataOptions::check`]); a
/// [`FileError`] when `output` exists and is neither empty nor a dataset, or a file cannot be
/// written (nothing is left behind then); the errors of [`Garments::build`] and posing.
pub fn generate(
    root: &Path,
    options: &RegressDataOptions,
    output: &Path,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> crate::Result<Manifest> {
    options.check()?;
    check_replaceable_dir(output, is_dataset_folder)?;
    let mut garments = Garments::build(root, options)?;
    let n_poses = garments.poses.len();
    if n_poses == 0 {
        return Err(NetsError::Invalid("the poses resolve to no pose".into()).into());
    }
    let plans: Vec<PlannedSample> = (0..options.count)
        .map(|k| plan_sample(options, n_poses, k))
        .collect();
    let needed: Vec<(usize, usize, usize)> =
        plans.iter().map(|p| (p.category, p.warp, p.pose)).collect();
    let (posed, bodies) = garments.pose(&needed, options.body)?;
    let categories = garments.categories();
    let lines = garments.line_names();
    let done = AtomicUsize::new(0);
    let mut manifest = Manifest {
        format: DATASET_FORMAT.to_string(),
        units: DATASET_UNITS.to_string(),
        frame: FRAME.to_string(),
        options: options.clone(),
        width: options.size,
        height: options.size,
        lines,
        warps: garments.records.clone(),
        poses: garments.poses.iter().map(|(n, _)| n.clone()).collect(),
        samples: Vec::new(),
    };
    let missing = |what: &str| NetsError::Invalid(format!("internal: no posed {what}"));
    let fill = |dir: &Path| -> crate::Result<()> {
        let records: Vec<SampleRecord> = plans
            .par_iter()
            .enumerate()
            .map(|(k, plan)| -> crate::Result<SampleRecord> {
                let garment = posed
                    .get(&(plan.category, plan.warp, plan.pose))
                    .ok_or_else(|| missing("garment"))?;
                let body = if options.body {
                    Some(bodies.get(&plan.pose).ok_or_else(|| missing("body"))?)
                } else {
                    None
                };
                let (view, images) = render_sample(plan, garment, body, options)?;
                write_sample(dir, k, &view, garment, &images)?;
                let warp = garments
                    .record(plan.category, plan.warp)
                    .ok_or_else(|| missing("warp"))?;
                if let Some(p) = progress {
                    p(done.fetch_add(1, Ordering::Relaxed) + 1, plans.len());
                }
                Ok(SampleRecord {
                    category: categories[plan.category],
                    warp: plan.warp,
                    pose: plan.pose,
                    split: warp.split,
                    view: view.record,
                })
            })
            .collect::<crate::Result<_>>()?;
        manifest.samples = records;
        write_file(&dir.join(MANIFEST_NAME), &json_bytes(&manifest, true)?)?;
        Ok(())
    };
    write_atomic_dir(output, is_dataset_folder, fill)?;
    Ok(manifest)
}
