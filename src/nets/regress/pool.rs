//! Projection and feature pooling (seed Eq. 2): every line vertex projected with its image's
//! pinhole camera (OpenCV's convention, [`crate::camera`]) into every feature map, the maps
//! sampled bilinearly there, and the samples concatenated after the vertex's `xyz`. Differentiable
//! with respect to the vertex positions (and the maps).
//!
//! A feature map of `h x w` covers the image of `H x W` pixels: pixel centre `u` of the image is
//! at `(u + 1/2) w / W - 1/2` on the map (PyTorch's `grid_sample` with `align_corners = False` on
//! `2 (u + 1/2) / W - 1`); samples outside the map are zero.

use candle_core::{Device, Tensor, D};

use super::error::RegressError;
use crate::camera::Camera;

/// The smallest camera depth a vertex is projected at (closer vertices, or behind the camera,
/// are clamped to it and land far outside the image, where the features are zero).
pub const MIN_DEPTH: f64 = 1e-6;

/// The cameras of a batch of images as tensors (f32).
#[derive(Clone, Debug)]
pub struct CameraBatch {
    /// `(fx, fy)` per image `[B, 1, 2]`.
    pub focal: Tensor,
    /// `(cx, cy)` per image `[B, 1, 2]`.
    pub principal: Tensor,
    /// World-to-camera rotations, transposed, `[B, 3, 3]` (`x_c = p R^T + t` on rows).
    pub rotation_t: Tensor,
    /// World-to-camera translations `[B, 1, 3]`.
    pub translation: Tensor,
    /// Image `(height, width)`, pixels.
    pub image: (usize, usize),
}

impl CameraBatch {
    /// The cameras of `images` images of `image` `(height, width)` pixels, one per image.
    ///
    /// # Errors
    /// [`RegressError::CameraCount`] when `cameras` is not one per image,
    /// [`RegressError::Camera`] when a camera's image size differs from `image`.
    pub fn new(
        cameras: &[Camera],
        images: usize,
        image: (usize, usize),
    ) -> Result<Self, RegressError> {
        if cameras.len() != images {
            return Err(RegressError::CameraCount {
                images,
                cameras: cameras.len(),
            });
        }
        let b = cameras.len();
        let (mut focal, mut principal) = (Vec::with_capacity(2 * b), Vec::with_capacity(2 * b));
        let (mut rot, mut trans) = (Vec::with_capacity(9 * b), Vec::with_capacity(3 * b));
        for (index, c) in cameras.iter().enumerate() {
            let (h, w) = (c.height() as usize, c.width() as usize);
            if (h, w) != image {
                return Err(RegressError::Camera {
                    index,
                    why: format!(
                        "it is for {w}x{h} images, the network takes {}x{}",
                        image.1, image.0
                    ),
                });
            }
            let k = c.intrinsics();
            focal.extend([k.fx as f32, k.fy as f32]);
            principal.extend([k.cx as f32, k.cy as f32]);
            let r = c.rotation();
            // Row j of R^T is column j of R.
            for row in 0..3 {
                for col in 0..3 {
                    rot.push(r[(col, row)] as f32);
                }
            }
            let t = c.translation();
            trans.extend([t.x as f32, t.y as f32, t.z as f32]);
        }
        let cpu = &Device::Cpu;
        Ok(Self {
            focal: Tensor::from_vec(focal, (b, 1, 2), cpu)?,
            principal: Tensor::from_vec(principal, (b, 1, 2), cpu)?,
            rotation_t: Tensor::from_vec(rot, (b, 3, 3), cpu)?,
            translation: Tensor::from_vec(trans, (b, 1, 3), cpu)?,
            image,
        })
    }

    /// The pixel coordinates `(u, v)` `[B, N, 2]` of the points `[B, N, 3]`.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `points` is not `[B, N, 3]` for this batch.
    pub fn project(&self, points: &Tensor) -> Result<Tensor, RegressError> {
        let xc = points
            .matmul(&self.rotation_t)?
            .broadcast_add(&self.translation)?;
        let z = xc.narrow(D::Minus1, 2, 1)?.maximum(MIN_DEPTH)?;
        let xy = xc.narrow(D::Minus1, 0, 2)?.broadcast_div(&z)?;
        Ok(xy
            .broadcast_mul(&self.focal)?
            .broadcast_add(&self.principal)?)
    }
}

