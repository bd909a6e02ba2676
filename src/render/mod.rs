//! A small software renderer, so that results people look at get a picture: orthographic,
//! z-buffered, flat-shaded meshes with polylines and points drawn on top, side-by-side panels with
//! titles, and atomic PNG output. No GPU, no font or window dependency.
//!
//! ```no_run
//! use darts::render::{compose_panels, save_png, Scene, View};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let body = darts::io::read_trimesh("data/makehuman/body_tpose.obj".as_ref())?;
//! let mut scene = Scene::new();
//! scene.add_mesh(&body, [200, 200, 210]);
//! let front = scene.render(&View::front());
//! let side = scene.render(&View::side().with_size(400, 800));
//! let img = compose_panels(&[("front".into(), front), ("side".into(), side)], 2, [255; 3]);
//! save_png("body.png".as_ref(), &img)?;
//! # Ok(()) }
//! ```
//!
//! [`render_panels`] does the same for several scenes seen with one [`View`].
//!
//! Perspective renders through a pinhole [`crate::camera::Camera`] into a G-buffer (shaded,
//! albedo, normal map, mask) are [`render_gbuffer`]'s, with their own conventions (see there).
//!
//! # Conventions
//! - **World**: the crate's coordinates, in the caller's units; the bundled body is Y up and looks
//!   toward +Z.
//! - **Camera** ([`View`]): orthographic, looking at the scene from the direction given by a yaw about
//!   +Y and a pitch above the XZ plane, in degrees. Yaw 0, pitch 0 (the default) is the front view:
//!   the camera is on +Z looking toward -Z, screen right is +X, screen up is +Y. Positive yaw moves
//!   the camera from +Z toward +X (yaw 90: camera on +X, screen right is -Z, so the body's face points
//!   left); positive pitch raises it (pitch 90: looking down -Y, screen up is -Z).
//! - **Image**: pixel `(0, 0)` is the top-left corner, x grows right and y down; pixel `(i, j)`
//!   covers `[i, i+1) x [j, j+1)` and is sampled at its centre. Colours are sRGB bytes; shading scales
//!   them linearly (no gamma handling).
//! - **Framing**: the projection is fitted to the screen-space bounding box of everything in the
//!   scene (mesh vertices, polyline and point positions), centred, uniformly scaled so that it fills
//!   the image less a margin of [`View::margin`] times the shorter image side on every side.
//!   [`Projection`] exposes the fitted mapping (e.g. to place labels, or to share one camera across
//!   several scenes).
//! - **Shading**: flat, from each triangle's face normal: `ambient 0.3 + diffuse 0.7 * max(0, n . l)`
//!   with a light shining from the camera, a little up and to the left of it. Triangles are
//!   two-sided: a back face is shaded with its normal flipped toward the camera and darkened to 80%,
//!   so the inside of an open garment reads as inside.
//! - **Lines and points** are drawn after all triangles, in the order added (polylines first, then
//!   points), with round caps and a one-pixel anti-aliased rim. They are hidden only by surfaces more
//!   than a small depth bias in front of them (see [`Scene::set_line_depth_bias_px`]), so that lines
//!   lying on a surface stay visible; they do not hide each other by depth.
//!
//! # Errors
//! Rendering never fails and never panics: an empty scene gives an image filled with the background,
//! a scene of zero extent (a single point) is centred at an arbitrary scale of 1 pixel per unit,
//! a zero-extent axis (a straight line seen side on) is fitted by the other axis, non-finite polyline
//! or point positions are skipped, and widths or sizes that are not positive and finite count as 1
//! pixel. Width and height 0 count as 1. Only [`save_png`] returns an error (a [`FileError`]).

mod font;
mod pinhole;
mod raster;

use std::io::Write;
use std::path::Path;

use image::{ImageEncoder, RgbImage};
use rayon::prelude::*;

