//! A picture of a predicted point set: normal-shaded splats seen from the front and from the side,
//! optionally over the posed body drawn faint.
//!
//! Splats are drawn back to front (painter's order, one [`Scene`] point set per splat), each
//! colored by its normal against a light from the camera (two-sided: a normal facing away is
//! flipped and darkened, as [`crate::render`] shades back faces).

use image::RgbImage;

use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::nets::scale::OrientedPoints;
use crate::render::{compose_panels, Projection, Scene, View};

/// The base color of splats (sRGB).
pub const SPLAT_COLOR: [u8; 3] = [200, 205, 215];
/// The color of the faint body (sRGB).
pub const FAINT_BODY_COLOR: [u8; 3] = [246, 244, 241];

/// Front and side pictures of `points` (each `size` pixels square, titled), splats `splat_px`
/// pixels across, over `body` drawn faint when given. Never fails: non-finite points are skipped.
pub fn points_picture(
    points: &OrientedPoints,
    body: Option<&TriMesh>,
    size: u32,
    splat_px: f64,
) -> RgbImage {
    let panels: Vec<(String, RgbImage)> = [("front", View::front()), ("side", View::side())]
        .into_iter()
        .map(|(title, view)| {
            (
                title.to_string(),
                splat_view(points, body, view.with_size(size, size), splat_px),
            )
        })
        .collect();
    compose_panels(&panels, 2, [255; 3])
}

/// One view of the splats (see the module docs).
fn splat_view(
    points: &OrientedPoints,
    body: Option<&TriMesh>,
    view: View,
    splat_px: f64,
) -> RgbImage {
    let finite = |p: &Vec3| p.iter().all(|x| x.is_finite());
    let mut bounds = Scene::new();
    bounds.add_points(&points.points, SPLAT_COLOR, splat_px);
    if let Some(b) = body {
        bounds.add_mesh(b, FAINT_BODY_COLOR);
    }
    let projection = Projection::fit(&view, &[&bounds]);
    let basis = *projection.basis();
    let light = (basis.toward_camera + 0.5 * basis.up - 0.3 * basis.right).normalize();
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| finite(&points.points[i]))
        .collect();
    order.sort_by(|&a, &b| {
        projection
            .depth(&points.points[a])
            .total_cmp(&projection.depth(&points.points[b]))
    });
    let mut scene = Scene::new();
    if let Some(b) = body {
        scene.add_mesh(b, FAINT_BODY_COLOR);
    }
    for i in order {
        let mut n = points.normals.get(i).copied().unwrap_or_else(Vec3::zeros);
        let mut factor = 1.0;
        if n.dot(&basis.toward_camera) < 0.0 {
            n = -n;
            factor = 0.8;
        }
        let intensity = if n.iter().all(|x| x.is_finite()) {
            factor * (0.3 + 0.7 * n.dot(&light).max(0.0))
        } else {
            0.3
        };
        let color = SPLAT_COLOR.map(|c| (f64::from(c) * intensity).round().clamp(0.0, 255.0) as u8);
        scene.add_points(&points.points[i..=i], color, splat_px);
    }
    scene.render_projected(&projection)
}
