//! A pinhole camera, binary silhouette masks and their Euclidean distance transforms: what a
//! silhouette term needs to compare a projected mesh with a segmented photograph.
//!
//! ## Conventions (OpenCV's)
//! - **Camera frame**: x right, y down, z forward (the camera looks down +z). A world point `p`
//!   has camera coordinates `x_c = R p + t`, with `[R | t]` the *world-to-camera* matrix.
//! - **Projection**: `u = fx * x_c.x / x_c.z + cx`, `v = fy * x_c.y / x_c.z + cy`, in pixels; `u`
//!   grows to the right (image column), `v` downward (image row). No lens distortion.
//! - **Pixels**: pixel `(i, j)` is column `i`, row `j` (row 0 at the top of the PNG); its *centre*
//!   is at `(u, v) = (i, j)` and it covers `[i - 1/2, i + 1/2) x [j - 1/2, j + 1/2)`. The image
//!   spans `u` in `[-1/2, width - 1/2)`; its centre is `((width - 1) / 2, (height - 1) / 2)`.
//!   Masks and distance fields are stored row-major: pixel `(i, j)` at index `j * width + i`.
//! - **Distances** are in pixels, measured between pixel centres.

mod distance;
mod error;
mod grid;
mod mask;
mod pinhole;

pub use distance::DistanceField;
pub use error::CameraError;
pub use grid::Grid;
pub use mask::Mask;
pub use pinhole::{Camera, CameraFile, Intrinsics, Jacobian};
