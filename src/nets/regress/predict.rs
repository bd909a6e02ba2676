//! Predicting one image's garment category and feature lines ([`predict`]), the handles
//! `darts fit` and `darts reconstruct` deform the template to; reading the image it takes
//! ([`read_image`]).

use std::path::Path;

use candle_core::{DType, Tensor};
use image::RgbImage;

use super::error::RegressError;
use super::model::RegressNet;
use super::pool::CameraBatch;
use super::training_set::template_graph;
use super::training_set::{category_of, RegressTemplates};
use crate::camera::{Camera, Mask};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::nets::NetsError;
use crate::template::Category;

/// What [`predict`] and [`crate::nets::regress::reconstruct`] take from files: the network, the
/// templates, the image (with its alpha channel as a mask, if it has one) and its camera.
pub struct PredictInputs {
    /// The network.
    pub net: RegressNet,
    /// Every category's template lines.
    pub templates: RegressTemplates,
    /// The image, the network's size.
    pub image: RgbImage,
    /// The image's alpha channel as a mask, when it has one.
    pub alpha: Option<Mask>,
    /// The camera of the image.
    pub camera: Camera,
    /// The category asked for, if any (else the classifier's choice is used).
    pub category: Option<Category>,
}

impl PredictInputs {
    /// Reads the network `weights`, the `image` (which must be the network's size) and its
    /// `camera`, the templates of the data folder `root` (holding `data/templates`), and parses
    /// `category` when given.
    ///
    /// # Errors
    /// [`RegressError::Nets`] for an unknown category name or weights that cannot be read;
    /// [`RegressError::Camera`] for a camera file that cannot be read; the errors of
    /// [`read_image`] and [`RegressTemplates::load`].
    pub fn load(
        weights: &Path,
        image: &Path,
        camera: &Path,
        category: Option<&str>,
        root: &Path,
    ) -> crate::Result<Self> {
        let category = category.map(str::parse::<Category>).transpose()?;
        let camera = Camera::from_json_file(camera).map_err(RegressError::from)?;
        let net = RegressNet::load(weights)?;
        let (w, h) = (net.config.width as u32, net.config.height as u32);
        let (image, alpha) = read_image(image, (w, h))?;
        let templates = RegressTemplates::load(root)?;
        Ok(Self {
            net,
            templates,
            image,
            alpha,
            camera,
            category,
        })
    }
}

/// What [`predict`] finds in one image.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LinePrediction {
    /// The category whose template was moved: the classifier's choice, or the one asked for.
    pub category: Category,
    /// The classifier's choice.
    pub classified: Category,
    /// The classifier's probability of each category, in [`Category::ALL`]'s order.
    pub probabilities: Vec<f64>,
    /// The template's lines moved onto the image (the last crease regression block), in the
    /// dataset's world frame, named as the template's, template vertex ids kept.
    pub lines: Vec<FeatureLine>,
    /// The same lines after the image-guided STMs only.
    pub stm_lines: Vec<FeatureLine>,
}

