//! The pinhole camera: intrinsics, a rigid world-to-camera transform, projection and its Jacobian.

use std::path::Path;

use nalgebra::Matrix3;

use super::CameraError;
use crate::math::Vec3;

/// The Jacobian `d(u, v)/dp` of a projection: row 0 is `du/dp`, row 1 `dv/dp`, in pixels per
/// world unit.
pub type Jacobian = [[f64; 3]; 2];

/// Pinhole intrinsics and image size, in pixels (see the module docs for the pixel convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along `u`, in pixels (> 0).
    pub fx: f64,
    /// Focal length along `v`, in pixels (> 0).
    pub fy: f64,
    /// Principal point, column coordinate in pixels.
    pub cx: f64,
    /// Principal point, row coordinate in pixels.
    pub cy: f64,
    /// Image width in pixels (>= 1).
    pub width: u32,
    /// Image height in pixels (>= 1).
    pub height: u32,
}

/// The JSON form of a [`Camera`]:
/// `{"fx": .., "fy": .., "cx": .., "cy": .., "width": .., "height": .., "world_to_camera": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz], [0, 0, 0, 1]]}`
/// with the matrix given row by row, 3x4 or 4x4 (the last row then `[0, 0, 0, 1]`). Unknown
/// fields are refused. [`Camera`] serializes to this form with a 4x4 matrix.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// Focal length along `u`, pixels.
    pub fx: f64,
    /// Focal length along `v`, pixels.
    pub fy: f64,
    /// Principal point `u`, pixels.
    pub cx: f64,
    /// Principal point `v`, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// World-to-camera matrix `[R | t]`, row-major, 3 or 4 rows of 4 numbers.
    pub world_to_camera: Vec<Vec<f64>>,
}

/// A validated pinhole camera without distortion, in OpenCV's convention (module docs).
///
/// Invariants: all parameters finite, `fx, fy > 0`, `width, height >= 1`, `R` orthonormal within
/// 1e-6 with `det R > 0`. Built by [`Camera::new`], [`Camera::from_matrix`],
/// [`Camera::from_json_file`], [`Camera::look_at`], or deserialized (validated the same way).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "CameraFile", into = "CameraFile")]
pub struct Camera {
    intrinsics: Intrinsics,
    rotation: Matrix3<f64>,
    translation: Vec3,
}

