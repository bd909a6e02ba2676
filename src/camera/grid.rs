//! The row-major pixel grid that masks and distance fields share.

/// Values on the pixel grid of an image, row-major: the value of pixel `(i, j)` (column `i`, row
/// `j`, row 0 at the top) at index `j * width + i`, belonging to the pixel centre `(u, v) = (i, j)`
/// (module docs). At least 1x1. [`super::Mask`] is a grid of `bool`, [`super::DistanceField`] one
/// of `f64`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grid<T> {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) values: Vec<T>,
}

impl<T: Copy> Grid<T> {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The value at pixel `(i, j)`; `None` outside the image.
    pub fn get(&self, i: u32, j: u32) -> Option<T> {
        (i < self.width && j < self.height)
            .then(|| self.values[j as usize * self.width as usize + i as usize])
    }
    /// The values, row-major.
    pub fn as_slice(&self) -> &[T] {
        &self.values
    }
}
