//! The local frame of each patch: the matrix `T` that carries the decoder's local residuals and
//! normals to the world (`point = T r + posmap point`, `normal = normalize(T n)`).
//!
//! The frame of a valid pixel comes from its body face `(v1, v2, v3)`, the face's corners in stored
//! (counter-clockwise) order, at the given pose. Both conventions are right-handed
//! (`det T > 0`) on a non-degenerate face.

use nalgebra::Matrix3;

use crate::math::Vec3;
use crate::mesh::FaceId;
use crate::nets::scale::uv::posmap::check_body_positions;
use crate::nets::scale::UvRaster;
use crate::nets::NetsError;

/// How the local frame of a patch is built from its face `(v1, v2, v3)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameConvention {
    /// The paper's (SCALE supplementary S1.4): `e1 = (v2 - v1) / |v2 - v1|`,
    /// `e2 = (v3 - v1) / |v3 - v1|`, `e3 = normalize(e1 x e2)`, `T = [e1 e2 e3]` (columns). The
    /// columns are unit vectors; `e1` and `e2` are not orthogonal in general.
    #[default]
    UnitEdges,
    /// The official SCALE code's: `u = v2 - v1`, `v = v3 - v1`, `w = normalize(u x v) * s` with
    /// `s` the mean over all valid pixels of `(|u| + |v|) / 2`, `T = [u v w]` (columns, not unit).
    Official,
}

/// The edges `v2 - v1`, `v3 - v1` of `face` and their normalized cross product, or
/// [`NetsError::DegenerateFace`] when an edge or the normal is zero (or not finite).
fn face_axes(
    raster: &UvRaster,
    positions: &[Vec3],
    face: FaceId,
) -> Result<(Vec3, Vec3, Vec3), NetsError> {
    let [a, b, c] = raster.face_vertices(face);
    let (p1, p2, p3) = (positions[a.idx()], positions[b.idx()], positions[c.idx()]);
    let (e1, e2) = (p2 - p1, p3 - p1);
    let n = e1.cross(&e2);
    let usable = |x: f64| x > 0.0 && x.is_finite();
    if !(usable(e1.norm()) && usable(e2.norm()) && usable(n.norm())) {
        return Err(NetsError::DegenerateFace { face });
    }
    Ok((e1, e2, n.normalize()))
}

/// The frame of the convention on a face with axes `(e1, e2, n)` ([`face_axes`]), `scale` the
/// official convention's normal length.
fn frame_of(axes: &(Vec3, Vec3, Vec3), convention: FrameConvention, scale: f64) -> Matrix3<f64> {
    let (e1, e2, n) = axes;
    match convention {
        FrameConvention::Official => Matrix3::from_columns(&[*e1, *e2, *n * scale]),
        // e1 x e2 is n scaled by a positive factor, so normalize(e1 x e2) = n.
        _ => Matrix3::from_columns(&[e1.normalize(), e2.normalize(), *n]),
    }
}

/// The official convention's normal length: the mean over the valid pixels' faces of the mean of
/// their two edge lengths (0 without pixels).
fn official_scale(axes: &[(Vec3, Vec3, Vec3)]) -> f64 {
    if axes.is_empty() {
        return 0.0;
    }
    axes.iter()
        .map(|(u, v, _)| 0.5 * (u.norm() + v.norm()))
        .sum::<f64>()
        / axes.len() as f64
}

/// One local frame per valid pixel of `raster` (in [`UvRaster::pixels`] order), for the body at
/// `positions`.
///
/// # Errors
///
/// [`NetsError::VertexCount`] or [`NetsError::NonFinitePosition`] as [`UvRaster::posmap`];
/// [`NetsError::DegenerateFace`] naming the first pixel's face with a zero edge or a zero normal.
pub fn pixel_frames(
    raster: &UvRaster,
    positions: &[Vec3],
    convention: FrameConvention,
) -> Result<Vec<Matrix3<f64>>, NetsError> {
    let faces: Vec<FaceId> = raster.pixels().iter().map(|px| px.face).collect();
    face_frames(raster, positions, &faces, convention)
}

/// The local frame of each of `faces` of the layout's body at `positions`, as a pixel on that
/// face gets it ([`pixel_frames`]; the official convention's normal length is still the pixels'
/// mean, so a face has one frame whichever pixel or point it is under).
///
/// # Errors
///
/// As [`pixel_frames`], [`NetsError::DegenerateFace`] naming the first degenerate face of the
/// pixels or of `faces`.
pub fn face_frames(
    raster: &UvRaster,
    positions: &[Vec3],
    faces: &[FaceId],
    convention: FrameConvention,
) -> Result<Vec<Matrix3<f64>>, NetsError> {
    check_body_positions(positions, raster.n_vertices())?;
    let scale = match convention {
        FrameConvention::Official => {
            let pixels = raster
                .pixels()
                .iter()
                .map(|px| face_axes(raster, positions, px.face))
                .collect::<Result<Vec<_>, _>>()?;
            official_scale(&pixels)
        }
        _ => 0.0,
    };
    faces
        .iter()
        .map(|&f| {
            Ok(frame_of(
                &face_axes(raster, positions, f)?,
                convention,
                scale,
            ))
        })
        .collect()
}
