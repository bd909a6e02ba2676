//! `darts reconstruct`: one garment image and its camera to a fitted template (DARTs paper,
//! Fig. 1): classify the garment, load that template, regress its feature lines ([`predict`]),
//! then fit the template to them over the body prior, matched to the image's silhouette
//! ([`crate::fit::fit`]).
//!
//! **Frames.** The image's camera is in the dataset's world frame ([`super::dataset`]: the body's
//! root at the origin); the fit and every output are in the template library's frame (the
//! bundled body's, ready for `darts animate`): the predicted lines are shifted by
//! [`RegressTemplates::origin`] and the camera moved with them ([`camera_in_library_frame`]).

use std::path::Path;
use std::time::Instant;

use image::RgbImage;

use super::model::RegressNet;
use super::picture::{panel_scale, scaled_camera};
use super::predict::{predict, LinePrediction};
use super::training_set::{image_tensor, RegressTemplates};
use crate::camera::{Camera, Mask};
use crate::fit::{fit, Fit, FitInputs, FitOptions, SilhouetteTerm};
use crate::io::atomic::Transaction;
use crate::io::bundled::{BODY_PATH, LIBRARY_PATH};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::render::{compose_panels, encode_png};
use crate::render::{render_gbuffer, GBufferMesh, GBufferScene, PointLight};
use crate::template::{stage_json, Category, Template};

/// The fit's iteration cap in [`reconstruct`] (the plain fit's is 600). With the silhouette and
/// hard handles on predicted lines the fit rarely meets its stopping rule; on 27 held-out images
/// (`darts regress eval-reconstruct`) stopping at 200 iterations gave a garment nearer the truth
/// than 600 (9.8 mm against 10.9 mm mean surface chamfer) in a third of the time.
pub const RECONSTRUCT_ITERATIONS: usize = 200;

/// The fit options of [`reconstruct`]: the defaults with [`RECONSTRUCT_ITERATIONS`].
pub fn reconstruct_options() -> FitOptions {
    FitOptions {
        max_iterations: RECONSTRUCT_ITERATIONS,
        ..FitOptions::default()
    }
}

/// What [`reconstruct`] takes besides the network.
#[derive(Clone, Copy, Debug)]
pub struct ReconstructInputs<'a> {
    /// The image (RGB, the network's size; the background black as in the dataset).
    pub image: &'a RgbImage,
    /// The garment's mask (the image's size), if known: the fit then matches the garment's
    /// projected outline to it.
    pub mask: Option<&'a Mask>,
    /// The image's camera (dataset frame).
    pub camera: &'a Camera,
    /// The category to use instead of the classifier's choice.
    pub category: Option<Category>,
    /// The file the network was read from, named when its output is unusable.
    pub weights: &'a Path,
    /// The file the camera was read from, named when the camera cannot see the fit
    /// ([`crate::fit::check_camera_placement`]).
    pub camera_file: &'a Path,
}

/// What [`reconstruct`] makes.
pub struct Reconstruction {
    /// The regressor's output (dataset frame).
    pub prediction: LinePrediction,
    /// The predicted lines in the library frame (the fit's targets).
    pub lines: Vec<FeatureLine>,
    /// The camera in the library frame.
    pub camera: Camera,
    /// The fit (library frame).
    pub fit: Fit,
    /// The image, the fitted garment rendered from the camera with the predicted lines, and the
    /// two overlaid.
    pub picture: RgbImage,
    /// Seconds spent predicting and fitting.
    pub seconds: [f64; 2],
}

/// The report `report.json` of [`stage_reconstruction`] holds.
#[derive(serde::Serialize)]
struct ReconstructReport<'a> {
    category: Category,
    classified: Category,
    probabilities: Vec<(Category, f64)>,
    silhouette: bool,
    predict_seconds: f64,
    fit_seconds: f64,
    fit: &'a crate::fit::FitReport,
}