pub use font::{draw_text, text_width, GLYPH_ADVANCE, GLYPH_HEIGHT, GLYPH_WIDTH};
pub use pinhole::{overlay_projected_lines, render_gbuffer, NEAR};
pub use pinhole::{GBuffer, GBufferMesh, GBufferScene, PointLight};

use crate::io::atomic::write_atomic;
use crate::io::FileError;
use crate::math::Vec3;
use crate::mesh::geometry::{triangle_area_vector, Aabb};
use crate::mesh::{MeshError, TriMesh};
use raster::{Canvas, ScreenPoint};

/// Ambient share of the shading.
const AMBIENT: f64 = 0.3;
/// Diffuse (Lambert) share of the shading.
const DIFFUSE: f64 = 0.7;
/// Brightness factor of back faces.
const BACK_FACE: f64 = 0.8;
/// Default extra depth tolerance of lines and points, in pixels.
const DEFAULT_LINE_BIAS_PX: f64 = 2.0;
/// Largest accepted line width or point size, in pixels.
const MAX_PX: f64 = 4096.0;

/// Where the camera looks from and the size of the picture.
///
/// See the [module conventions](self#conventions): yaw 0, pitch 0 is the front view (camera on +Z
/// looking toward -Z, +X right, +Y up). Non-finite angles count as 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Rotation of the camera about +Y, in degrees; positive moves it from +Z toward +X.
    pub yaw_degrees: f64,
    /// Elevation of the camera above the XZ plane, in degrees; positive looks down on the scene.
    pub pitch_degrees: f64,
    /// Image width in pixels (0 counts as 1).
    pub width: u32,
    /// Image height in pixels (0 counts as 1).
    pub height: u32,
    /// Empty border on every side, as a fraction of the shorter image side (clamped to `0..=0.45`;
    /// non-finite counts as 0). Default 0.05.
    pub margin: f64,
    /// Background colour, sRGB. Default white.
    pub background: [u8; 3],
}

impl Default for View {
    /// The front view, 800 x 800 pixels, 5% margin, white background.
    fn default() -> Self {
        Self {
            yaw_degrees: 0.0,
            pitch_degrees: 0.0,
            width: 800,
            height: 800,
            margin: 0.05,
            background: [255, 255, 255],
        }
    }
}

impl View {
    /// The front view (yaw 0): camera on +Z, +X right. Same as [`View::default`].
    pub fn front() -> Self {
        Self::default()
    }
    /// The side view from +X (yaw 90): +Z (the body's face) points left, -Z right.
    pub fn side() -> Self {
        Self {
            yaw_degrees: 90.0,
            ..Self::default()
        }
    }
    /// The back view (yaw 180): camera on -Z, -X right.
    pub fn back() -> Self {
        Self {
            yaw_degrees: 180.0,
            ..Self::default()
        }
    }
    /// This view with another yaw, in degrees.
    pub fn with_yaw(self, yaw_degrees: f64) -> Self {
        Self {
            yaw_degrees,
            ..self
        }
    }
    /// This view with another image size, in pixels.
    pub fn with_size(self, width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ..self
        }
    }

    /// The camera's orthonormal frame in world coordinates.
    pub fn basis(&self) -> CameraBasis {
        let finite = |a: f64| if a.is_finite() { a.to_radians() } else { 0.0 };
        let (sy, cy) = finite(self.yaw_degrees).sin_cos();
        let (sp, cp) = finite(self.pitch_degrees).sin_cos();
        let toward_camera = Vec3::new(cp * sy, sp, cp * cy);
        let right = Vec3::new(cy, 0.0, -sy);
        let up = toward_camera.cross(&right);
        CameraBasis {
            right,
            up,
            toward_camera,
        }
    }

    /// Image size in pixels, with 0 raised to 1.
    fn size(&self) -> (usize, usize) {
        (self.width.max(1) as usize, self.height.max(1) as usize)
    }

    fn margin_px(&self) -> f64 {
        let (w, h) = self.size();
        let m = if self.margin.is_finite() {
            self.margin.clamp(0.0, 0.45)
        } else {
            0.0
        };
        m * w.min(h) as f64
    }
}

