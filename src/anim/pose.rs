//! Poses: per-bone local rotations (and translations) and the forward kinematics of a [`Rig`].
//!
//! **Convention (Blender's pose bones).** A bone's local pose `L(b) = T(t_b) R_b` acts in the bone's
//! rest frame (Y along the bone), so the posed frame of a bone is
//! `M(b) = M(parent) * (Rest(parent)^-1 * Rest(b)) * L(b)` and `M(root) = Rest(root) * L(root)`.
//! The skinning transform is `S(b) = M(b) * Rest(b)^-1` (identity in the rest pose). All frames are
//! in the body frame (decimetres, Y up); local translations are in body units along the bone's
//! rest axes.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::error::AnimError;
use super::rig::{read_json, Rig, BODY_UNITS_PER_METRE};
use crate::math::Vec3;

/// A pose of a rig: one local rotation and translation per bone, in bone order.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Local rotation of each bone, in its rest frame.
    pub rotations: Vec<UnitQuaternion<f64>>,
    /// Local translation of each bone, body units (decimetres) along its rest axes.
    pub translations: Vec<Vec3>,
}

/// Blender's Euler `XYZ` rotation mode: `Rz(z) * Ry(y) * Rx(x)` (X applied first), radians.
pub fn euler_xyz(e: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), e[2])
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), e[1])
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), e[0])
}

#[derive(Deserialize)]
struct RawPose {
    #[serde(default)]
    bone_rotations: HashMap<String, [f64; 3]>,
    #[serde(default)]
    bone_translations: HashMap<String, [f64; 3]>,
}

impl Pose {
    /// The rest pose of a rig of `n_bones` bones (all local transforms identity).
    pub fn rest(n_bones: usize) -> Self {
        Self {
            rotations: vec![UnitQuaternion::identity(); n_bones],
            translations: vec![Vec3::zeros(); n_bones],
        }
    }

    /// Loads an MPFB pose JSON: `bone_rotations` are Blender Euler `XYZ` angles in radians in each
    /// bone's rest frame ([`euler_xyz`]), `bone_translations` are metres along the bone's rest axes
    /// (converted to body units). Bones not named stay at rest. O(B).
    ///
    /// # Errors
    ///
    /// [`AnimError::Json`] when the file cannot be read or parsed, [`AnimError::UnknownBone`] for a
    /// bone name the rig does not have, [`AnimError::BadValue`] for a non-finite angle or
    /// translation.
    pub fn from_json_file(path: &Path, rig: &Rig) -> Result<Self, AnimError> {
        let raw: RawPose = read_json(path)?;
        let mut pose = Self::rest(rig.len());
        let lookup = |name: &String, v: &[f64; 3]| -> Result<usize, AnimError> {
            let b = rig.bone_index(name).ok_or_else(|| AnimError::UnknownBone {
                context: path.display().to_string(),
                bone: name.clone(),
            })?;
            if let Some(&value) = v.iter().find(|x| !x.is_finite()) {
                return Err(AnimError::BadValue {
                    context: format!("{}: bone {name}", path.display()),
                    value,
                });
            }
            Ok(b)
        };
        for (name, e) in &raw.bone_rotations {
            pose.rotations[lookup(name, e)?] = euler_xyz(*e);
        }
        for (name, t) in &raw.bone_translations {
            pose.translations[lookup(name, t)?] = Vec3::from(*t) * BODY_UNITS_PER_METRE;
        }
        Ok(pose)
    }

    fn check(&self, rig: &Rig) -> Result<(), AnimError> {
        for (what, got) in [
            ("pose rotations", self.rotations.len()),
            ("pose translations", self.translations.len()),
        ] {
            if got != rig.len() {
                return Err(AnimError::LengthMismatch {
                    what,
                    expected: rig.len(),
                    got,
                });
            }
        }
        Ok(())
    }

    /// The posed frame `M(b)` of every bone (see the module docs), body frame. O(B).
    ///
    /// # Errors
    ///
    /// [`AnimError::LengthMismatch`] unless the pose has one rotation and one translation per bone
    /// of `rig`.
    pub fn bone_frames(&self, rig: &Rig) -> Result<Vec<Isometry3<f64>>, AnimError> {
        self.check(rig)?;
        let mut frames: Vec<Isometry3<f64>> = Vec::with_capacity(rig.len());
        for (b, bone) in rig.bones.iter().enumerate() {
            let local =
                Isometry3::from_parts(Translation3::from(self.translations[b]), self.rotations[b]);
            let m = match bone.parent {
                // Parents precede children in `rig.bones`, so `frames[p]` exists.
                Some(p) => frames[p] * (rig.bones[p].rest.inverse() * bone.rest) * local,
                None => bone.rest * local,
            };
            frames.push(m);
        }
        Ok(frames)
    }

    /// The skinning transform `S(b) = M(b) * Rest(b)^-1` of every bone. O(B).
    ///
    /// # Errors
    ///
    /// As [`Pose::bone_frames`].
    pub fn skinning_transforms(&self, rig: &Rig) -> Result<Vec<Isometry3<f64>>, AnimError> {
        Ok(self
            .bone_frames(rig)?
            .into_iter()
            .zip(&rig.bones)
            .map(|(m, bone)| m * bone.rest.inverse())
            .collect())
    }

    /// The posed head and tail of every bone, body frame. O(B).
    ///
    /// # Errors
    ///
    /// As [`Pose::bone_frames`].
    pub fn joint_positions(&self, rig: &Rig) -> Result<Vec<(Vec3, Vec3)>, AnimError> {
        Ok(self
            .bone_frames(rig)?
            .iter()
            .zip(&rig.bones)
            .map(|(m, bone)| {
                (
                    m.translation.vector,
                    m * nalgebra::Point3::new(0.0, bone.length(), 0.0),
                )
            })
            .map(|(h, t)| (h, t.coords))
            .collect())
    }
}

/// The index of the rig's root bone: its first parentless bone (`None` for an empty rig).
pub fn root_bone(rig: &Rig) -> Option<usize> {
    rig.bones.iter().position(|b| b.parent.is_none())
}

/// `pose` without global translation and orientation: every parentless bone of `rig` at its rest
/// (identity rotation, zero translation); the other bones unchanged (SCALE's pose normalization, S1.3: the root bone carries the clip's whole global translation and orientation, so this removes both).
pub fn normalized_pose(pose: &Pose, rig: &Rig) -> Pose {
    let mut out = pose.clone();
    for (b, bone) in rig.bones.iter().enumerate() {
        if bone.parent.is_none() {
            if let Some(r) = out.rotations.get_mut(b) {
                *r = UnitQuaternion::identity();
            }
            if let Some(t) = out.translations.get_mut(b) {
                *t = Vec3::zeros();
            }
        }
    }
    out
}
