//! Errors of cameras, masks and distance fields.

use std::path::PathBuf;

/// What is wrong with a camera, a mask or a distance-field query.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// A camera file whose values are unusable ([`crate::camera::Camera::from_json_file`]): the
    /// file, then what is wrong with its values.
    #[error("{path}: {source}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: Box<CameraError>,
    },
    /// A camera file's value that is finite but outside the range a usable camera has
    /// ([`crate::camera::Camera::check_ranges`]).
    #[error("camera field {field} = {value:e} is outside {min:e}..={max:e} ({why})")]
    OutOfRange {
        /// The field, e.g. `fx` or `world_to_camera[2][3]`.
        field: String,
        /// Its value.
        value: f64,
        /// The smallest accepted.
        min: f64,
        /// The largest accepted.
        max: f64,
        /// What the range stands for.
        why: &'static str,
    },
    /// A camera placed where it cannot see what it is used with (inside the body, the garment
    /// behind it).
    #[error("camera field {field}: {why}")]
    Placement {
        /// The field (`world_to_camera`).
        field: &'static str,
        /// What is wrong, with the values.
        why: String,
    },
    /// An image side beyond the largest a camera file may declare.
    #[error("camera field {field} = {value} is more than {max} pixels")]
    TooLarge {
        /// The field (`width` or `height`).
        field: &'static str,
        /// Its value.
        value: u32,
        /// The largest accepted.
        max: u32,
    },
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A camera file is not JSON of the expected shape (message from serde_json, with line and
    /// column).
    #[error("{path}: {}", crate::names::shortened_in(message))]
    Json {
        /// The file (empty for in-memory text).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A camera parameter is NaN or infinite.
    #[error("camera field {field} is not finite ({value})")]
    NonFinite {
        /// The field, e.g. `fx` or `world_to_camera[1][3]`.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A focal length that is not positive.
    #[error("camera field {field} must be positive, got {value}")]
    NonPositive {
        /// `fx` or `fy`.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// An image dimension that is zero.
    #[error("{field} must be at least 1 pixel")]
    ZeroSize {
        /// `width` or `height`.
        field: &'static str,
    },
    /// The extrinsic matrix is neither 3x4 nor 4x4.
    #[error(
        "world_to_camera must have 3 or 4 rows of 4 numbers; got {rows} rows, row {row} has {cols}"
    )]
    MatrixShape {
        /// Number of rows given.
        rows: usize,
        /// The first offending row (0-based; equals `rows` when the row count is wrong).
        row: usize,
        /// Its number of entries.
        cols: usize,
    },
    /// The last row of a 4x4 extrinsic matrix is not `[0, 0, 0, 1]` (within 1e-9).
    #[error("world_to_camera[3] must be [0, 0, 0, 1], got {row:?}")]
    BottomRow {
        /// The row given.
        row: [f64; 4],
    },
    /// The rotation part of the extrinsic matrix is not a rotation: `R^T R` differs from the
    /// identity by more than 1e-6 in some entry, or `det R < 0` (a reflection).
    #[error("world_to_camera rotation part is not a rotation: max |R^T R - I| = {orthonormality_error:e}, det R = {determinant}")]
    NotRigid {
        /// Largest entry of `|R^T R - I|`.
        orthonormality_error: f64,
        /// `det R`.
        determinant: f64,
    },
    /// [`crate::camera::Camera::look_at`] cannot build a frame.
    #[error("look_at: {reason}")]
    DegenerateLookAt {
        /// Why: eye equals target, up parallel to the viewing direction, or a non-finite input.
        reason: &'static str,
    },
    /// A PNG could not be decoded.
    #[error("{path}: {}", crate::names::shortened_in(message))]
    Png {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// Mask pixel data of the wrong length.
    #[error("mask data has {got} pixels, expected {expected} (width x height)")]
    MaskData {
        /// width x height.
        expected: usize,
        /// Pixels given.
        got: usize,
    },
    /// A mask whose size differs from the camera image it is paired with.
    #[error("mask is {mask_width}x{mask_height} pixels but the camera image is {camera_width}x{camera_height}")]
    MaskSize {
        /// Mask width.
        mask_width: u32,
        /// Mask height.
        mask_height: u32,
        /// Camera image width.
        camera_width: u32,
        /// Camera image height.
        camera_height: u32,
    },
    /// A distance transform to a pixel class the mask does not have (all background or all
    /// foreground): the distance would be infinite everywhere.
    #[error("the mask has no {class} pixel to measure distances to")]
    NoPixels {
        /// `foreground` or `background`.
        class: &'static str,
    },
    /// A distance field sampled at a non-finite position.
    #[error("distance field sampled at a non-finite position ({u}, {v})")]
    NonFiniteSample {
        /// Column coordinate.
        u: f64,
        /// Row coordinate.
        v: f64,
    },
}