/// The camera's orthonormal, right-handed frame: `right x up = toward_camera`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraBasis {
    /// World direction that points right on screen.
    pub right: Vec3,
    /// World direction that points up on screen.
    pub up: Vec3,
    /// World direction from the scene toward the camera (the camera looks along its negative).
    pub toward_camera: Vec3,
}

/// How [`render_panels`] frames its scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Framing {
    /// Each scene is fitted to its own bounds (largest picture of each).
    #[default]
    PerPanel,
    /// One projection fitted to the union of all scenes' bounds: same scale and same centre in every
    /// panel, so panels compare pixel for pixel (e.g. before and after a deformation).
    Shared,
}

/// The fitted mapping from world points to pixels for one [`View`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    view: View,
    basis: CameraBasis,
    /// Screen-plane coordinates (along right, up) of the image centre, in scene units.
    center: [f64; 2],
    /// Pixels per scene unit.
    scale: f64,
}

impl Projection {
    /// The projection of `view` fitted to the union of the bounds of `scenes` (see the
    /// [module conventions](self#conventions)); with nothing to fit, the origin at 1 pixel per unit.
    pub fn fit(view: &View, scenes: &[&Scene]) -> Self {
        let basis = view.basis();
        let mut b = ScreenBounds::EMPTY;
        for s in scenes {
            s.extend_bounds(&basis, &mut b);
        }
        let (w, h) = view.size();
        let margin = view.margin_px();
        let (usable_w, usable_h) = (
            (w as f64 - 2.0 * margin).max(1.0),
            (h as f64 - 2.0 * margin).max(1.0),
        );
        if !b.is_set() {
            return Self {
                view: *view,
                basis,
                center: [0.0; 2],
                scale: 1.0,
            };
        }
        let extent = [b.max[0] - b.min[0], b.max[1] - b.min[1]];
        let magnitude = b
            .min
            .iter()
            .chain(&b.max)
            .fold(1.0f64, |m, x| m.max(x.abs()));
        let tiny = 1e-12 * magnitude;
        let mut scale = f64::INFINITY;
        if extent[0] > tiny {
            scale = scale.min(usable_w / extent[0]);
        }
        if extent[1] > tiny {
            scale = scale.min(usable_h / extent[1]);
        }
        if !scale.is_finite() {
            scale = 1.0;
        }
        Self {
            view: *view,
            basis,
            center: [0.5 * (b.min[0] + b.max[0]), 0.5 * (b.min[1] + b.max[1])],
            scale,
        }
    }

    /// The view this projection belongs to.
    pub fn view(&self) -> &View {
        &self.view
    }
    /// The camera frame.
    pub fn basis(&self) -> &CameraBasis {
        &self.basis
    }
    /// Pixels per scene unit.
    pub fn pixels_per_unit(&self) -> f64 {
        self.scale
    }
    /// Where `p` lands in the image, in pixels `[x right, y down]` from the top-left corner (pixel
    /// `(i, j)` has its centre at `[i + 0.5, j + 0.5]`); may lie outside the image.
    pub fn to_pixel(&self, p: &Vec3) -> [f64; 2] {
        let s = self.screen(p);
        [s[0], s[1]]
    }
    /// Depth of `p` in scene units along [`CameraBasis::toward_camera`]: larger is nearer.
    pub fn depth(&self, p: &Vec3) -> f64 {
        p.dot(&self.basis.toward_camera)
    }

    #[inline]
    fn screen(&self, p: &Vec3) -> ScreenPoint {
        let (w, h) = self.view.size();
        let x = p.dot(&self.basis.right) - self.center[0];
        let y = p.dot(&self.basis.up) - self.center[1];
        [
            0.5 * w as f64 + x * self.scale,
            0.5 * h as f64 - y * self.scale,
            self.depth(p),
        ]
    }
}

/// Screen-plane bounds (along right, up), in scene units.
#[derive(Clone, Copy)]
struct ScreenBounds {
    min: [f64; 2],
    max: [f64; 2],
}

