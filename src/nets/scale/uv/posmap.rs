//! The UV positional map: the body at a pose, rasterized in its UV layout.
//!
//! **Pixel convention** (stated once here, used by every part of `nets`): an `R x R` image, row-major,
//! pixel `(row, col)` has its centre at
//!
//! `u = (col + 0.5) / R`, `v = 1 - (row + 0.5) / R`,
//!
//! so image row 0 is at the top and `v` points up, as in OBJ textures. A pixel is *valid* when its
//! centre lies in (or on the boundary of) the UV triangle of some body face; when several contain it
//! (shared edges, overlapping islands) the lowest face id wins. [`UvRaster`] finds the face and the
//! barycentric coordinates of every valid pixel once; [`UvRaster::posmap`] then interpolates any pose
//! of the body with them. The network's per-patch coordinates ([`UvRaster::uv_coords`]) follow the
//! official SCALE code instead: `(row, col) / (R - 1)`, row first.

use crate::math::{first_non_finite, Vec3};
use crate::mesh::{FaceId, VertexId};
use crate::nets::scale::uv::locator::{barycentric, UvLocator};
use crate::nets::scale::UvLayout;
use crate::nets::NetsError;

/// Smallest positional-map resolution (the UNet halves it five times).
pub const MIN_RESOLUTION: usize = 32;
/// Largest positional-map resolution.
pub const MAX_RESOLUTION: usize = 512;

/// A valid pixel of the UV map: its place, the body face under its centre and the centre's
/// barycentric coordinates on that face (corner order as stored, each in `[0, 1]`, summing to 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvPixel {
    /// Image row (0 at the top).
    pub row: usize,
    /// Image column.
    pub col: usize,
    /// The body face whose UV triangle contains the pixel centre.
    pub face: FaceId,
    /// Barycentric coordinates of the centre on the face.
    pub bary: [f64; 3],
}

/// The body at one pose rasterized in UV: the UNet's input image and the per-patch body points.
#[derive(Clone, Debug, PartialEq)]
pub struct PosMap {
    /// The image side `R`.
    pub resolution: usize,
    /// `R * R` positions, row-major; zero outside the valid pixels.
    pub image: Vec<[f32; 3]>,
    /// The position of each valid pixel, in [`UvRaster::pixels`] order (full precision).
    pub points: Vec<Vec3>,
}

/// The valid pixels of a UV layout at one resolution (see the module docs for the convention).
#[derive(Clone, Debug, PartialEq)]
pub struct UvRaster {
    resolution: usize,
    pixels: Vec<UvPixel>,
    triangles: Vec<[VertexId; 3]>,
    n_vertices: usize,
    locator: UvLocator,
    face_chart: Vec<u32>,
}

/// The pixel indices `i < r` whose centre coordinate `(i + 0.5) / r` lies in `[lo, hi]`.
fn centre_range(lo: f64, hi: f64, r: usize) -> std::ops::Range<usize> {
    let first = (lo * r as f64 - 0.5).ceil().max(0.0);
    let last = (hi * r as f64 - 0.5).floor().min(r as f64 - 1.0);
    // Empty when `last < first`; the float-to-int casts saturate.
    first as usize..(last + 1.0).max(first) as usize
}

/// Checks body positions against the layout's vertex count and for finiteness.
pub(crate) fn check_body_positions(positions: &[Vec3], n_vertices: usize) -> Result<(), NetsError> {
    if positions.len() != n_vertices {
        return Err(NetsError::VertexCount {
            expected: n_vertices,
            got: positions.len(),
        });
    }
    if let Some((i, axis)) = first_non_finite(positions) {
        return Err(NetsError::NonFinitePosition {
            vertex: VertexId::from_idx(i),
            axis,
        });
    }
    Ok(())
}

