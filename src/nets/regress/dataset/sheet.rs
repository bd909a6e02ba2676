//! A contact sheet of a few samples ([`contact_sheet`]).

use image::RgbImage;

use super::store::RegressDataset;
use crate::math::Vec3;
use crate::names::Named;
use crate::nets::NetsError;
use crate::render::{compose_panels, overlay_projected_lines};

/// The colour of the projected lines on the shaded image.
const LINE_COLOR: [u8; 3] = [255, 40, 40];
/// Background of the sheet.
const SHEET_BACKGROUND: [u8; 3] = [255, 255, 255];

/// A sheet of the samples `indices` of `data`, one row each: the shaded image with the
/// ground-truth lines projected through the sample's camera (red, 1.5 px), the albedo, the normal
/// map and the mask, titled with the sample's index, category, pose and split.
///
/// # Errors
/// The errors of [`RegressDataset::sample`].
pub fn contact_sheet(data: &RegressDataset, indices: &[usize]) -> Result<RgbImage, NetsError> {
    let mut panels = Vec::with_capacity(4 * indices.len());
    for &k in indices {
        let s = data.sample(k)?;
        let lines: Vec<(&[Vec3], bool)> = s
            .lines
            .iter()
            .map(|l| (l.points.as_slice(), l.closed))
            .collect();
        let shaded = overlay_projected_lines(&s.images.shaded, &s.camera, &lines, LINE_COLOR, 1.5);
        let mask = image::DynamicImage::ImageLuma8(s.images.mask).to_rgb8();
        let pose = data
            .manifest
            .poses
            .get(s.record.pose)
            .map_or("", String::as_str);
        let split = s.record.split.name();
        panels.push((format!("{k} {}", s.record.category.name()), shaded));
        panels.push((format!("{pose} {split}"), s.images.albedo));
        panels.push(("normals".to_string(), s.images.normals));
        panels.push(("mask".to_string(), mask));
    }
    Ok(compose_panels(&panels, 4, SHEET_BACKGROUND))
}
