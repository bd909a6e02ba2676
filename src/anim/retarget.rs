//! Retargeting BVH motion onto a [`Rig`]: joint mapping by name, root translation scaled to the
//! body, rotations transferred as world-space deltas, and resampling.
//!
//! **Method.** Joint `j` of the BVH drives the rig bone of the same name (after
//! [`RetargetOptions::renames`]). In the rest poses, the BVH segment of `j` (towards the child joint
//! that drives the rig bone nearest the tail of the rig bone, or towards its End Site) and the rig
//! bone point in different directions (the BVH rest is a T-pose, the rig's an A-pose): `A(b)` is the
//! smallest rotation taking the rig bone's rest direction onto the BVH segment's. At a frame, with
//! `G(j)` the BVH joint's global rotation and `G0(j)` its rest global rotation, the bone's world
//! delta is `D(b) = G(j) G0(j)^-1 A(b)`, so the posed bone points exactly along the posed BVH
//! segment; unmapped rig bones inherit their parent's delta. The local pose rotation is
//! `L(b) = Rest(b)^-1 D(parent)^-1 D(b) Rest(b)` (rotation parts). Both skeletons must use the
//! body's axes (Y up, looking +Z, left at +X), as the CMU files and the MPFB rigs do.
//!
//! **Root translation.** `s = H_rig / H_bvh`, the ratio of the root heights above the lowest joint
//! (or End Site) of each rest skeleton (hip height, i.e. leg length). The rig root's head moves by
//! `s (p(t) - p_ref)`, with `p_ref` the BVH root position at the first output frame horizontally
//! and `H_bvh` vertically: a mocap standing at its rest hip height keeps the rig's root at its rest
//! height, and the clip starts at the rig's rest position.

use std::collections::HashMap;
use std::ops::Range;

use nalgebra::{Unit, UnitQuaternion, Vector3};

use super::bvh::Bvh;
use super::error::AnimError;
use super::pose::Pose;
use super::rig::Rig;
use crate::math::Vec3;

/// Options of [`retarget`].
#[derive(Clone, Debug, PartialEq)]
pub struct RetargetOptions {
    /// BVH joint name -> rig bone name, for joints whose names differ. The default maps the CMU
    /// finger joints `LFingers`/`RFingers` onto the cmu_mb rig's `LeftHandFinger1`/`RightHandFinger1`.
    pub renames: Vec<(String, String)>,
    /// Source frames to use (half-open, BVH frame indices); `None` for all.
    pub frames: Option<Range<usize>>,
    /// Output frame rate in frames per second; `None` keeps the BVH's rate.
    pub fps: Option<f64>,
}

impl Default for RetargetOptions {
    fn default() -> Self {
        Self {
            renames: vec![
                ("LFingers".into(), "LeftHandFinger1".into()),
                ("RFingers".into(), "RightHandFinger1".into()),
            ],
            frames: None,
            fps: None,
        }
    }
}

/// An animation of a rig: poses sampled every `frame_time` seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Seconds between consecutive poses.
    pub frame_time: f64,
    /// One pose per output frame.
    pub poses: Vec<Pose>,
}

/// The smallest rotation taking unit `a` onto unit `b` (a half turn about an axis perpendicular to
/// `a` when they are opposite).
fn rotation_between(a: &Vec3, b: &Vec3) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(a, b).unwrap_or_else(|| {
        let helper = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(a.cross(&helper)),
            std::f64::consts::PI,
        )
    })
}

struct Plan {
    /// Rig bone of each BVH joint.
    bone_of_joint: Vec<usize>,
    /// BVH joint driving each rig bone.
    joint_of_bone: Vec<Option<usize>>,
    /// `A(b)`, identity for unmapped bones or zero-length segments.
    align: Vec<UnitQuaternion<f64>>,
    /// Rest global rotations of the BVH joints, inverted.
    rest_inv: Vec<UnitQuaternion<f64>>,
    scale: f64,
    bvh_height: f64,
}

fn plan(bvh: &Bvh, rig: &Rig, options: &RetargetOptions) -> Result<Plan, AnimError> {
    let renames: HashMap<&str, &str> = options
        .renames
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let mut bone_of_joint = Vec::with_capacity(bvh.joints.len());
    let mut joint_of_bone = vec![None; rig.len()];
    for (j, joint) in bvh.joints.iter().enumerate() {
        let name = renames
            .get(joint.name.as_str())
            .copied()
            .unwrap_or(&joint.name);
        let b = rig
            .bone_index(name)
            .ok_or_else(|| AnimError::UnmappedJoint {
                joint: joint.name.clone(),
                line: joint.line,
            })?;
        if joint_of_bone[b].is_some() {
            return Err(AnimError::InvalidOption(format!(
                "two BVH joints map onto rig bone {name}"
            )));
        }
        bone_of_joint.push(b);
        joint_of_bone[b] = Some(j);
    }
    let rest = bvh.rest_global_transforms();
    let mut children = vec![Vec::new(); bvh.joints.len()];
    for (j, joint) in bvh.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(j);
        }
    }
    let mut align = vec![UnitQuaternion::identity(); rig.len()];
    for (b, bone) in rig.bones.iter().enumerate() {
        let Some(j) = joint_of_bone[b] else { continue };
        let offset = children[j]
            .iter()
            .filter(|&&k| bvh.joints[k].offset.norm() > 1e-9)
            .min_by(|&&k1, &&k2| {
                let d = |k: usize| (rig.bones[bone_of_joint[k]].head - bone.tail).norm();
                d(k1).total_cmp(&d(k2))
            })
            .map(|&k| bvh.joints[k].offset)
            .or(bvh.joints[j].end_site.filter(|e| e.norm() > 1e-9));
        if let Some(offset) = offset {
            let bvh_dir = (rest[j].rotation * offset).normalize();
            let rig_dir = (bone.tail - bone.head).normalize();
            align[b] = rotation_between(&rig_dir, &bvh_dir);
        }
    }
    // Root heights above the lowest point of each rest skeleton.
    let mut bvh_low = f64::INFINITY;
    for (j, g) in rest.iter().enumerate() {
        bvh_low = bvh_low.min(g.translation.y);
        if let Some(e) = bvh.joints[j].end_site {
            bvh_low = bvh_low.min((g * nalgebra::Point3::from(e)).y);
        }
    }
    let root_j = 0;
    let bvh_height = rest[root_j].translation.y - bvh_low;
    let rig_low = rig
        .bones
        .iter()
        .flat_map(|b| [b.head.y, b.tail.y])
        .fold(f64::INFINITY, f64::min);
    let rig_height = rig.bones[bone_of_joint[root_j]].head.y - rig_low;
    if !(bvh_height > 1e-9 && rig_height > 1e-9) {
        return Err(AnimError::NonFinite(
            "the root is not above the rest of the skeleton: cannot derive a scale".into(),
        ));
    }
    Ok(Plan {
        bone_of_joint,
        joint_of_bone,
        align,
        rest_inv: rest.iter().map(|g| g.rotation.inverse()).collect(),
        scale: rig_height / bvh_height,
        bvh_height,
    })
}