impl ScreenBounds {
    const EMPTY: Self = Self {
        min: [f64::INFINITY; 2],
        max: [f64::NEG_INFINITY; 2],
    };
    fn is_set(&self) -> bool {
        self.min[0] <= self.max[0]
    }
    fn add(&mut self, basis: &CameraBasis, p: &Vec3) {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return;
        }
        let q = [p.dot(&basis.right), p.dot(&basis.up)];
        for (k, x) in q.into_iter().enumerate() {
            self.min[k] = self.min[k].min(x);
            self.max[k] = self.max[k].max(x);
        }
    }
}

#[derive(Clone, Debug)]
struct MeshItem {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    color: [u8; 3],
    vertex_colors: Option<Vec<[u8; 3]>>,
}

#[derive(Clone, Debug)]
struct PolylineItem {
    points: Vec<Vec3>,
    closed: bool,
    color: [u8; 3],
    width_px: f64,
}

#[derive(Clone, Debug)]
struct PointsItem {
    points: Vec<Vec3>,
    color: [u8; 3],
    diameter_px: f64,
}

/// Things to draw: meshes, polylines and points, kept as copies (the scene borrows nothing).
///
/// Draw order: all triangles (depth-tested against each other), then polylines and then point sets,
/// each in the order added, on top (see the [module conventions](self#conventions)).
#[derive(Clone, Debug)]
pub struct Scene {
    meshes: Vec<MeshItem>,
    polylines: Vec<PolylineItem>,
    points: Vec<PointsItem>,
    line_depth_bias_px: f64,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            meshes: Vec::new(),
            polylines: Vec::new(),
            points: Vec::new(),
            line_depth_bias_px: DEFAULT_LINE_BIAS_PX,
        }
    }
}

/// A width or size in pixels: positive and finite, else 1; at most 4096.
fn sane_px(px: f64) -> f64 {
    if px.is_finite() && px > 0.0 {
        px.min(MAX_PX)
    } else {
        1.0
    }
}

