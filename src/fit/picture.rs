//! Pictures of fits: a fit over its prior with the target lines, the demo's overview and the
//! evaluation's ground truth against the fits.

use image::RgbImage;

use super::eval::EvalCase;
use crate::lines::FeatureLine;
use crate::mesh::TriMesh;
use crate::render::{compose_panels, render_panels, Framing, Scene, View};
use crate::template::Template;

/// Colour of the body or prior.
const BODY: [u8; 3] = [225, 222, 218];
/// Colour of a garment.
const GARMENT: [u8; 3] = [90, 140, 210];
/// Colour of the ground truth of an evaluation.
const TRUTH: [u8; 3] = [230, 150, 80];
/// Colour of target lines.
const TARGET: [u8; 3] = [220, 30, 30];

/// Colour of scan points.
const SCAN: [u8; 3] = [40, 150, 70];
/// At most this many scan points are drawn (evenly strided).
const MAX_SCAN_POINTS: usize = 20_000;

/// Template (left), fit from the front and from the side, over the prior, with target lines in red,
/// the fitted lines in black and, on the fitted panels, the scan's points in green (`fit.png` of
/// `darts fit`).
pub fn fit_picture(
    before: &Template,
    after: &Template,
    prior: Option<&TriMesh>,
    scan: Option<&TriMesh>,
    targets: &[FeatureLine],
) -> RgbImage {
    let scan_points: Vec<_> = scan.map_or_else(Vec::new, |m| {
        let stride = m.n_vertices().div_ceil(MAX_SCAN_POINTS).max(1);
        m.positions
            .as_slice()
            .iter()
            .step_by(stride)
            .copied()
            .collect()
    });
    let scene = |t: &Template| {
        let mut s = Scene::new();
        if let Some(p) = prior {
            s.add_mesh(p, BODY);
        }
        s.add_mesh(&t.mesh, GARMENT);
        if !std::ptr::eq(t, before) && !scan_points.is_empty() {
            s.add_points(&scan_points, SCAN, 1.5);
        }
        for l in &t.lines {
            s.add_polyline(&l.points, true, [0, 0, 0], 2.5);
        }
        for l in targets {
            s.add_polyline(&l.points, l.closed, TARGET, 2.0);
        }
        s
    };
    let view = View::front().with_size(360, 720);
    let front = render_panels(
        &[
            ("template".into(), scene(before)),
            ("fitted".into(), scene(after)),
        ],
        &view,
        2,
        Framing::Shared,
    );
    let side = scene(after).render(&View::side().with_size(360, 720));
    compose_panels(
        &[(String::new(), front), ("fitted, side".into(), side)],
        2,
        [255; 3],
    )
}

/// Fitted garments on the body, front view, one panel per `(title, garment, targets)` with the
/// targets in red, three per row (`fits.png` of `darts demo`).
pub fn fits_picture(body: &TriMesh, fits: &[(&str, &TriMesh, &[FeatureLine])]) -> RgbImage {
    let panels: Vec<(String, Scene)> = fits
        .iter()
        .map(|&(title, garment, targets)| {
            let mut scene = Scene::new();
            scene.add_mesh(body, BODY);
            scene.add_mesh(garment, GARMENT);
            for l in targets {
                scene.add_polyline(&l.points, true, TARGET, 2.0);
            }
            (title.to_string(), scene)
        })
        .collect();
    render_panels(
        &panels,
        &View::front().with_size(360, 720),
        3,
        Framing::Shared,
    )
}

/// The ground truth (orange) and the fit (blue) on the body, per category and mode (`body`, then
/// `scan`), six panels per row (`eval.png` of `darts eval-fit`).
pub fn eval_picture(body: &TriMesh, cases: &[EvalCase]) -> RgbImage {
    let mut panels = Vec::with_capacity(2 * cases.len());
    for case in cases {
        for (mode, fitted) in [("body", &case.body_fit), ("scan", &case.scan_fit)] {
            let mut scene = Scene::new();
            scene.add_mesh(body, BODY);
            scene.add_mesh(&case.truth, TRUTH);
            scene.add_mesh(fitted, GARMENT);
            panels.push((format!("{}/{mode}", case.row.category), scene));
        }
    }
    render_panels(
        &panels,
        &View::front().with_size(300, 560),
        6,
        Framing::Shared,
    )
}