impl Camera {
    /// A camera with world-to-camera rotation `rotation` and translation `translation`
    /// (`x_c = R p + t`). Checks the invariants of [`Camera`] and names the offending field.
    ///
    /// # Errors
    ///
    /// [`CameraError::NonFinite`] for a NaN or infinite intrinsic, rotation or translation entry,
    /// [`CameraError::NonPositive`] for `fx` or `fy <= 0`, [`CameraError::ZeroSize`] for a zero
    /// width or height, [`CameraError::NotRigid`] when `R` is not orthonormal within 1e-6 or
    /// `det R <= 0`.
    pub fn new(
        intrinsics: Intrinsics,
        rotation: Matrix3<f64>,
        translation: Vec3,
    ) -> Result<Self, CameraError> {
        let Intrinsics {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        } = intrinsics;
        for (field, value) in [("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)] {
            if !value.is_finite() {
                return Err(CameraError::NonFinite {
                    field: field.to_string(),
                    value,
                });
            }
        }
        for (field, value) in [("fx", fx), ("fy", fy)] {
            if value <= 0.0 {
                return Err(CameraError::NonPositive { field, value });
            }
        }
        for (field, value) in [("width", width), ("height", height)] {
            if value == 0 {
                return Err(CameraError::ZeroSize { field });
            }
        }
        for r in 0..3 {
            for c in 0..4 {
                let value = if c < 3 {
                    rotation[(r, c)]
                } else {
                    translation[r]
                };
                if !value.is_finite() {
                    return Err(CameraError::NonFinite {
                        field: format!("world_to_camera[{r}][{c}]"),
                        value,
                    });
                }
            }
        }
        let orthonormality_error = (rotation.transpose() * rotation - Matrix3::identity()).amax();
        let determinant = rotation.determinant();
        if orthonormality_error > 1e-6 || determinant <= 0.0 {
            return Err(CameraError::NotRigid {
                orthonormality_error,
                determinant,
            });
        }
        Ok(Self {
            intrinsics,
            rotation,
            translation,
        })
    }

    /// A camera from a row-major world-to-camera matrix of 3 rows (`[R | t]`) or 4 rows (the last
    /// `[0, 0, 0, 1]` within 1e-9), each of 4 numbers.
    ///
    /// # Errors
    ///
    /// [`CameraError::MatrixShape`] for a row count other than 3 or 4 or a row without 4 entries,
    /// [`CameraError::NonFinite`] or [`CameraError::BottomRow`] for a bad fourth row, and the errors
    /// of [`Camera::new`].
    pub fn from_matrix(intrinsics: Intrinsics, rows: &[Vec<f64>]) -> Result<Self, CameraError> {
        let shape_error = |row: usize, cols: usize| CameraError::MatrixShape {
            rows: rows.len(),
            row,
            cols,
        };
        if rows.len() != 3 && rows.len() != 4 {
            return Err(shape_error(rows.len(), 0));
        }
        if let Some((row, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != 4) {
            return Err(shape_error(row, r.len()));
        }
        if let Some(last) = rows.get(3) {
            let row = [last[0], last[1], last[2], last[3]];
            if let Some(c) = (0..4).find(|&c| !row[c].is_finite()) {
                return Err(CameraError::NonFinite {
                    field: format!("world_to_camera[3][{c}]"),
                    value: row[c],
                });
            }
            let expected = [0.0, 0.0, 0.0, 1.0];
            if (0..4).any(|c| (row[c] - expected[c]).abs() > 1e-9) {
                return Err(CameraError::BottomRow { row });
            }
        }
        let rotation = Matrix3::from_fn(|r, c| rows[r][c]);
        let translation = Vec3::new(rows[0][3], rows[1][3], rows[2][3]);
        Self::new(intrinsics, rotation, translation)
    }

    /// Reads and validates a camera from a JSON file of the form [`CameraFile`].
    ///
    /// # Errors
    ///
    /// [`CameraError::Io`] when the file cannot be read, [`CameraError::Json`] when it is not
    /// JSON of the form [`CameraFile`], and [`CameraError::InFile`] naming the file around the
    /// errors of [`Camera::from_json_str`] for invalid values, [`CameraError::TooLarge`] for an
    /// image side beyond [`Camera::MAX_FILE_SIDE`] and [`CameraError::OutOfRange`] for a finite
    /// value outside its range ([`Camera::check_ranges`]).
    pub fn from_json_file(path: &Path) -> Result<Self, CameraError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let in_file = |e: CameraError| match e {
            e @ (CameraError::Json { .. } | CameraError::Io { .. }) => e,
            e => CameraError::InFile {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        };
        let camera = Self::from_json_str(&text, path).map_err(in_file)?;
        for (field, value) in [("width", camera.width()), ("height", camera.height())] {
            if value > Self::MAX_FILE_SIDE {
                return Err(in_file(CameraError::TooLarge {
                    field,
                    value,
                    max: Self::MAX_FILE_SIDE,
                }));
            }
        }
        camera.check_ranges().map_err(in_file)?;
        Ok(camera)
    }

    /// Focal lengths a camera file may hold, as multiples of the image's larger side: fields of
    /// view from about 176 degrees down to about 0.006 degrees.
    pub const FOCAL_PER_SIDE: (f64, f64) = (1e-2, 1e4);

    /// The largest translation entry a camera file may hold (world units: the scene is metres or
    /// decimetres, this is a thousand kilometres and more).
    pub const MAX_TRANSLATION: f64 = 1e6;

    /// Checks that the camera's finite values are in the ranges of a usable camera, as
    /// [`Camera::from_json_file`] does: `fx`, `fy` within [`Camera::FOCAL_PER_SIDE`] of the
    /// larger image side, the principal point within one image size of the image, every
    /// translation entry within [`Camera::MAX_TRANSLATION`]. (The rotation is orthonormal
    /// within 1e-6 by construction.)
    ///
    /// # Errors
    ///
    /// [`CameraError::OutOfRange`] naming the first field outside its range.
    pub fn check_ranges(&self) -> Result<(), CameraError> {
        let k = &self.intrinsics;
        let side = f64::from(k.width.max(k.height));
        let (lo, hi) = Self::FOCAL_PER_SIDE;
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        let t = self.translation;
        let m = Self::MAX_TRANSLATION;
        let checks: [(String, f64, f64, f64, &'static str); 7] = [
            (
                "fx".into(),
                k.fx,
                lo * side,
                hi * side,
                "focal length, pixels: 0.01 to 10,000 times the image's larger side",
            ),
            (
                "fy".into(),
                k.fy,
                lo * side,
                hi * side,
                "focal length, pixels: 0.01 to 10,000 times the image's larger side",
            ),
            (
                "cx".into(),
                k.cx,
                -w,
                2.0 * w,
                "principal point, pixels: within one image width of the image",
            ),
            (
                "cy".into(),
                k.cy,
                -h,
                2.0 * h,
                "principal point, pixels: within one image height of the image",
            ),
            (
                "world_to_camera[0][3]".into(),
                t.x,
                -m,
                m,
                "translation, world units",
            ),
            (
                "world_to_camera[1][3]".into(),
                t.y,
                -m,
                m,
                "translation, world units",
            ),
            (
                "world_to_camera[2][3]".into(),
                t.z,
                -m,
                m,
                "translation, world units",
            ),
        ];
        for (field, value, min, max, why) in checks {
            if !(min..=max).contains(&value) {
                return Err(CameraError::OutOfRange {
                    field,
                    value,
                    min,
                    max,
                    why,
                });
            }
        }
        Ok(())
    }

    /// The largest image side a camera file may declare, pixels (as [`crate::camera::Mask::MAX_SIDE`]).
    pub const MAX_FILE_SIDE: u32 = 16384;

    /// Parses and validates a camera from JSON text; `path` only labels parse errors.
    ///
    /// # Errors
    ///
    /// [`CameraError::Json`] when the text is not JSON of the form [`CameraFile`], and the errors
    /// of [`Camera::from_matrix`] for invalid values.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self, CameraError> {
        let file: CameraFile = serde_json::from_str(text).map_err(|e| CameraError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::try_from(file)
    }

    /// A camera at `eye` looking at `target`, with `up` (world) pointing up in the image, the
    /// principal point at the image centre `((width - 1) / 2, (height - 1) / 2)`. For demos and
    /// tests.
    ///
    /// # Errors
    ///
    /// [`CameraError::DegenerateLookAt`] when `eye == target`, `up` is zero or parallel to the
    /// viewing direction or an input is not finite, and the errors of [`Camera::new`] for bad
    /// intrinsics.
    pub fn look_at(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fx: f64,
        fy: f64,
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        if !(finite(&eye) && finite(&target) && finite(&up)) {
            return Err(CameraError::DegenerateLookAt {
                reason: "eye, target and up must be finite",
            });
        }
        let forward = (target - eye)
            .try_normalize(0.0)
            .ok_or(CameraError::DegenerateLookAt {
                reason: "eye and target coincide",
            })?;
        let right = forward.cross(&up).try_normalize(1e-12 * up.norm()).ok_or(
            CameraError::DegenerateLookAt {
                reason: "up is zero or parallel to the viewing direction",
            },
        )?;
        let down = forward.cross(&right);
        let rotation =
            Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
        let intrinsics = Intrinsics {
            fx,
            fy,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
            width,
            height,
        };
        Self::new(intrinsics, rotation, -(rotation * eye))
    }

    /// The intrinsics and image size.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }
    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.intrinsics.width
    }
    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.intrinsics.height
    }
    /// The world-to-camera rotation `R`.
    pub fn rotation(&self) -> &Matrix3<f64> {
        &self.rotation
    }
    /// The world-to-camera translation `t`.
    pub fn translation(&self) -> Vec3 {
        self.translation
    }
    /// The camera centre in world coordinates, `-R^T t`.
    pub fn center(&self) -> Vec3 {
        -(self.rotation.transpose() * self.translation)
    }
    /// The 4x4 world-to-camera matrix, row-major.
    pub fn world_to_camera(&self) -> [[f64; 4]; 4] {
        let (r, t) = (&self.rotation, &self.translation);
        [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)], t.x],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)], t.y],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)], t.z],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }
    /// Camera coordinates `R p + t` of a world point.
    pub fn to_camera(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// The pixel coordinates `(u, v)` of world point `p`; `None` when `p` is not in front of the
    /// camera (`x_c.z <= 0`) or not finite. Points outside the image still project (check
    /// against the image size if needed). O(1).
    pub fn project(&self, p: Vec3) -> Option<(f64, f64)> {
        self.project_with_jacobian(p).map(|(uv, _)| uv)
    }

    /// [`Self::project`] and its exact Jacobian `d(u, v)/dp` (2x3, row `0` for `u`, row `1` for
    /// `v`): `du/dp = fx / z (R_0 - x / z R_2)`, `dv/dp = fy / z (R_1 - y / z R_2)` with
    /// `(x, y, z)` the camera coordinates and `R_k` the rows of `R`.
    pub fn project_with_jacobian(&self, p: Vec3) -> Option<((f64, f64), Jacobian)> {
        let c = self.to_camera(p);
        if !c.iter().all(|x| x.is_finite()) || c.z <= 0.0 {
            return None;
        }
        let k = &self.intrinsics;
        let (x, y) = (c.x / c.z, c.y / c.z);
        let uv = (k.fx * x + k.cx, k.fy * y + k.cy);
        if !uv.0.is_finite() || !uv.1.is_finite() {
            return None;
        }
        let r = &self.rotation;
        let row =
            |a: usize, s: f64, f: f64| [0, 1, 2].map(|j| f / c.z * (r[(a, j)] - s * r[(2, j)]));
        Some((uv, [row(0, x, k.fx), row(1, y, k.fy)]))
    }
}

impl TryFrom<CameraFile> for Camera {
    type Error = CameraError;
    fn try_from(f: CameraFile) -> Result<Self, CameraError> {
        let intrinsics = Intrinsics {
            fx: f.fx,
            fy: f.fy,
            cx: f.cx,
            cy: f.cy,
            width: f.width,
            height: f.height,
        };
        Self::from_matrix(intrinsics, &f.world_to_camera)
    }
}

impl From<Camera> for CameraFile {
    fn from(c: Camera) -> Self {
        let k = c.intrinsics;
        Self {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: k.width,
            height: k.height,
            world_to_camera: c.world_to_camera().iter().map(|r| r.to_vec()).collect(),
        }
    }
}