fn finite(p: &Vec3) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// True when nothing was added.
    pub fn is_empty(&self) -> bool {
        self.meshes.is_empty() && self.polylines.is_empty() && self.points.is_empty()
    }

    /// Adds a mesh in one colour (sRGB), shaded per face.
    pub fn add_mesh(&mut self, mesh: &TriMesh, color: [u8; 3]) -> &mut Self {
        self.meshes.push(MeshItem {
            positions: mesh.positions.as_slice().to_vec(),
            triangles: mesh.triangle_indices(),
            color,
            vertex_colors: None,
        });
        self
    }

    /// Adds a mesh coloured per vertex (sRGB, indexed like the vertices), interpolated linearly across
    /// each triangle and shaded per face.
    ///
    /// # Errors
    ///
    /// [`MeshError::LengthMismatch`] when there is not one colour per vertex (nothing is added
    /// then).
    pub fn add_mesh_vertex_colors(
        &mut self,
        mesh: &TriMesh,
        colors: &[[u8; 3]],
    ) -> Result<&mut Self, MeshError> {
        if colors.len() != mesh.n_vertices() {
            return Err(MeshError::LengthMismatch {
                what: "vertex colors",
                got: colors.len(),
                expected: mesh.n_vertices(),
            });
        }
        self.add_mesh(mesh, [0; 3]);
        if let Some(m) = self.meshes.last_mut() {
            m.vertex_colors = Some(colors.to_vec());
        }
        Ok(self)
    }

    /// Adds a polyline through `points` (scene units), `width_px` pixels wide, closed back to the
    /// first point when `closed`. One point draws a dot; segments touching a non-finite point are
    /// skipped.
    pub fn add_polyline(
        &mut self,
        points: &[Vec3],
        closed: bool,
        color: [u8; 3],
        width_px: f64,
    ) -> &mut Self {
        self.polylines.push(PolylineItem {
            points: points.to_vec(),
            closed,
            color,
            width_px: sane_px(width_px),
        });
        self
    }

    /// Adds points drawn as discs `diameter_px` pixels across; non-finite points are skipped.
    pub fn add_points(&mut self, points: &[Vec3], color: [u8; 3], diameter_px: f64) -> &mut Self {
        self.points.push(PointsItem {
            points: points.to_vec(),
            color,
            diameter_px: sane_px(diameter_px),
        });
        self
    }

    /// Sets how far behind the nearest surface a line or point may lie and still show, in pixels
    /// (converted to scene units with the projection's scale), on top of its own width or diameter:
    /// a line of width `w` shows where its depth is within `bias_px + w` pixels of the surface.
    /// Default 2. `f64::INFINITY` draws lines and points on top of everything; 0 (or a negative or
    /// NaN value, which count as 0) hides them behind any surface except within their own width.
    pub fn set_line_depth_bias_px(&mut self, bias_px: f64) -> &mut Self {
        self.line_depth_bias_px = if bias_px > 0.0 { bias_px } else { 0.0 };
        self
    }

    /// The world bounding box of everything in the scene (finite positions only); `None` when empty.
    pub fn bounding_box(&self) -> Option<Aabb> {
        let all = self
            .meshes
            .iter()
            .flat_map(|m| m.positions.iter())
            .chain(self.polylines.iter().flat_map(|l| l.points.iter()))
            .chain(self.points.iter().flat_map(|p| p.points.iter()))
            .filter(|p| finite(p));
        all.fold(None, |b: Option<Aabb>, p| {
            Some(match b {
                None => Aabb { min: *p, max: *p },
                Some(b) => Aabb {
                    min: b.min.inf(p),
                    max: b.max.sup(p),
                },
            })
        })
    }

    fn extend_bounds(&self, basis: &CameraBasis, b: &mut ScreenBounds) {
        for m in &self.meshes {
            for p in &m.positions {
                b.add(basis, p);
            }
        }
        for p in self.polylines.iter().flat_map(|l| l.points.iter()) {
            b.add(basis, p);
        }
        for p in self.points.iter().flat_map(|s| s.points.iter()) {
            b.add(basis, p);
        }
    }

    /// Renders the scene fitted to its own bounds (see the [module conventions](self#conventions)).
    pub fn render(&self, view: &View) -> RgbImage {
        self.render_projected(&Projection::fit(view, &[self]))
    }

    /// Renders the scene with a given projection, e.g. one fitted to several scenes
    /// ([`Projection::fit`]) so that their pictures line up.
    pub fn render_projected(&self, projection: &Projection) -> RgbImage {
        let view = projection.view();
        let (w, h) = view.size();
        let mut canvas = Canvas::new(w, h, view.background);
        self.draw_meshes(&mut canvas, projection);
        self.draw_strokes(&mut canvas, projection);
        RgbImage::from_raw(w as u32, h as u32, canvas.rgb)
            .unwrap_or_else(|| RgbImage::new(w as u32, h as u32))
    }

    fn draw_meshes(&self, canvas: &mut Canvas, proj: &Projection) {
        let basis = proj.basis();
        let light = (basis.toward_camera + 0.5 * basis.up - 0.3 * basis.right).normalize();
        for m in &self.meshes {
            let screen: Vec<ScreenPoint> = m.positions.par_iter().map(|p| proj.screen(p)).collect();
            for t in &m.triangles {
                let [i, j, k] = t.map(|v| v as usize);
                let normal =
                    triangle_area_vector(&[m.positions[i], m.positions[j], m.positions[k]]);
                let n2 = normal.norm_squared();
                if n2.is_nan() || n2 <= 0.0 {
                    continue;
                }
                let mut n = normal / n2.sqrt();
                let mut factor = 1.0;
                if n.dot(&basis.toward_camera) < 0.0 {
                    n = -n;
                    factor = BACK_FACE;
                }
                let intensity = (factor * (AMBIENT + DIFFUSE * n.dot(&light).max(0.0))) as f32;
                let shade = |c: [u8; 3]| c.map(|x| f32::from(x) * intensity);
                let rgb = match &m.vertex_colors {
                    Some(vc) => [shade(vc[i]), shade(vc[j]), shade(vc[k])],
                    None => [shade(m.color); 3],
                };
                canvas.fill_triangle(&[screen[i], screen[j], screen[k]], &rgb);
            }
        }
    }

    fn draw_strokes(&self, canvas: &mut Canvas, proj: &Projection) {
        let to_units = 1.0 / proj.pixels_per_unit();
        for l in &self.polylines {
            let bias = (self.line_depth_bias_px + l.width_px) * to_units;
            let s: Vec<Option<ScreenPoint>> = l
                .points
                .iter()
                .map(|p| finite(p).then(|| proj.screen(p)))
                .collect();
            let n = s.len();
            let mut pairs: Vec<(ScreenPoint, ScreenPoint)> = Vec::with_capacity(n + 1);
            if n == 1 {
                pairs.extend(s[0].map(|a| (a, a)));
            }
            let closing = (l.closed && n > 2).then(|| (n - 1, 0));
            for (a, b) in (0..n.saturating_sub(1)).map(|i| (i, i + 1)).chain(closing) {
                if let (Some(a), Some(b)) = (s[a], s[b]) {
                    pairs.push((a, b));
                }
            }
            canvas.stroke(pairs.into_iter(), l.width_px, bias, l.color);
        }
        for set in &self.points {
            let bias = (self.line_depth_bias_px + set.diameter_px) * to_units;
            let dots = set.points.iter().filter(|p| finite(p)).map(|p| {
                let a = proj.screen(p);
                (a, a)
            });
            canvas.stroke(dots, set.diameter_px, bias, set.color);
        }
    }
}