/// Classifies `image` (`[3, height, width]`, f32 in `[0, 1]`) seen by `camera` and moves the
/// template lines of its category (or of `category` when given) onto it.
///
/// # Errors
/// [`RegressError::Image`] for an image of another size or channel count than the network's,
/// [`RegressError::Camera`] for a camera of another image size, [`RegressError::Config`] when the
/// network's classifier is not over the nine categories, and the errors of
/// [`RegressNet::forward`].
pub fn predict(
    net: &RegressNet,
    image: &Tensor,
    camera: &Camera,
    templates: &RegressTemplates,
    category: Option<Category>,
) -> Result<LinePrediction, RegressError> {
    if net.config.categories != Category::ALL.len() {
        return Err(RegressError::Config(format!(
            "the network classifies {} categories, not the {} garment categories",
            net.config.categories,
            Category::ALL.len()
        )));
    }
    let images = image.unsqueeze(0)?;
    let b = net.check_images(&images)?;
    let cams = CameraBatch::new(
        std::slice::from_ref(camera),
        b,
        (net.config.height, net.config.width),
    )?;
    let features = net.backbone.forward(&images, false)?;
    let deepest = features
        .last()
        .ok_or_else(|| RegressError::Config("the backbone has no stage".into()))?;
    let logits = net.classify(deepest)?;
    let probabilities = candle_nn::ops::softmax_last_dim(&logits.to_dtype(DType::F64)?)?
        .squeeze(0)?
        .to_vec1::<f64>()?;
    let best = probabilities
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .unwrap_or_default();
    let classified = category_of(best)?;
    let chosen = category.unwrap_or(classified);
    let template = templates.of(chosen);
    let graph = template_graph(template, 1, net.config.slots)?;
    let out = net.forward_features(features, &cams, &graph)?;
    let moved = |t: &Tensor| -> Result<Vec<FeatureLine>, RegressError> {
        let v = t
            .get(0)?
            .to_dtype(DType::F64)?
            .flatten_all()?
            .to_vec1::<f64>()?;
        let points: Vec<Vec3> = v
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        Ok(template
            .iter()
            .zip(&graph.spans)
            .map(|((_, line), span)| FeatureLine {
                points: points[span.range.clone()].to_vec(),
                ..line.clone()
            })
            .collect())
    };
    Ok(LinePrediction {
        category: chosen,
        classified,
        probabilities,
        lines: moved(out.prediction())?,
        stm_lines: moved(&out.stm)?,
    })
}

/// Reads the PNG `path` as the network's input: RGB as is; RGBA composited onto black (the
/// dataset's background), with its alpha (> 127: garment) returned as the garment's mask when it
/// cuts anything out. `expected` is the network's `(width, height)`.
///
/// # Errors
/// [`NetsError::DatasetFile`] naming the file when it cannot be read, is not an 8-bit RGB or RGBA
/// PNG, or has another size than `expected`.
pub fn read_image(
    path: &Path,
    expected: (u32, u32),
) -> Result<(RgbImage, Option<Mask>), NetsError> {
    let bad = |item: &str, why: String| NetsError::DatasetFile {
        path: path.to_path_buf(),
        item: item.into(),
        why,
    };
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(expected.0.max(1) * 16);
    limits.max_image_height = Some(expected.1.max(1) * 16);
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| bad("image", e.to_string()))?
        .with_guessed_format()
        .map_err(|e| bad("image", e.to_string()))?;
    reader.limits(limits);
    // The header's size, before the pixels are decoded.
    let header = image::ImageReader::open(path)
        .and_then(image::ImageReader::with_guessed_format)
        .map_err(|e| bad("image", e.to_string()))?
        .into_dimensions()
        .map_err(|e| bad("image", e.to_string()))?;
    if header != expected {
        return Err(bad(
            "image size",
            format!(
                "{} x {}, the network takes {} x {}",
                header.0, header.1, expected.0, expected.1
            ),
        ));
    }
    let img = reader.decode().map_err(|e| bad("image", e.to_string()))?;
    if (img.width(), img.height()) != expected {
        return Err(bad(
            "image size",
            format!(
                "{} x {}, the network takes {} x {}",
                img.width(),
                img.height(),
                expected.0,
                expected.1
            ),
        ));
    }
    match img {
        image::DynamicImage::ImageRgb8(rgb) => Ok((rgb, None)),
        image::DynamicImage::ImageRgba8(rgba) => {
            let (w, h) = rgba.dimensions();
            let mut rgb = RgbImage::new(w, h);
            let mut alpha = Vec::with_capacity(w as usize * h as usize);
            for (x, y, p) in rgba.enumerate_pixels() {
                let a = u16::from(p.0[3]);
                let c = |v: u8| ((u16::from(v) * a + 127) / 255) as u8;
                rgb.put_pixel(x, y, image::Rgb([c(p.0[0]), c(p.0[1]), c(p.0[2])]));
                alpha.push(p.0[3] > 127);
            }
            let mask = if alpha.iter().all(|&a| a) {
                None
            } else {
                Some(Mask::new(w, h, alpha).map_err(|e| bad("alpha", e.to_string()))?)
            };
            Ok((rgb, mask))
        }
        other => Err(bad(
            "image channels",
            format!("{:?}, expected 8-bit RGB or RGBA", other.color()),
        )),
    }
}