/// [`crate::nets::check_finite_output`] of the points of the lines the network read from
/// `weights` predicted, before they are fitted or written.
///
/// # Errors
/// [`NetsError::BadFile`](crate::nets::NetsError::BadFile) naming `weights` for a point that is
/// not finite.
pub fn check_finite_lines(
    weights: &Path,
    lines: &[FeatureLine],
) -> Result<(), crate::nets::NetsError> {
    crate::nets::check_finite_output(
        weights,
        "predicted line points",
        lines
            .iter()
            .flat_map(|l| l.points.iter().flat_map(|q| [q.x, q.y, q.z])),
    )
}

/// `camera` (dataset frame) as a camera of the library frame, where points are `origin` further.
///
/// # Errors
/// [`crate::camera::CameraError`] for a non-finite translation.
pub fn camera_in_library_frame(
    camera: &Camera,
    origin: Vec3,
) -> Result<Camera, crate::camera::CameraError> {
    let r = *camera.rotation();
    Camera::new(*camera.intrinsics(), r, camera.translation() - r * origin)
}

/// `lines` (dataset frame) in the library frame: every point `origin` further.
pub fn lines_in_library_frame(lines: &[FeatureLine], origin: Vec3) -> Vec<FeatureLine> {
    lines
        .iter()
        .map(|l| FeatureLine {
            points: l.points.iter().map(|p| p + origin).collect(),
            ..l.clone()
        })
        .collect()
}

/// Predicts the lines of `inputs.image` with `net`, then fits their category's template of the
/// library under `root` to them over the bundled body ([`BODY_PATH`]) with `options`, the
/// silhouette term on when a mask is given.
///
/// # Errors
/// The errors of [`predict`] (image or camera of another size than the network's), of
/// [`check_finite_lines`] (lines that are not finite, naming `inputs.weights`), of
/// [`crate::fit::check_camera_placement`] (a camera inside the body or facing away, naming
/// `inputs.camera_file`), of loading
/// the template and the body, of [`crate::fit::fit`] and [`SilhouetteTerm::new`] (a mask of
/// another size, or without garment or background).
pub fn reconstruct(
    net: &RegressNet,
    templates: &RegressTemplates,
    root: &Path,
    inputs: &ReconstructInputs<'_>,
    options: &FitOptions,
    progress: Option<&(dyn Fn(usize, f64) + Sync)>,
) -> crate::Result<Reconstruction> {
    let start = Instant::now();
    let prediction = predict(
        net,
        &image_tensor(inputs.image)?,
        inputs.camera,
        templates,
        inputs.category,
    )?;
    let predict_seconds = start.elapsed().as_secs_f64();
    check_finite_lines(inputs.weights, &prediction.lines)?;
    let origin = templates.origin;
    let lines = lines_in_library_frame(&prediction.lines, origin);
    let camera = camera_in_library_frame(inputs.camera, origin)?;
    let silhouette = inputs
        .mask
        .map(|m| SilhouetteTerm::new(m, camera.clone(), options.silhouette_weight))
        .transpose()?;
    let template = Template::load(&root.join(LIBRARY_PATH), prediction.category)?;
    let body = crate::io::read_trimesh(&root.join(BODY_PATH))?;
    let query = SurfaceQuery::new(&body)?;
    crate::fit::check_camera_placement(inputs.camera_file, &camera, Some(&query), &template.mesh)?;
    let start = Instant::now();
    let fitted = fit(
        &template,
        FitInputs {
            targets: &lines,
            prior: Some(&query),
            scan: None,
            silhouette,
            progress,
            interrupt: None,
            initial: None,
        },
        options,
    )?;
    let fit_seconds = start.elapsed().as_secs_f64();
    let picture = reconstruction_picture(inputs.image, &fitted.template.mesh, &camera, &lines);
    Ok(Reconstruction {
        prediction,
        lines,
        camera,
        fit: fitted,
        picture,
        seconds: [predict_seconds, fit_seconds],
    })
}

