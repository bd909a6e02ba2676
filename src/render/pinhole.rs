//! Perspective rendering through a pinhole [`Camera`] into a G-buffer: per pixel the shaded
//! colour, the albedo, the camera-space normal and an alpha mask ([`render_gbuffer`]), and
//! projected polylines drawn over a picture ([`overlay_projected_lines`]).
//!
//! The conventions are [`render_gbuffer`]'s.

use image::{GrayImage, Rgb, RgbImage};

use super::raster::{rasterize, Canvas, ScreenPoint};
use crate::camera::Camera;
use crate::math::Vec3;
use crate::mesh::geometry::{triangle_area_vector, vertex_normals, NormalWeighting};
use crate::mesh::TriMesh;

/// Triangles with a corner closer to the camera plane than this (scene units) are not drawn.
pub const NEAR: f64 = 1e-6;

/// A point light, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointLight {
    /// Where the light is (world).
    pub position: [f64; 3],
    /// Its diffuse weight (1 lights a surface facing it to its full albedo).
    pub intensity: f64,
}

/// One mesh of a [`GBufferScene`].
#[derive(Clone, Copy, Debug)]
pub struct GBufferMesh<'a> {
    /// The mesh, in world coordinates.
    pub mesh: &'a TriMesh,
    /// Its albedo, sRGB bytes used linearly.
    pub albedo: [u8; 3],
    /// Whether its visible pixels count in the mask.
    pub in_mask: bool,
}

/// What [`render_gbuffer`] draws: meshes, lights, ambient term and background.
#[derive(Clone, Debug)]
pub struct GBufferScene<'a> {
    /// The meshes, depth-tested against each other.
    pub meshes: Vec<GBufferMesh<'a>>,
    /// The point lights.
    pub lights: Vec<PointLight>,
    /// The ambient share of the shading (`0..=1` makes sense).
    pub ambient: f64,
    /// The shaded image's background, sRGB.
    pub background: [u8; 3],
}

/// The four pictures of one render, all of the camera's size.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    /// The shaded colour.
    pub shaded: RgbImage,
    /// The albedo of the nearest surface.
    pub albedo: RgbImage,
    /// The camera-space normal, encoded (module docs).
    pub normals: RgbImage,
    /// 255 where a mask mesh is the nearest surface, else 0.
    pub mask: GrayImage,
}

/// The nearest surface at a pixel: mesh, triangle and perspective-correct barycentric weights.
#[derive(Clone, Copy)]
struct Hit {
    mesh: u32,
    triangle: u32,
    weights: [f32; 3],
}

