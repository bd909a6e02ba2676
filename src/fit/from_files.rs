//! A fit from files to files (`darts fit`): a template of a library, target lines, a prior, a scan
//! and a silhouette read from their files; the fitted template, `report.json` and `fit.png`
//! written into an output folder.

use std::path::PathBuf;

use super::files::{
    check_prior_frame, check_targets, read_target_lines, MAX_PRIOR_GAP, MAX_SCAN_GAP,
};
use super::picture::fit_picture;
use super::{fit, Fit, FitError, FitInputs, FitOptions, SilhouetteTerm};
use crate::camera::{Camera, CameraError};
use crate::io::atomic::Transaction;
use crate::io::FileError;
use crate::lines::FeatureLine;
use crate::mesh::geometry::bounding_box;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::render::encode_png;
use crate::template::{stage_json, Category, Template};

/// The files of [`fit_files`].
#[derive(Clone, Debug)]
pub struct FitFiles {
    /// The garment category (its template is `<library>/<category>.obj/.json`).
    pub category: Category,
    /// The template library folder.
    pub library: PathBuf,
    /// Target lines ([`super::files::read_target_lines`]).
    pub lines: PathBuf,
    /// Shape prior (body or registered scan), OBJ/OFF/PLY.
    pub prior: Option<PathBuf>,
    /// A registered scan to fit onto; the prior then only keeps the garment out.
    pub scan: Option<PathBuf>,
    /// Silhouette mask (PNG); needs `camera`.
    pub mask: Option<PathBuf>,
    /// Camera of the mask (JSON).
    pub camera: Option<PathBuf>,
    /// Output folder: `<category>.obj/.json` (the fitted template), `report.json`, `fit.png`.
    pub output: PathBuf,
}

impl FitFiles {
    /// A template of `library` fitted to `lines` over `prior`, written into `output`; no scan, no
    /// silhouette.
    pub fn new(
        category: Category,
        library: PathBuf,
        lines: PathBuf,
        prior: PathBuf,
        output: PathBuf,
    ) -> Self {
        Self {
            category,
            library,
            lines,
            prior: Some(prior),
            scan: None,
            mask: None,
            camera: None,
            output,
        }
    }
}

/// Checks that the camera read from `path` can see the fit: its centre is outside the `prior`
/// body (winding number below 1/2) and the `template`'s bounding-box centre is in front of it.
/// A camera inside the body or facing away made the silhouette term pull the garment apart ("fit
/// diverged") instead of naming the camera.
///
/// # Errors
/// [`FitError::Camera`] with [`CameraError::InFile`] naming `path` around
/// [`CameraError::Placement`] (field `world_to_camera`, the positions); [`FitError::Query`] for
/// a camera centre that is not finite.
pub fn check_camera_placement(
    path: &std::path::Path,
    camera: &Camera,
    prior: Option<&SurfaceQuery>,
    template: &TriMesh,
) -> Result<(), FitError> {
    let placement = |why: String| {
        FitError::Camera(CameraError::InFile {
            path: path.to_path_buf(),
            source: Box::new(CameraError::Placement {
                field: "world_to_camera",
                why,
            }),
        })
    };
    let c = camera.center();
    if let Some(q) = prior {
        let w = q.winding_number(c)?;
        if w > 0.5 {
            return Err(placement(format!(
                "the camera centre ({:.3}, {:.3}, {:.3}) is inside the prior body (winding number {w:.2})",
                c.x, c.y, c.z
            )));
        }
    }
    let b = bounding_box(template);
    let m = (b.min + b.max) / 2.0;
    let depth = camera.to_camera(m).z;
    if depth <= 0.0 {
        return Err(placement(format!(
            "the template's centre ({:.3}, {:.3}, {:.3}) is behind the camera (depth {depth:.3}); the camera at ({:.3}, {:.3}, {:.3}) faces away",
            m.x, m.y, m.z, c.x, c.y, c.z
        )));
    }
    Ok(())
}

