//! Linear blend and dual-quaternion skinning.

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, UnitQuaternion};
use rayon::prelude::*;

use super::error::AnimError;
use super::pose::Pose;
use super::rig::Rig;
use super::weights::SkinWeights;
use crate::math::Vec3;
use crate::mesh::TriMesh;

/// How bone transforms are blended at a vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SkinningMethod {
    /// Linear blend skinning: `v' = sum_b w_b S(b) v`. Exact for rigid parts; shrinks ("candy
    /// wrapper") at strongly twisted joints.
    #[default]
    Linear,
    /// Dual-quaternion skinning (Kavan et al. 2007): blends unit dual quaternions, each flipped
    /// into the hemisphere of the vertex's largest influence (antipodality fix), then normalises.
    /// Volume-preserving at twisted joints; equals LBS where one bone acts alone.
    DualQuaternion,
}

/// Skins `positions` (the rest shape, body frame) with per-bone skinning transforms `S(b)`
/// ([`Pose::skinning_transforms`]). Parallel over vertices; O(V * influences).
///
/// # Errors
///
/// [`AnimError::LengthMismatch`] unless `weights` has one entry per position and one bone per
/// transform, [`AnimError::NonFinite`] for a skinned vertex with a NaN or infinite coordinate.
pub fn skin_positions(
    positions: &[Vec3],
    weights: &SkinWeights,
    transforms: &[Isometry3<f64>],
    method: SkinningMethod,
) -> Result<Vec<Vec3>, AnimError> {
    if positions.len() != weights.n_vertices() {
        return Err(AnimError::LengthMismatch {
            what: "skin weights (vertices)",
            expected: positions.len(),
            got: weights.n_vertices(),
        });
    }
    check_bones(weights, transforms)?;
    let out: Vec<Vec3> = match method {
        SkinningMethod::Linear => {
            let mats = bone_matrices(transforms);
            positions
                .par_iter()
                .enumerate()
                .map(|(v, p)| {
                    let (m, t) = linear_blend(&mats, weights, v);
                    m * p + t
                })
                .collect()
        }
        SkinningMethod::DualQuaternion => {
            // (real, dual) with dual = 1/2 t * real.
            let dqs: Vec<(Quaternion<f64>, Quaternion<f64>)> = transforms
                .iter()
                .map(|t| {
                    let r = *t.rotation.quaternion();
                    let tq = Quaternion::from_imag(t.translation.vector);
                    (r, tq * r * 0.5)
                })
                .collect();
            positions
                .par_iter()
                .enumerate()
                .map(|(v, p)| {
                    let mut real = Quaternion::new(0.0, 0.0, 0.0, 0.0);
                    let mut dual = Quaternion::new(0.0, 0.0, 0.0, 0.0);
                    let mut pivot: Option<Quaternion<f64>> = None;
                    for (b, w) in weights.influences(v) {
                        let (r, d) = dqs[b];
                        let reference = *pivot.get_or_insert(r);
                        let s = if reference.dot(&r) < 0.0 { -w } else { w };
                        real += r * s;
                        dual += d * s;
                    }
                    let n = real.norm();
                    let (real, dual) = (real / n, dual / n);
                    // Translation: vector part of 2 dual * conj(real) (orthogonal part only).
                    let t = (dual * real.conjugate()).imag() * 2.0;
                    UnitQuaternion::new_unchecked(real)
                        .transform_point(&Point3::from(*p))
                        .coords
                        + t
                })
                .collect()
        }
    };
    if let Some(v) = out.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(AnimError::NonFinite(format!("skinned vertex {v}")));
    }
    Ok(out)
}

/// Per vertex of `weights`, the rotation of its linear blend skinning transform: the rotation
/// nearest to `sum_b w_b R(b)` (its polar factor, [`crate::arap::fit_rotation`]), with `R(b)` the
/// rotations of `transforms`. It carries a vector attached to the vertex (e.g. an offset from its
/// skinned position) from the rest pose into the pose. Parallel over vertices; O(V * influences).
///
/// # Errors
///
/// [`AnimError::LengthMismatch`] unless `weights` has one bone per transform.
pub fn blended_rotations(
    weights: &SkinWeights,
    transforms: &[Isometry3<f64>],
) -> Result<Vec<Matrix3<f64>>, AnimError> {
    check_bones(weights, transforms)?;
    let mats = bone_matrices(transforms);
    Ok((0..weights.n_vertices())
        .into_par_iter()
        .map(|v| crate::arap::fit_rotation(&linear_blend(&mats, weights, v).0.transpose()))
        .collect())
}

/// [`AnimError::LengthMismatch`] unless `weights` has one bone per transform.
fn check_bones(weights: &SkinWeights, transforms: &[Isometry3<f64>]) -> Result<(), AnimError> {
    if transforms.len() != weights.n_bones() {
        return Err(AnimError::LengthMismatch {
            what: "bone transforms",
            expected: weights.n_bones(),
            got: transforms.len(),
        });
    }
    Ok(())
}

/// Per bone, the rotation matrix and translation of its skinning transform.
fn bone_matrices(transforms: &[Isometry3<f64>]) -> Vec<(Matrix3<f64>, Vec3)> {
    transforms
        .iter()
        .map(|t| {
            (
                t.rotation.to_rotation_matrix().into_inner(),
                t.translation.vector,
            )
        })
        .collect()
}

/// The linear blend `sum_b w_b (R(b), t(b))` of vertex `v`'s bone transforms.
fn linear_blend(
    mats: &[(Matrix3<f64>, Vec3)],
    weights: &SkinWeights,
    v: usize,
) -> (Matrix3<f64>, Vec3) {
    let mut m = Matrix3::zeros();
    let mut t = Vec3::zeros();
    for (b, w) in weights.influences(v) {
        m += mats[b].0 * w;
        t += mats[b].1 * w;
    }
    (m, t)
}

/// Poses `mesh` (its rest shape, body frame) with `rig`, `weights` and `pose`. O(B + V * influences).
///
/// # Errors
///
/// The errors of [`Pose::skinning_transforms`] and [`skin_positions`] (so
/// [`AnimError::LengthMismatch`] when the pose, rig, weights and mesh sizes disagree), and
/// [`AnimError::NonFinite`] when the mesh rejects the skinned positions.
pub fn pose_mesh(
    mesh: &TriMesh,
    rig: &Rig,
    weights: &SkinWeights,
    pose: &Pose,
    method: SkinningMethod,
) -> Result<TriMesh, AnimError> {
    let transforms = pose.skinning_transforms(rig)?;
    let positions = skin_positions(mesh.positions.as_slice(), weights, &transforms, method)?;
    mesh.with_positions(positions)
        .map_err(|e| AnimError::NonFinite(e.to_string()))
}