/// Per-mesh data in camera space.
struct Prepared {
    camera_positions: Vec<Vec3>,
    camera_normals: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

fn prepare(mesh: &TriMesh, camera: &Camera) -> Prepared {
    let r = camera.rotation();
    let normals = vertex_normals(mesh, NormalWeighting::Angle);
    Prepared {
        camera_positions: mesh
            .positions
            .as_slice()
            .iter()
            .map(|p| camera.to_camera(*p))
            .collect(),
        camera_normals: normals.as_slice().iter().map(|n| r * n).collect(),
        triangles: mesh.triangle_indices(),
    }
}

/// Renders `scene` through `camera`. Never fails: non-finite or degenerate triangles and
/// triangles behind the camera draw nothing. O(pixels + covered pixels of all triangles + V).
///
/// # Conventions
/// - **Camera and pixels** are the [`crate::camera`] module's (OpenCV): camera frame x right,
///   y down, z forward; pixel `(i, j)` (column, row, row 0 at the top) has its centre at
///   `(u, v) = (i, j)`, and a pixel belongs to a triangle when its centre projects inside it (no
///   anti-aliasing: every buffer is exact per pixel centre, so the mask is the set of pixel centres
///   the mask meshes cover).
/// - **Visibility**: z-buffered on `1 / z` (exact for perspective); triangles with a corner at
///   `z <= NEAR` ([`NEAR`], in scene units) in front of the camera are skipped (not clipped).
///   Triangles are two-sided: a face seen from behind has its normal flipped toward the camera.
/// - **Normals** are smooth: angle-weighted vertex normals ([`vertex_normals`]) interpolated
///   perspective-correctly, renormalised, flipped with the face.
/// - **Shading** (Lambert, no gamma, no fall-off with distance, no shadows): `albedo * (ambient +
///   sum_l intensity_l * max(0, n . l))` per channel, clamped to 255, `l` the unit direction from
///   the surface point to light `l`.
/// - **Normal map**: the camera-space unit normal `n` encoded as `round(127.5 (n + 1))` per axis
///   (x, y, z in R, G, B); decode with `n = rgb / 127.5 - 1`. Background pixels are `(0, 0, 0)` in
///   the normal map and the albedo, `background` in the shaded image.
/// - **Mask**: 255 where the nearest surface belongs to a mesh with `in_mask`, else 0. A mesh
///   without `in_mask` (e.g. the body) still hides what is behind it.
pub fn render_gbuffer(scene: &GBufferScene<'_>, camera: &Camera) -> GBuffer {
    let (w, h) = (camera.width(), camera.height());
    let (wu, hu) = (w as usize, h as usize);
    let k = camera.intrinsics();
    let prepared: Vec<Prepared> = scene
        .meshes
        .iter()
        .map(|m| prepare(m.mesh, camera))
        .collect();
    let mut depth = vec![f64::NEG_INFINITY; wu * hu];
    let mut hits: Vec<Option<Hit>> = vec![None; wu * hu];
    for (mi, p) in prepared.iter().enumerate() {
        let screen: Vec<ScreenPoint> = p
            .camera_positions
            .iter()
            .map(|c| {
                [
                    k.fx * c.x / c.z + k.cx + 0.5,
                    k.fy * c.y / c.z + k.cy + 0.5,
                    1.0 / c.z,
                ]
            })
            .collect();
        for (ti, t) in p.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|v| v as usize);
            // Also skips NaN depths.
            let in_front = |v: usize| {
                p.camera_positions[v].z.partial_cmp(&NEAR) == Some(std::cmp::Ordering::Greater)
            };
            if ![a, b, c].into_iter().all(in_front) {
                continue;
            }
            let v = [screen[a], screen[b], screen[c]];
            let q = [v[0][2], v[1][2], v[2][2]];
            rasterize(wu, hu, &mut depth, &v, |pixel, s| {
                let z = s[0] * q[0] + s[1] * q[1] + s[2] * q[2];
                hits[pixel] = Some(Hit {
                    mesh: mi as u32,
                    triangle: ti as u32,
                    weights: [0, 1, 2].map(|i| (s[i] * q[i] / z) as f32),
                });
            });
        }
    }
    let mut out = GBuffer {
        shaded: RgbImage::from_pixel(w, h, Rgb(scene.background)),
        albedo: RgbImage::new(w, h),
        normals: RgbImage::new(w, h),
        mask: GrayImage::new(w, h),
    };
    let lights: Vec<(Vec3, f64)> = scene
        .lights
        .iter()
        .map(|l| (camera.to_camera(Vec3::from(l.position)), l.intensity))
        .collect();
    for (pixel, hit) in hits.iter().enumerate() {
        let Some(hit) = hit else { continue };
        let (x, y) = ((pixel % wu) as u32, (pixel / wu) as u32);
        let m = &scene.meshes[hit.mesh as usize];
        let p = &prepared[hit.mesh as usize];
        let t = p.triangles[hit.triangle as usize].map(|v| v as usize);
        let b = hit.weights.map(f64::from);
        let point: Vec3 = (0..3).map(|i| p.camera_positions[t[i]] * b[i]).sum();
        let mut normal: Vec3 = (0..3).map(|i| p.camera_normals[t[i]] * b[i]).sum();
        let face = triangle_area_vector(&t.map(|v| p.camera_positions[v]));
        // Seen from behind (the face normal points away from the camera at the origin): flip.
        if face.dot(&point) > 0.0 {
            normal = -normal;
        }
        let normal = normal
            .try_normalize(1e-12)
            .unwrap_or_else(|| -point.normalize());
        let mut light = scene.ambient;
        for (position, intensity) in &lights {
            if let Some(l) = (position - point).try_normalize(1e-12) {
                light += intensity * normal.dot(&l).max(0.0);
            }
        }
        let shade = m
            .albedo
            .map(|c| (f64::from(c) * light).round().clamp(0.0, 255.0) as u8);
        let encode = |x: f64| (127.5 * (x + 1.0)).round().clamp(0.0, 255.0) as u8;
        out.shaded.put_pixel(x, y, Rgb(shade));
        out.albedo.put_pixel(x, y, Rgb(m.albedo));
        out.normals.put_pixel(
            x,
            y,
            Rgb([encode(normal.x), encode(normal.y), encode(normal.z)]),
        );
        if m.in_mask {
            out.mask.put_pixel(x, y, image::Luma([255]));
        }
    }
    out
}

/// `image` with every line of `lines` (world points, each a polyline, closed when its flag is
/// set) projected through `camera` and drawn on top, `width_px` pixels wide (round caps, one-pixel
/// anti-aliased rim) in `color`, not hidden by anything. Segments touching a point behind the
/// camera are skipped. The image keeps its size; it should be the camera's.
pub fn overlay_projected_lines(
    image: &RgbImage,
    camera: &Camera,
    lines: &[(&[Vec3], bool)],
    color: [u8; 3],
    width_px: f64,
) -> RgbImage {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut canvas = Canvas {
        width: w,
        height: h,
        rgb: image.as_raw().clone(),
        depth: vec![f64::NEG_INFINITY; w * h],
    };
    for &(points, closed) in lines {
        let s: Vec<Option<ScreenPoint>> = points
            .iter()
            .map(|p| camera.project(*p).map(|(u, v)| [u + 0.5, v + 0.5, 0.0]))
            .collect();
        let n = s.len();
        let closing = (closed && n > 2).then(|| (n - 1, 0));
        let pairs: Vec<(ScreenPoint, ScreenPoint)> = (0..n.saturating_sub(1))
            .map(|i| (i, i + 1))
            .chain(closing)
            .filter_map(|(a, b)| Some((s[a]?, s[b]?)))
            .collect();
        canvas.stroke(pairs.into_iter(), width_px, f64::INFINITY, color);
    }
    RgbImage::from_raw(w as u32, h as u32, canvas.rgb).unwrap_or_else(|| image.clone())
}