/// The names of the files [`fit_files`] writes into its output folder for `category`:
/// `<category>.obj`, `<category>.json`, `report.json`, `fit.png`.
pub fn fit_output_names(category: crate::template::Category) -> [String; 4] {
    let stem = category.name();
    [
        format!("{stem}.obj"),
        format!("{stem}.json"),
        "report.json".to_string(),
        "fit.png".to_string(),
    ]
}

/// Reads the inputs named by `files`, fits (the silhouette term with
/// `options.silhouette_weight`), writes the outputs (all of them or none) and returns the fit.
/// `progress` is passed to the fit ([`FitInputs::progress`]).
///
/// # Errors
/// A [`crate::io::FileError`] when a file cannot be read or written, a
/// [`super::FitError`] when the silhouette files or the fit are invalid, a
/// [`crate::template::TemplateError`] when the template cannot be loaded or saved. No output
/// then appears.
pub fn fit_files(
    files: &FitFiles,
    options: &FitOptions,
    progress: Option<&(dyn Fn(usize, f64) + Sync)>,
) -> crate::Result<Fit> {
    let targets = read_target_lines(&files.lines)?;
    let mut tx = Transaction::new();
    let result = fit_targets_into(&mut tx, files, &targets, options, progress)?;
    tx.commit()?;
    Ok(result)
}

/// As [`fit_files`] with the target lines given (`files.lines` names them in errors), the
/// outputs staged in `tx` (committed by the caller with its other outputs).
///
/// # Errors
/// As [`fit_files`].
pub fn fit_targets_into(
    tx: &mut Transaction,
    files: &FitFiles,
    targets: &[FeatureLine],
    options: &FitOptions,
    progress: Option<&(dyn Fn(usize, f64) + Sync)>,
) -> crate::Result<Fit> {
    let silhouette = SilhouetteTerm::from_files(
        files.mask.as_deref(),
        files.camera.as_deref(),
        options.silhouette_weight,
    )?;
    let template = Template::load(&files.library, files.category)?;
    // The checks of `fit`, their errors naming the file.
    check_targets(targets, &template).map_err(|e| e.in_file(&files.lines))?;
    let prior_mesh = files
        .prior
        .as_deref()
        .map(crate::io::read_trimesh)
        .transpose()?;
    let query = prior_mesh.as_ref().map(SurfaceQuery::new).transpose()?;
    for ((path, mesh), q) in files.prior.iter().zip(&prior_mesh).zip(&query) {
        check_prior_frame(path, q, &bounding_box(mesh), &template.mesh, MAX_PRIOR_GAP)?;
    }
    if let (Some(s), Some(path)) = (&silhouette, &files.camera) {
        check_camera_placement(path, &s.camera, query.as_ref(), &template.mesh)?;
    }
    let scan_mesh = files
        .scan
        .as_deref()
        .map(crate::io::read_trimesh)
        .transpose()?;
    let scan_query = scan_mesh.as_ref().map(SurfaceQuery::new).transpose()?;
    for ((path, mesh), q) in files.scan.iter().zip(&scan_mesh).zip(&scan_query) {
        check_prior_frame(path, q, &bounding_box(mesh), &template.mesh, MAX_SCAN_GAP)?;
    }
    let result = fit(
        &template,
        FitInputs {
            targets,
            prior: query.as_ref(),
            scan: scan_query.as_ref(),
            silhouette,
            progress,
            interrupt: None,
            initial: None,
        },
        options,
    )
    .map_err(|e| e.in_file(&files.lines))?;
    let out = &files.output;
    result.template.stage(tx, out)?;
    stage_json(tx, &out.join("report.json"), &result.report)?;
    let png = out.join("fit.png");
    let picture = fit_picture(
        &template,
        &result.template,
        prior_mesh.as_ref(),
        scan_mesh.as_ref(),
        targets,
    );
    tx.write_bytes(
        &png,
        &encode_png(&picture).map_err(|e| FileError::io(&png, e))?,
    )?;
    Ok(result)
}