/// Bilinear samples `[B, N, C]` of `map` `[B, C, h, w]` at the image pixels `uv` `[B, N, 2]` of
/// an image of `image` `(height, width)` (zero outside the map).
///
/// # Errors
/// [`RegressError::Nets`] when the shapes do not fit.
pub fn sample_bilinear(
    map: &Tensor,
    uv: &Tensor,
    image: (usize, usize),
) -> Result<Tensor, RegressError> {
    let (b, c, h, w) = map.dims4()?;
    let (bu, n, _) = uv.dims3()?;
    if bu != b {
        return Err(crate::nets::NetsError::Shape {
            what: "pixel coordinates of the feature map's batch".into(),
            expected: vec![b, n, 2],
            got: uv.dims().to_vec(),
        }
        .into());
    }
    // Map coordinates, differentiable.
    let scale = Tensor::from_vec(
        vec![w as f32 / image.1 as f32, h as f32 / image.0 as f32],
        (1, 1, 2),
        &Device::Cpu,
    )?;
    let g = ((uv + 0.5)?.broadcast_mul(&scale)? - 0.5)?;
    let g0 = g.detach().floor()?;
    let frac = (&g - &g0)?;
    // Corner indices and validity, from the detached floors.
    let floors = g0.flatten_all()?.to_vec1::<f32>()?;
    let mut index = Vec::with_capacity(4 * b * n);
    let mut valid = Vec::with_capacity(4 * b * n);
    for (k, xy) in floors.chunks_exact(2).enumerate() {
        let base = (k / n) * h * w;
        for (dy, dx) in [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)] {
            let (x, y) = (f64::from(xy[0]) + dx, f64::from(xy[1]) + dy);
            let inside = x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64;
            index.push(if inside {
                (base + y as usize * w + x as usize) as u32
            } else {
                0
            });
            valid.push(if inside { 1f32 } else { 0.0 });
        }
    }
    let cpu = &Device::Cpu;
    let index = Tensor::from_vec(index, 4 * b * n, cpu)?;
    let valid = Tensor::from_vec(valid, (b, n, 4), cpu)?;
    let fx = frac.narrow(D::Minus1, 0, 1)?;
    let fy = frac.narrow(D::Minus1, 1, 1)?;
    let (gx, gy) = ((1.0 - &fx)?, (1.0 - &fy)?);
    let weights = Tensor::cat(
        &[(&gx * &gy)?, (&fx * &gy)?, (&gx * &fy)?, (&fx * &fy)?],
        D::Minus1,
    )?
    .mul(&valid)?;
    let rows = map.permute((0, 2, 3, 1))?.reshape((b * h * w, c))?;
    let corners = rows.index_select(&index, 0)?.reshape((b, n, 4, c))?;
    Ok(corners.broadcast_mul(&weights.unsqueeze(3)?)?.sum(2)?)
}

/// `Z = [x, φ(X_1, Π(x, C)), ..., φ(X_k, Π(x, C))]` (Eq. 2): `[B, N, 3 + Σ C_i]` for the
/// vertices `points` `[B, N, 3]`, the cameras and the feature maps `[B, C_i, h_i, w_i]`.
///
/// # Errors
/// [`RegressError::Nets`] when the shapes do not fit.
pub fn pool_features(
    points: &Tensor,
    cameras: &CameraBatch,
    maps: &[Tensor],
) -> Result<Tensor, RegressError> {
    let uv = cameras.project(points)?;
    let mut parts = Vec::with_capacity(maps.len() + 1);
    parts.push(points.clone());
    for m in maps {
        parts.push(sample_bilinear(m, &uv, cameras.image)?);
    }
    Ok(Tensor::cat(&parts, D::Minus1)?)
}
