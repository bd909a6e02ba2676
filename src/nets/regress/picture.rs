//! Pictures of the regressor's lines: each image scaled up with the untranslated template's lines
//! (gray), the ground truth (green) and the prediction (red) projected through its camera
//! ([`lines_picture`]); what `darts regress eval --png` draws.

use image::RgbImage;

use crate::camera::Camera;
use crate::lines::FeatureLine;
use crate::render::{compose_panels, overlay_projected_lines};

/// Side of a panel, pixels.
pub const PANEL: u32 = 256;

/// Template lines (gray).
const TEMPLATE_COLOR: [u8; 3] = [150, 150, 150];
/// Ground-truth lines (green).
const TRUTH_COLOR: [u8; 3] = [40, 200, 60];
/// Predicted lines (red).
const PREDICTION_COLOR: [u8; 3] = [235, 40, 40];

/// One panel of [`lines_picture`].
#[derive(Clone, Debug)]
pub struct LinesPanel {
    /// Its title.
    pub title: String,
    /// The image.
    pub image: RgbImage,
    /// Its camera.
    pub camera: Camera,
    /// The untranslated template's lines.
    pub template: Vec<FeatureLine>,
    /// The ground-truth lines, if known.
    pub truth: Vec<FeatureLine>,
    /// The predicted lines.
    pub prediction: Vec<FeatureLine>,
}

/// `camera` with its image scaled `s` times (pixel centres kept at integer coordinates), or
/// `camera` itself if the scaled one would be invalid.
pub fn scaled_camera(camera: &Camera, s: f64) -> Camera {
    let k = camera.intrinsics();
    let mut big = *k;
    big.fx *= s;
    big.fy *= s;
    big.cx = s * k.cx + (s - 1.0) / 2.0;
    big.cy = s * k.cy + (s - 1.0) / 2.0;
    big.width = (f64::from(k.width) * s).round() as u32;
    big.height = (f64::from(k.height) * s).round() as u32;
    Camera::new(big, *camera.rotation(), camera.translation()).unwrap_or_else(|_| camera.clone())
}

/// The factor that scales `image` up to about [`PANEL`] pixels (at least 1).
pub fn panel_scale(image: &RgbImage) -> f64 {
    (f64::from(PANEL) / f64::from(image.width().max(image.height()).max(1))).max(1.0)
}

/// `panels` in a grid of `columns`: each image scaled up, its lines drawn on it.
pub fn lines_picture(panels: &[LinesPanel], columns: usize) -> RgbImage {
    let drawn: Vec<(String, RgbImage)> = panels
        .iter()
        .map(|p| {
            let s = panel_scale(&p.image);
            let camera = scaled_camera(&p.camera, s);
            let mut img = image::imageops::resize(
                &p.image,
                camera.width(),
                camera.height(),
                image::imageops::FilterType::Nearest,
            );
            for (lines, color, width) in [
                (&p.template, TEMPLATE_COLOR, 1.5),
                (&p.truth, TRUTH_COLOR, 2.0),
                (&p.prediction, PREDICTION_COLOR, 1.5),
            ] {
                let polylines: Vec<(&[crate::math::Vec3], bool)> = lines
                    .iter()
                    .map(|l| (l.points.as_slice(), l.closed))
                    .collect();
                img = overlay_projected_lines(&img, &camera, &polylines, color, width);
            }
            (p.title.clone(), img)
        })
        .collect();
    compose_panels(&drawn, columns.max(1), [255, 255, 255])
}
