//! The library picture: every template over a faint body, its feature lines in black and its seams
//! in red (like Fig. 4 of the DARTs paper).

use super::Template;
use crate::mesh::TriMesh;
use crate::render::{render_panels, Framing, Scene, View};

/// Template surface colour.
const GARMENT: [u8; 3] = [90, 140, 210];
/// Body colour.
const BODY: [u8; 3] = [225, 222, 218];

/// Renders the templates in a grid of `columns` (front view, one shared projection so sizes
/// compare), each titled with its category, over `body` when given. Cell size `cell` pixels
/// (width; height is twice that).
pub fn render_library(
    templates: &[Template],
    body: Option<&TriMesh>,
    columns: usize,
    cell: u32,
) -> image::RgbImage {
    let panels: Vec<(String, Scene)> = templates
        .iter()
        .map(|t| {
            let mut scene = Scene::new();
            if let Some(b) = body {
                scene.add_mesh(b, BODY);
            }
            scene.add_mesh(&t.mesh, GARMENT);
            for seam in &t.seams {
                let pts: Vec<_> = seam.vertices.iter().map(|&v| t.mesh.position(v)).collect();
                scene.add_polyline(&pts, seam.closed, [200, 40, 40], 1.5);
            }
            for line in &t.lines {
                scene.add_polyline(&line.points, line.closed, [0, 0, 0], 3.0);
            }
            (t.category.name().to_string(), scene)
        })
        .collect();
    let view = View::front().with_size(cell, 2 * cell);
    render_panels(&panels, &view, columns, Framing::Shared)
}