impl UvRaster {
    /// Rasterizes `layout` at `resolution x resolution` pixel centres.
    ///
    /// Each face visits only the pixels whose centres fall in its UV bounding box, so the cost is
    /// O(faces + pixels covered): a few milliseconds for the bundled body at 128 (release build).
    ///
    /// # Errors
    ///
    /// [`NetsError::Resolution`] unless `resolution` is a power of two in
    /// [`MIN_RESOLUTION`]`..=`[`MAX_RESOLUTION`].
    pub fn new(layout: &UvLayout, resolution: usize) -> Result<Self, NetsError> {
        if !resolution.is_power_of_two() || !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution)
        {
            return Err(NetsError::Resolution(resolution));
        }
        let r = resolution;
        let mut hit: Vec<Option<(FaceId, [f64; 3])>> = vec![None; r * r];
        for (f, t) in layout.corner_uvs().iter().enumerate() {
            let (mut lo, mut hi) = (t[0], t[0]);
            for c in &t[1..] {
                lo = [lo[0].min(c[0]), lo[1].min(c[1])];
                hi = [hi[0].max(c[0]), hi[1].max(c[1])];
            }
            // v = 1 - (row + 0.5) / R, so the rows are the centres of 1 - v in [1 - hi, 1 - lo].
            for row in centre_range(1.0 - hi[1], 1.0 - lo[1], r) {
                let v = 1.0 - (row as f64 + 0.5) / r as f64;
                for col in centre_range(lo[0], hi[0], r) {
                    let slot = &mut hit[row * r + col];
                    if slot.is_some() {
                        continue; // a lower face id holds it
                    }
                    let u = (col as f64 + 0.5) / r as f64;
                    if let Some(bary) = barycentric(t, [u, v]) {
                        *slot = Some((FaceId::from_idx(f), bary));
                    }
                }
            }
        }
        let pixels = hit
            .into_iter()
            .enumerate()
            .filter_map(|(i, h)| {
                h.map(|(face, bary)| UvPixel {
                    row: i / r,
                    col: i % r,
                    face,
                    bary,
                })
            })
            .collect();
        Ok(Self {
            resolution,
            pixels,
            triangles: layout.triangles().to_vec(),
            n_vertices: layout.n_vertices(),
            locator: UvLocator::new(layout),
            face_chart: layout.charts(),
        })
    }

    /// The chart (UV island, [`UvLayout::charts`]) of `face`.
    ///
    /// # Panics
    ///
    /// When `face` is not a face of the layout's body.
    pub fn chart(&self, face: FaceId) -> u32 {
        self.face_chart[face.idx()]
    }

    /// The image side `R`.
    pub fn resolution(&self) -> usize {
        self.resolution
    }

    /// The valid pixels, row-major.
    pub fn pixels(&self) -> &[UvPixel] {
        &self.pixels
    }

    /// Number of valid pixels: the number of patches `K`.
    pub fn n_patches(&self) -> usize {
        self.pixels.len()
    }

    /// Number of vertices of the layout's body.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// The corners of `face` of the layout's body, in stored order.
    ///
    /// # Panics
    ///
    /// When `face` is not a face of the layout's body.
    pub fn face_vertices(&self, face: FaceId) -> [VertexId; 3] {
        self.triangles[face.idx()]
    }

    /// The flat image index `row * R + col` of each valid pixel.
    pub fn flat_indices(&self) -> Vec<usize> {
        let r = self.resolution;
        self.pixels.iter().map(|p| p.row * r + p.col).collect()
    }

    /// The decoder's per-patch UV input, `(row, col) / (R - 1)` of each valid pixel (row first, as
    /// the official SCALE code).
    pub fn uv_coords(&self) -> Vec<[f32; 2]> {
        let d = (self.resolution - 1) as f64;
        self.pixels
            .iter()
            .map(|p| [(p.row as f64 / d) as f32, (p.col as f64 / d) as f32])
            .collect()
    }

    /// The UV point at position `(p, q)` of patch `k`'s pixel square: `p` runs down the image rows
    /// and `q` along the columns (row first, as [`UvRaster::uv_coords`]), `(0.5, 0.5)` is the pixel
    /// centre and `[0, 1]^2` the whole pixel, so `u = (col + q) / R`, `v = 1 - (row + p) / R`.
    ///
    /// # Panics
    ///
    /// When `k` is not a valid pixel's index.
    pub fn patch_uv(&self, k: usize, pq: [f32; 2]) -> [f64; 2] {
        let px = &self.pixels[k];
        let r = self.resolution as f64;
        [
            (px.col as f64 + f64::from(pq[1])) / r,
            1.0 - (px.row as f64 + f64::from(pq[0])) / r,
        ]
    }

    /// The body face and barycentric coordinates under position `pq` of patch `k` (see
    /// [`UvRaster::patch_uv`]): the face whose UV triangle holds that point, as a pixel centre's
    /// face is found, or where no triangle does (the square reaches past a UV island's border) the
    /// nearest point of the layout in UV. At the centre it is the pixel's own face and point.
    ///
    /// # Panics
    ///
    /// When `k` is not a valid pixel's index.
    pub fn surface_point(&self, k: usize, pq: [f32; 2]) -> (FaceId, [f64; 3]) {
        let px = &self.pixels[k];
        self.locator
            .locate(self.patch_uv(k, pq))
            .unwrap_or((px.face, px.bary))
    }

    /// The body point at `(face, bary)` for the body at `positions` (one per layout vertex).
    ///
    /// # Panics
    ///
    /// When `face` is not a layout face or `positions` is shorter than the layout's vertices.
    pub fn interpolate(&self, positions: &[Vec3], (face, bary): (FaceId, [f64; 3])) -> Vec3 {
        let [a, b, c] = self.triangles[face.idx()];
        positions[a.idx()] * bary[0] + positions[b.idx()] * bary[1] + positions[c.idx()] * bary[2]
    }

    /// The positional map of the body at `positions` (one per body vertex, as the layout's body).
    ///
    /// # Errors
    ///
    /// [`NetsError::VertexCount`] when `positions` is not one per body vertex;
    /// [`NetsError::NonFinitePosition`] naming the first vertex with a NaN or infinite coordinate.
    pub fn posmap(&self, positions: &[Vec3]) -> Result<PosMap, NetsError> {
        check_body_positions(positions, self.n_vertices)?;
        let r = self.resolution;
        let mut image = vec![[0f32; 3]; r * r];
        let points: Vec<Vec3> = self
            .pixels
            .iter()
            .map(|px| {
                let p = self.interpolate(positions, (px.face, px.bary));
                image[px.row * r + px.col] = [p.x as f32, p.y as f32, p.z as f32];
                p
            })
            .collect();
        Ok(PosMap {
            resolution: r,
            image,
            points,
        })
    }
}