/// The rig pose of one set of BVH channel values; `p_ref` is the BVH root reference position.
fn pose_of(bvh: &Bvh, rig: &Rig, plan: &Plan, values: &[f64], p_ref: &Vec3) -> Pose {
    let global = bvh.global_transforms(values);
    let mut delta: Vec<UnitQuaternion<f64>> = Vec::with_capacity(rig.len());
    let mut pose = Pose::rest(rig.len());
    for (b, bone) in rig.bones.iter().enumerate() {
        let parent_delta = bone.parent.map_or(UnitQuaternion::identity(), |p| delta[p]);
        let d = match plan.joint_of_bone[b] {
            Some(j) => global[j].rotation * plan.rest_inv[j] * plan.align[b],
            None => parent_delta,
        };
        let rest_rot = bone.rest.rotation;
        pose.rotations[b] = rest_rot.inverse() * parent_delta.inverse() * d * rest_rot;
        delta.push(d);
    }
    let root_b = plan.bone_of_joint[0];
    if rig.bones[root_b].parent.is_none() {
        let p = global[0].translation.vector;
        let world = (p - p_ref) * plan.scale;
        pose.translations[root_b] = rig.bones[root_b].rest.rotation.inverse() * world;
    }
    pose
}

/// Retargets `bvh` onto `rig` (see the module docs), resampled to `options.fps` over
/// `options.frames`. Rotations between source frames are slerped, the root translation lerped.
///
/// O(frames * (joints + bones)).
///
/// # Errors
///
/// [`AnimError::UnmappedJoint`] (with its line) for a BVH joint that maps to no rig bone,
/// [`AnimError::InvalidOption`] when two joints map onto one bone, the frame range is empty or
/// beyond the clip, or the fps is not finite and positive, [`AnimError::NonFinite`] when either
/// rest skeleton's root is not above its lowest point (no scale can be derived).
pub fn retarget(bvh: &Bvh, rig: &Rig, options: &RetargetOptions) -> Result<Motion, AnimError> {
    let plan = plan(bvh, rig, options)?;
    let n = bvh.n_frames();
    let range = options.frames.clone().unwrap_or(0..n);
    if range.start >= range.end || range.end > n {
        return Err(AnimError::InvalidOption(format!(
            "frame range {}..{} is empty or outside the clip's {n} frames",
            range.start, range.end
        )));
    }
    let frame_time = match options.fps {
        None => bvh.frame_time,
        Some(fps) if fps.is_finite() && fps > 0.0 => 1.0 / fps,
        Some(fps) => {
            return Err(AnimError::InvalidOption(format!(
                "fps must be finite and positive, got {fps}"
            )))
        }
    };
    let first = bvh.frame(range.start)?;
    let root_first = bvh.global_transforms(first)[0].translation.vector;
    let p_ref = Vec3::new(root_first.x, plan.bvh_height, root_first.z);
    let span = (range.end - 1 - range.start) as f64 * bvh.frame_time;
    let count = (span / frame_time + 1e-9).floor() as usize + 1;
    let mut poses = Vec::with_capacity(count);
    for k in 0..count {
        let u = range.start as f64 + k as f64 * frame_time / bvh.frame_time;
        let i = (u.floor() as usize).min(range.end - 1);
        let a = u - i as f64;
        let p0 = pose_of(bvh, rig, &plan, bvh.frame(i)?, &p_ref);
        if a < 1e-12 || i + 1 >= range.end {
            poses.push(p0);
            continue;
        }
        let p1 = pose_of(bvh, rig, &plan, bvh.frame(i + 1)?, &p_ref);
        poses.push(Pose {
            rotations: p0
                .rotations
                .iter()
                .zip(&p1.rotations)
                .map(|(q0, q1)| {
                    // nalgebra's slerp divides by sin(angle): renormalise the nearly equal keys.
                    let q = q0.try_slerp(q1, a, 1e-12).unwrap_or(*q0);
                    UnitQuaternion::new_normalize(q.into_inner())
                })
                .collect(),
            translations: p0
                .translations
                .iter()
                .zip(&p1.translations)
                .map(|(t0, t1)| t0.lerp(t1, a))
                .collect(),
        });
    }
    Ok(Motion { frame_time, poses })
}
