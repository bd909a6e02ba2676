//! A sample's random viewpoint, lights and albedo ([`View::draw`]; the distributions are in the
//! [module docs of the dataset](super)).

use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::math::Vec3;
use crate::mesh::geometry::Aabb;
use crate::render::PointLight;
use crate::rng::SplitMix64;

/// Horizontal (and vertical: square pixels, square images) field of view, degrees.
pub const FIELD_OF_VIEW_DEGREES: f64 = 40.0;

/// A sample's viewpoint, lights and albedo, as the manifest records them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewRecord {
    /// Azimuth about +Y, degrees in `[0, 360)`; 0 in front of the body (+Z), 90 on +X.
    pub azimuth_degrees: f64,
    /// Elevation above the XZ plane, degrees.
    pub elevation_degrees: f64,
    /// Distance from the camera to the point it looks at, world units.
    pub distance: f64,
    /// The garment's albedo, sRGB.
    pub albedo: [u8; 3],
    /// The ambient term.
    pub ambient: f64,
    /// The point lights (world).
    pub lights: Vec<PointLight>,
}

/// A sample's camera and the rest of its view.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// The camera.
    pub camera: Camera,
    /// Where it is and the lights and albedo.
    pub record: ViewRecord,
}

/// A colour from hue (turns), saturation and value in `[0, 1]`.
fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let h6 = (h.fract() * 6.0).clamp(0.0, 6.0);
    let (i, f) = (h6.floor(), h6 - h6.floor());
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let rgb = match i as u32 % 6 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    };
    rgb.map(|c| (255.0 * c).round().clamp(0.0, 255.0) as u8)
}

/// The largest extent of `points` projected by `camera`, as a fraction of the half-frame (in the
/// larger of the two directions); infinite when a point is behind the camera.
fn frame_extent(camera: &Camera, points: &[Vec3]) -> f64 {
    let k = camera.intrinsics();
    let (hw, hh) = (0.5 * f64::from(k.width), 0.5 * f64::from(k.height));
    points
        .iter()
        .fold(0.0, |e: f64, p| match camera.project(*p) {
            Some((u, v)) => e.max(((u - k.cx) / hw).abs()).max(((v - k.cy) / hh).abs()),
            None => f64::INFINITY,
        })
}

impl View {
    /// Draws a view of the garment with vertices `points` (world) for a `size` x `size` image:
    /// azimuth, elevation in `elevation_degrees`, a target jitter, a fill fraction in `fill`, then
    /// lights, ambient and albedo, all from `rng`.
    ///
    /// # Errors
    /// A [`crate::camera::CameraError`] when no camera can be placed (no finite points).
    pub fn draw(
        rng: &mut SplitMix64,
        points: &[Vec3],
        size: u32,
        elevation_degrees: [f64; 2],
        fill: [f64; 2],
    ) -> crate::Result<Self> {
        let azimuth_degrees = rng.range(0.0, 360.0);
        let elevation_degrees = rng.range(elevation_degrees[0], elevation_degrees[1]);
        let fill = rng.range(fill[0], fill[1]);
        let bounds = Aabb::of_points(points).unwrap_or(Aabb {
            min: Vec3::zeros(),
            max: Vec3::zeros(),
        });
        let radius = (0.5 * bounds.diagonal()).max(1e-3);
        let target = bounds.center() + rng.unit_vector() * (0.05 * radius * rng.unit());
        let (sa, ca) = azimuth_degrees.to_radians().sin_cos();
        let (se, ce) = elevation_degrees.to_radians().sin_cos();
        let toward = Vec3::new(ce * sa, se, ce * ca);
        let f = 0.5 * f64::from(size) / (0.5 * FIELD_OF_VIEW_DEGREES).to_radians().tan();
        let place = |distance: f64| {
            Camera::look_at(
                target + toward * distance,
                target,
                Vec3::y(),
                f,
                f,
                size,
                size,
            )
        };
        // Start outside the bounding sphere, then scale the distance to the wanted fill (the
        // extent is about inversely proportional to the distance); never inside the sphere.
        let mut distance = 3.0 * radius;
        let mut camera = place(distance)?;
        for _ in 0..3 {
            let extent = frame_extent(&camera, points);
            if !extent.is_finite() || extent <= 0.0 {
                break;
            }
            distance = (distance * extent / fill).max(1.1 * radius);
            camera = place(distance)?;
        }
        let ambient = rng.range(0.1, 0.25);
        let n_lights = 1 + rng.below(3) as usize;
        let total = rng.range(0.7, 1.1);
        let shares: Vec<f64> = (0..n_lights).map(|_| rng.range(0.3, 1.0)).collect();
        let sum: f64 = shares.iter().sum();
        let lights = shares
            .iter()
            .map(|s| {
                // Around the camera side: the viewing direction bent by a random unit vector.
                let dir = (toward + rng.unit_vector() * 0.9)
                    .try_normalize(1e-9)
                    .unwrap_or(toward);
                let p = target + dir * (distance * rng.range(1.0, 2.0));
                PointLight {
                    position: [p.x, p.y, p.z],
                    intensity: total * s / sum,
                }
            })
            .collect();
        let albedo = hsv(rng.unit(), rng.range(0.2, 0.8), rng.range(0.5, 0.95));
        Ok(Self {
            camera,
            record: ViewRecord {
                azimuth_degrees,
                elevation_degrees,
                distance,
                albedo,
                ambient,
                lights,
            },
        })
    }
}