/// Gap between panels, in pixels.
const PANEL_GAP: u32 = 2;
/// Title colour.
const TITLE_COLOR: [u8; 3] = [30, 30, 30];

/// Renders scenes side by side, all with the camera angles and cell size of `view`, laid out by
/// [`compose_panels`] (row-major in `columns` columns, titles above). `framing` chooses between
/// fitting each scene to its own bounds and one projection shared by all ([`Framing`]). Panels are
/// rendered in parallel. With no panels, returns one `view`-sized image of the background.
///
/// For different views of one scene (front and side), render each with [`Scene::render`] and pass
/// the pictures to [`compose_panels`].
pub fn render_panels(
    panels: &[(String, Scene)],
    view: &View,
    columns: usize,
    framing: Framing,
) -> RgbImage {
    if panels.is_empty() {
        let (w, h) = view.size();
        return RgbImage::from_pixel(w as u32, h as u32, image::Rgb(view.background));
    }
    let shared = match framing {
        Framing::Shared => {
            let scenes: Vec<&Scene> = panels.iter().map(|(_, s)| s).collect();
            Some(Projection::fit(view, &scenes))
        }
        Framing::PerPanel => None,
    };
    let pictures: Vec<(String, RgbImage)> = panels
        .par_iter()
        .map(|(title, scene)| {
            let picture = match &shared {
                Some(p) => scene.render_projected(p),
                None => scene.render(view),
            };
            (title.clone(), picture)
        })
        .collect();
    compose_panels(&pictures, columns, view.background)
}