/// The fixed names [`stage_reconstruction`] writes (besides the template's
/// `<category>.obj/.json`).
pub const RECONSTRUCT_OUTPUTS: &[&str] = &[
    "lines.json",
    "camera.json",
    "report.json",
    "reconstruct.png",
];

/// Stages the outputs of `r` into `dir`: the fitted template (`<category>.obj/.json`), the
/// predicted lines (`lines.json`, library frame, the form `darts fit --lines` reads), the camera
/// in the library frame (`camera.json`), `report.json` (category, probabilities, timings, the
/// fit's report) and `reconstruct.png`.
///
/// # Errors
/// The errors of staging the files.
pub fn stage_reconstruction(
    tx: &mut Transaction,
    dir: &Path,
    r: &Reconstruction,
    silhouette: bool,
) -> crate::Result<()> {
    r.fit.template.stage(tx, dir)?;
    crate::fit::files::stage_target_lines(tx, &dir.join("lines.json"), &r.lines)?;
    stage_json(tx, &dir.join("camera.json"), &r.camera)?;
    let report = ReconstructReport {
        category: r.prediction.category,
        classified: r.prediction.classified,
        probabilities: Category::ALL
            .iter()
            .copied()
            .zip(r.prediction.probabilities.iter().copied())
            .collect(),
        silhouette,
        predict_seconds: r.seconds[0],
        fit_seconds: r.seconds[1],
        fit: &r.fit.report,
    };
    stage_json(tx, &dir.join("report.json"), &report)?;
    let path = dir.join("reconstruct.png");
    let png = encode_png(&r.picture).map_err(|e| crate::io::FileError::io(&path, e))?;
    tx.write_bytes(&path, &png)?;
    Ok(())
}

/// Three panels: the input image (scaled up), the fitted garment rendered from the camera with
/// the target lines drawn on it, and the render blended over the image.
fn reconstruction_picture(
    image: &RgbImage,
    garment: &TriMesh,
    camera: &Camera,
    lines: &[FeatureLine],
) -> RgbImage {
    let big = scaled_camera(camera, panel_scale(image));
    let (w, h) = (big.width(), big.height());
    let input = image::imageops::resize(image, w, h, image::imageops::FilterType::Nearest);
    let c = big.center();
    let scene = GBufferScene {
        meshes: vec![GBufferMesh {
            mesh: garment,
            albedo: [120, 170, 230],
            in_mask: true,
        }],
        lights: vec![PointLight {
            position: [c.x, c.y + 5.0, c.z],
            intensity: 0.8,
        }],
        ambient: 0.3,
        background: [0, 0, 0],
    };
    let render = render_gbuffer(&scene, &big);
    let mut fitted = render.shaded.clone();
    for line in lines {
        for p in &line.points {
            if let Some((u, v)) = big.project(*p) {
                let (i, j) = (u.round() as i64, v.round() as i64);
                for (di, dj) in [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)] {
                    let (x, y) = (i + di, j + dj);
                    if (0..i64::from(w)).contains(&x) && (0..i64::from(h)).contains(&y) {
                        fitted.put_pixel(x as u32, y as u32, image::Rgb([230, 40, 40]));
                    }
                }
            }
        }
    }
    let mut overlay = input.clone();
    for ((o, r), m) in overlay
        .pixels_mut()
        .zip(render.shaded.pixels())
        .zip(render.mask.pixels())
    {
        if m.0[0] > 0 {
            for k in 0..3 {
                o.0[k] = ((u16::from(o.0[k]) + u16::from(r.0[k])) / 2) as u8;
            }
        }
    }
    compose_panels(
        &[
            ("image".to_string(), input),
            ("fit + lines".to_string(), fitted),
            ("overlay".to_string(), overlay),
        ],
        3,
        [255, 255, 255],
    )
}
