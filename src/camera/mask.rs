//! Binary silhouette masks.

use std::path::Path;

use super::{Camera, CameraError, Grid};

/// A binary image on the pixel [`Grid`]: `true` for foreground (the silhouette).
pub type Mask = Grid<bool>;

impl Mask {
    /// A mask from row-major pixels.
    ///
    /// # Errors
    ///
    /// [`CameraError::ZeroSize`] when `width` or `height` is 0, [`CameraError::MaskData`] unless
    /// `pixels` holds `width * height` entries.
    pub fn new(width: u32, height: u32, pixels: Vec<bool>) -> Result<Self, CameraError> {
        if width == 0 {
            return Err(CameraError::ZeroSize { field: "width" });
        }
        if height == 0 {
            return Err(CameraError::ZeroSize { field: "height" });
        }
        let expected = width as usize * height as usize;
        if pixels.len() != expected {
            return Err(CameraError::MaskData {
                expected,
                got: pixels.len(),
            });
        }
        Ok(Self {
            width,
            height,
            values: pixels,
        })
    }

    /// A mask whose pixel `(i, j)` is `foreground(i, j)`.
    ///
    /// # Errors
    ///
    /// [`CameraError::ZeroSize`] when `width` or `height` is 0.
    pub fn from_fn(
        width: u32,
        height: u32,
        mut foreground: impl FnMut(u32, u32) -> bool,
    ) -> Result<Self, CameraError> {
        let pixels = (0..height)
            .flat_map(|j| (0..width).map(move |i| (i, j)))
            .map(|(i, j)| foreground(i, j))
            .collect();
        Self::new(width, height, pixels)
    }

    /// Reads a PNG of any colour type and bit depth. Foreground rule, on values scaled to
    /// `[0, 1]`:
    /// - if the image has an alpha channel and some pixel has alpha < 0.5 (a cut-out), a pixel is
    ///   foreground when its **alpha > 0.5**, whatever its colour;
    /// - otherwise (no alpha, or alpha everywhere >= 0.5) it is foreground when its **luminance
    ///   exceeds 0.5**, with the Rec. 709 weights `0.2126 R + 0.7152 G + 0.0722 B` applied to the
    ///   stored (gamma-encoded) values, as the `image` crate computes luma: white on black.
    ///
    /// # Errors
    ///
    /// [`CameraError::Io`] when the file cannot be read, [`CameraError::Png`] when it is not a
    /// decodable PNG or its header declares a side beyond [`Mask::MAX_SIDE`] (checked before
    /// decoding), [`CameraError::ZeroSize`] for an image without pixels.
    pub fn from_png(path: &Path) -> Result<Self, CameraError> {
        Self::from_png_sized(path, None)
    }

    /// The largest side of a mask read from a PNG, pixels.
    pub const MAX_SIDE: u32 = 16384;

    /// [`Self::from_png`], the header's size compared with `expected` (when given) before the
    /// pixels are decoded.
    fn from_png_sized(path: &Path, expected: Option<(u32, u32)>) -> Result<Self, CameraError> {
        let png_error = |message: String| CameraError::Png {
            path: path.to_path_buf(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let (w, h) =
            image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::Png)
                .into_dimensions()
                .map_err(|e| png_error(e.to_string()))?;
        match expected {
            Some((camera_width, camera_height)) if (w, h) != (camera_width, camera_height) => {
                return Err(CameraError::MaskSize {
                    mask_width: w,
                    mask_height: h,
                    camera_width,
                    camera_height,
                })
            }
            _ if w > Self::MAX_SIDE || h > Self::MAX_SIDE => {
                return Err(png_error(format!(
                    "the mask is {w}x{h} pixels, more than {} on a side",
                    Self::MAX_SIDE
                )))
            }
            _ => {}
        }
        let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .map_err(|e| png_error(e.to_string()))?;
        let has_alpha = image.color().has_alpha();
        let luma_alpha = image.to_luma_alpha32f();
        let cut_out = has_alpha && luma_alpha.pixels().any(|p| p.0[1] < 0.5);
        let pixels = luma_alpha
            .pixels()
            .map(|p| if cut_out { p.0[1] > 0.5 } else { p.0[0] > 0.5 })
            .collect();
        Self::new(luma_alpha.width(), luma_alpha.height(), pixels)
    }

    /// [`Self::from_png`], then [`Self::check_camera`].
    ///
    /// # Errors
    ///
    /// Those of [`Self::from_png`], and [`CameraError::MaskSize`] when the size its header
    /// declares differs from the camera's (checked before decoding).
    pub fn from_png_for_camera(path: &Path, camera: &Camera) -> Result<Self, CameraError> {
        let mask = Self::from_png_sized(path, Some((camera.width(), camera.height())))?;
        mask.check_camera(camera)?;
        Ok(mask)
    }

    /// Checks that the mask has the camera's image size.
    ///
    /// # Errors
    ///
    /// [`CameraError::MaskSize`] unless the mask has the camera's image size.
    pub fn check_camera(&self, camera: &Camera) -> Result<(), CameraError> {
        if (self.width, self.height) == (camera.width(), camera.height()) {
            Ok(())
        } else {
            Err(CameraError::MaskSize {
                mask_width: self.width,
                mask_height: self.height,
                camera_width: camera.width(),
                camera_height: camera.height(),
            })
        }
    }

    /// Number of foreground pixels.
    pub fn count_foreground(&self) -> usize {
        self.values.iter().filter(|&&p| p).count()
    }
}