/// Lays pictures out in a grid of `columns` columns (row-major: left to right, then down; 0 counts
/// as 1, more than the number of pictures counts as that number). Every cell is as large as the
/// largest picture, which sits centred in it; cells are separated by 2-pixel lines a little darker
/// than `background`. When any title is non-empty, every cell gets a title strip above its picture
/// with the title centred in the built-in 5x7 font, at scale 2 when cells are at least 200 pixels
/// wide and 1 otherwise; titles too long for the cell are cut. With no pictures, returns a 1 x 1
/// image of the background.
pub fn compose_panels(
    pictures: &[(String, RgbImage)],
    columns: usize,
    background: [u8; 3],
) -> RgbImage {
    let bg = image::Rgb(background);
    if pictures.is_empty() {
        return RgbImage::from_pixel(1, 1, bg);
    }
    let columns = columns.clamp(1, pictures.len());
    let rows = pictures.len().div_ceil(columns);
    let cell_w = pictures
        .iter()
        .map(|(_, p)| p.width())
        .max()
        .unwrap_or(1)
        .max(1);
    let pic_h = pictures
        .iter()
        .map(|(_, p)| p.height())
        .max()
        .unwrap_or(1)
        .max(1);
    let text_scale = if cell_w >= 200 { 2 } else { 1 };
    let pad = 3 * text_scale;
    let title_h = if pictures.iter().any(|(t, _)| !t.is_empty()) {
        GLYPH_HEIGHT * text_scale + 2 * pad
    } else {
        0
    };
    let cell_h = pic_h + title_h;
    let total_w = (columns as u32).saturating_mul(cell_w + PANEL_GAP) - PANEL_GAP;
    let total_h = (rows as u32).saturating_mul(cell_h + PANEL_GAP) - PANEL_GAP;
    let separator = background.map(|c| (f32::from(c) * 0.8) as u8);
    let mut out = RgbImage::from_pixel(total_w, total_h, image::Rgb(separator));
    for k in 0..rows * columns {
        let x0 = (k % columns) as u32 * (cell_w + PANEL_GAP);
        let y0 = (k / columns) as u32 * (cell_h + PANEL_GAP);
        for y in 0..cell_h {
            for x in 0..cell_w {
                out.put_pixel(x0 + x, y0 + y, bg);
            }
        }
        let Some((title, picture)) = pictures.get(k) else {
            continue;
        };
        let room = cell_w.saturating_sub(2 * pad);
        let max_chars = ((room + text_scale) / (GLYPH_ADVANCE * text_scale)) as usize;
        let shown: String = title.chars().take(max_chars).collect();
        let tw = text_width(&shown, text_scale);
        draw_text(
            &mut out,
            i64::from(x0 + cell_w.saturating_sub(tw) / 2),
            i64::from(y0 + pad),
            &shown,
            text_scale,
            TITLE_COLOR,
        );
        let px = x0 + (cell_w - picture.width()) / 2;
        let py = y0 + title_h + (pic_h - picture.height()) / 2;
        for (x, y, p) in picture.enumerate_pixels() {
            out.put_pixel(px + x, py + y, *p);
        }
    }
    out
}

/// Encodes `img` as PNG in memory and writes it to `path` atomically ([`write_atomic`]: a temporary
/// file beside it, then a rename), so readers never see a partial file. The parent directory must
/// exist.
///
/// # Errors
///
/// [`FileError::Io`] on `path` when the image cannot be encoded or the file cannot be written.
pub fn save_png(path: &Path, img: &RgbImage) -> Result<(), FileError> {
    let bytes = encode_png(img).map_err(|e| FileError::io(path, e))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Encodes `img` as PNG in memory (what [`save_png`] writes).
///
/// # Errors
///
/// The encoder's error, as an [`std::io::Error`].
pub fn encode_png(img: &RgbImage) -> std::io::Result<Vec<u8>> {
    encode_raw_png(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
}

/// Encodes a one-channel picture (a mask) as an 8-bit grayscale PNG in memory.
///
/// # Errors
///
/// The encoder's error, as an [`std::io::Error`].
pub fn encode_gray_png(img: &image::GrayImage) -> std::io::Result<Vec<u8>> {
    encode_raw_png(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::L8,
    )
}

/// Encodes an RGBA picture as an 8-bit RGBA PNG in memory.
///
/// # Errors
///
/// The encoder's error, as an [`std::io::Error`].
pub fn encode_rgba_png(img: &image::RgbaImage) -> std::io::Result<Vec<u8>> {
    encode_raw_png(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgba8,
    )
}

fn encode_raw_png(
    raw: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(raw, width, height, color)
        .map_err(std::io::Error::other)?;
    Ok(bytes)
}
