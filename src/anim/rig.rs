//! Armatures: bones with a head, a tail, a roll and a parent, loaded from MakeHuman/MPFB rig JSON,
//! with rest frames in Blender's bone convention.
//!
//! **Frames and units.** MPFB rig files are written in Blender's armature space: metres, Z up,
//! the character looking towards -Y. darts works in the body's frame: decimetres, Y up, looking
//! towards +Z. A Blender point `(x, y, z)` is the body point `10 (x, z, -y)` ([`blender_to_body`]).
//! Bone frames are computed in Blender's frame first ([`vec_roll_to_mat3`] is not
//! rotation-equivariant: it singles out Blender's -Y axis), then re-expressed in the body frame, so
//! every [`Bone::rest`] is a rigid transform from the bone's local frame (Y along head -> tail) to
//! the body frame, with its origin at the head, in decimetres.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion};
use serde::Deserialize;

use super::error::AnimError;
use crate::math::Vec3;

/// Body units per metre: the bundled body is in decimetres.
pub const BODY_UNITS_PER_METRE: f64 = 10.0;

/// Blender's axes in the body frame: column `i` is Blender axis `i` expressed in body axes
/// (X -> X, Y -> -Z, Z -> Y). A proper rotation.
pub fn blender_axes() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0)
}

/// Converts a point in Blender's frame (metres, Z up) to the body frame (decimetres, Y up).
pub fn blender_to_body(p: Vec3) -> Vec3 {
    blender_axes() * p * BODY_UNITS_PER_METRE
}

/// Converts a point in the body frame (decimetres, Y up) to Blender's frame (metres, Z up).
pub fn body_to_blender(p: Vec3) -> Vec3 {
    blender_axes().transpose() * p / BODY_UNITS_PER_METRE
}

/// Blender's `vec_roll_to_mat3_normalized`: the rotation whose Y column is the unit vector `dir` and
/// that is rolled by `roll` radians about it.
///
/// The roll-free part is the rotation about the axis `(z, 0, -x)` taking +Y onto `dir` (so a bone
/// pointing along +Y gets the identity). Blender's special case is kept: when `dir` is within its
/// float tolerances of -Y (`1 + y <= 6.1e-3` and `x^2 + z^2 <= 2.5e-4^2`) the roll-free part is
/// `diag(-1, -1, 1)`; between the two tolerances `1 + y` is replaced by its series in `x^2 + z^2`.
/// `dir` must be unit length. O(1).
pub fn vec_roll_to_mat3(dir: &Vec3, roll: f64) -> Matrix3<f64> {
    const SAFE_THRESHOLD: f64 = 6.1e-3;
    const CRITICAL_THRESHOLD: f64 = 2.5e-4;
    let (x, y, z) = (dir.x, dir.y, dir.z);
    let mut theta = 1.0 + y;
    let theta_alt = x * x + z * z;
    let b = if theta > SAFE_THRESHOLD || theta_alt > CRITICAL_THRESHOLD * CRITICAL_THRESHOLD {
        if theta <= SAFE_THRESHOLD {
            theta = theta_alt * 0.5 + theta_alt * theta_alt * 0.125;
        }
        // Columns: X = (1 - x^2/t, -x, -xz/t), Y = dir, Z = (-xz/t, -z, 1 - z^2/t).
        Matrix3::new(
            1.0 - x * x / theta,
            x,
            -x * z / theta,
            -x,
            y,
            -z,
            -x * z / theta,
            z,
            1.0 - z * z / theta,
        )
    } else {
        Matrix3::from_diagonal(&Vec3::new(-1.0, -1.0, 1.0))
    };
    let roll_m = Rotation3::from_axis_angle(&Unit::new_unchecked(*dir), roll);
    roll_m.matrix() * b
}

/// One bone of a [`Rig`], in the body frame (decimetres, Y up).
#[derive(Clone, Debug)]
pub struct Bone {
    /// The bone's name.
    pub name: String,
    /// Index of the parent bone in [`Rig::bones`] (always smaller than this bone's index).
    pub parent: Option<usize>,
    /// Head (the joint the bone rotates about), body frame.
    pub head: Vec3,
    /// Tail, body frame.
    pub tail: Vec3,
    /// Roll about the head -> tail axis, radians (Blender's convention).
    pub roll: f64,
    /// Blender's `use_connect` (the head is glued to the parent's tail); informational, the rest
    /// frames do not depend on it.
    pub use_connect: bool,
    /// Rest frame: bone-local coordinates (Y along head -> tail, origin at the head) to the body
    /// frame. Blender's `bone.matrix_local`, re-expressed in the body frame.
    pub rest: Isometry3<f64>,
}

impl Bone {
    /// Rest length |tail - head|, decimetres.
    pub fn length(&self) -> f64 {
        (self.tail - self.head).norm()
    }
}

/// Where joints that a rig file places on the mesh come from.
#[derive(Clone, Copy, Debug)]
pub enum JointSource<'a> {
    /// Every joint at its `default_position` (the MPFB default human the rig was saved on). This is
    /// the only source for `CUBE` joints, whose joint cubes are not part of the body mesh.
    ///
    /// `default_position` is in Blender's frame (metres, Z up) like the rest of the file, but it
    /// belongs to a slightly different body shape: `VERTEX` joints sit up to 2.3 cm off the bundled
    /// body's vertices: posing the bundled body with `t-pose.json` lands within 0.19 dm of
    /// `body_tpose.obj`. Prefer [`JointSource::Base`] when the base mesh's joints are available.
    DefaultPositions,
    /// `VERTEX` and `MEAN` joints on these body positions (body frame, decimetres) when all their
    /// vertices exist; `CUBE` joints, and joints naming vertices beyond the slice (helper
    /// geometry of the full base mesh), at `default_position`.
    Mesh(&'a [Vec3]),
    /// Every joint where the rig's generator put it: `VERTEX` and `MEAN` joints on `body`
    /// (decimetres, body frame) or, for helper vertices beyond it, on `joints.vertices`; `CUBE`
    /// joints at the centres of the base mesh's joint cubes (`joints.cubes`). Missing data is an
    /// error. With the bundled `rig_joints.json` this reproduces `body_tpose.obj`.
    Base {
        /// The body's positions (the first vertices of the base mesh).
        body: &'a [Vec3],
        /// Joint-cube centres and helper vertices of the base mesh.
        joints: &'a RigJoints,
    },
}

/// What the rigs need from the full MakeHuman base mesh besides the body (see
/// `scripts/extract_rig_joints.py`): joint-cube centres and helper-vertex positions, in the body's
/// frame (decimetres, Y up).
#[derive(Clone, Debug, Deserialize)]
pub struct RigJoints {
    /// Joint cube name (e.g. `joint-pelvis`) to its centre.
    pub cubes: HashMap<String, [f64; 3]>,
    /// Base-mesh vertex id (as a string) to its position, for ids beyond the body.
    pub vertices: HashMap<String, [f64; 3]>,
}

impl RigJoints {
    /// Reads `rig_joints.json`.
    ///
    /// # Errors
    ///
    /// [`AnimError::Json`] when the file cannot be read or is not JSON of the expected shape.
    pub fn from_json_file(path: &Path) -> Result<Self, AnimError> {
        read_json(path)
    }
}

/// A skeleton: bones ordered so that every parent precedes its children.
#[derive(Clone, Debug)]
pub struct Rig {
    /// The bones, parents first.
    pub bones: Vec<Bone>,
    index: HashMap<String, usize>,
}

#[derive(Deserialize)]
struct RawJoint {
    strategy: String,
    default_position: [f64; 3],
    #[serde(default)]
    vertex_index: Option<usize>,
    #[serde(default)]
    vertex_indices: Option<Vec<usize>>,
    #[serde(default)]
    cube_name: Option<String>,
}

#[derive(Deserialize)]
struct RawBone {
    head: RawJoint,
    tail: RawJoint,
    #[serde(default)]
    parent: String,
    #[serde(default)]
    roll: f64,
    #[serde(default)]
    use_connect: bool,
}

/// Reads and parses a JSON file into `T`, mapping failures to [`AnimError::Json`].
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, AnimError> {
    let text = std::fs::read_to_string(path).map_err(|e| AnimError::Json {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| AnimError::Json {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn finite3(p: [f64; 3], context: impl Fn() -> String) -> Result<Vec3, AnimError> {
    match p.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(AnimError::BadValue {
            context: context(),
            value,
        }),
        None => Ok(Vec3::new(p[0], p[1], p[2])),
    }
}

/// The joint's position in Blender's frame (metres, Z up).
fn place_joint(
    bone: &str,
    end: &str,
    joint: &RawJoint,
    source: JointSource<'_>,
) -> Result<Vec3, AnimError> {
    let default = finite3(joint.default_position, || {
        format!("bone {bone} {end} default_position")
    })?;
    let ids: &[usize] = match joint.strategy.as_str() {
        "CUBE" => &[],
        "VERTEX" => joint.vertex_index.as_slice(),
        "MEAN" => joint.vertex_indices.as_deref().unwrap_or(&[]),
        other => {
            return Err(AnimError::UnknownStrategy {
                bone: bone.to_string(),
                strategy: other.to_string(),
            })
        }
    };
    if let JointSource::Base { body, joints } = source {
        let missing = |what: String| AnimError::BadRig(format!("bone {bone} {end}: {what}"));
        let p = if joint.strategy == "CUBE" {
            let name = joint
                .cube_name
                .as_deref()
                .ok_or_else(|| missing("a CUBE joint without cube_name".into()))?;
            let c = joints
                .cubes
                .get(name)
                .ok_or_else(|| missing(format!("no joint cube {name:?}")))?;
            Vec3::new(c[0], c[1], c[2])
        } else {
            let mut sum = Vec3::zeros();
            for &i in ids {
                sum += match body.get(i) {
                    Some(p) => *p,
                    None => {
                        let c = joints
                            .vertices
                            .get(&i.to_string())
                            .ok_or_else(|| missing(format!("no position for base vertex {i}")))?;
                        Vec3::new(c[0], c[1], c[2])
                    }
                };
            }
            if ids.is_empty() {
                return Err(missing("a joint naming no vertex".into()));
            }
            sum / ids.len() as f64
        };
        return Ok(body_to_blender(p));
    }
    match source {
        JointSource::Mesh(positions)
            if !ids.is_empty() && ids.iter().all(|&i| i < positions.len()) =>
        {
            Ok(body_to_blender(
                ids.iter().map(|&i| positions[i]).sum::<Vec3>() / ids.len() as f64,
            ))
        }
        _ => Ok(default),
    }
}

impl Rig {
    /// Builds a rig from bones given in any order as (name, parent name, head, tail, roll,
    /// use_connect), with head and tail in **Blender's frame** (metres, Z up) as in MPFB files.
    ///
    /// Sorts parents first, computes rest frames with [`vec_roll_to_mat3`] and converts everything
    /// to the body frame. O(B log B).
    ///
    /// # Errors
    ///
    /// [`AnimError::BadRig`] for a repeated name, a parent that is not a bone or a cycle in the
    /// parent chains, [`AnimError::ZeroLengthBone`] for a bone whose head and tail are within 1e-12
    /// (or not finite) or whose roll is not finite.
    pub fn from_blender_bones(
        bones: Vec<(String, Option<String>, Vec3, Vec3, f64, bool)>,
    ) -> Result<Self, AnimError> {
        let by_name: HashMap<&str, usize> = bones
            .iter()
            .enumerate()
            .map(|(i, b)| (b.0.as_str(), i))
            .collect();
        if by_name.len() != bones.len() {
            return Err(AnimError::BadRig("a bone name is repeated".into()));
        }
        let mut parent_of = Vec::with_capacity(bones.len());
        for b in &bones {
            parent_of.push(match &b.1 {
                None => None,
                Some(p) => Some(*by_name.get(p.as_str()).ok_or_else(|| {
                    AnimError::BadRig(format!("bone {} has unknown parent {p:?}", b.0))
                })?),
            });
        }
        // Depth of every bone (cycle-checked), then a stable sort by (depth, name).
        let mut depth = vec![usize::MAX; bones.len()];
        for start in 0..bones.len() {
            let mut chain = vec![start];
            let mut last = start;
            while let Some(p) = parent_of[last] {
                if depth[p] != usize::MAX {
                    break;
                }
                if chain.len() > bones.len() {
                    return Err(AnimError::BadRig(format!(
                        "the parent chain of bone {} has a cycle",
                        bones[start].0
                    )));
                }
                chain.push(p);
                last = p;
            }
            for &b in chain.iter().rev() {
                depth[b] = parent_of[b].map_or(0, |p| depth[p] + 1);
            }
        }
        let mut order: Vec<usize> = (0..bones.len()).collect();
        order.sort_by(|&a, &b| depth[a].cmp(&depth[b]).then(bones[a].0.cmp(&bones[b].0)));
        let mut new_index = vec![0usize; bones.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let axes = Rotation3::from_matrix_unchecked(blender_axes());
        let mut out = Vec::with_capacity(bones.len());
        for &old in &order {
            let (name, _, head, tail, roll, use_connect) = &bones[old];
            let d = tail - head;
            let len = d.norm();
            if len.is_nan() || len <= 1e-12 || !roll.is_finite() {
                return Err(AnimError::ZeroLengthBone { bone: name.clone() });
            }
            let m = vec_roll_to_mat3(&(d / len), *roll);
            // Near -Y, Blender's series for `1 + y` leaves `m` orthonormal only to about 1e-9:
            // take the nearest rotation so that rest frames are exactly rigid.
            let rot = UnitQuaternion::from_matrix(&(axes.into_inner() * m));
            let head_b = blender_to_body(*head);
            out.push(Bone {
                name: name.clone(),
                parent: parent_of[old].map(|p| new_index[p]),
                head: head_b,
                tail: blender_to_body(*tail),
                roll: *roll,
                use_connect: *use_connect,
                rest: Isometry3::from_parts(Translation3::from(head_b), rot),
            });
        }
        let index = out
            .iter()
            .enumerate()
            .map(|(i, b)| (b.name.clone(), i))
            .collect();
        Ok(Self { bones: out, index })
    }

    /// Loads an MPFB rig JSON (`{bone: {head, tail, parent, roll, use_connect, ...}}`; joints
    /// placed by `VERTEX`, `MEAN` or `CUBE`, see [`JointSource`]). O(B log B).
    ///
    /// # Errors
    ///
    /// [`AnimError::Json`] when the file cannot be read or parsed, [`AnimError::BadValue`] for a
    /// non-finite `default_position`, [`AnimError::UnknownStrategy`] for a strategy other than
    /// `VERTEX`, `MEAN` and `CUBE`, [`AnimError::BadRig`] with [`JointSource::Base`] when a cube or
    /// vertex position is missing (or a joint names no vertex), and the errors of
    /// [`Rig::from_blender_bones`].
    pub fn from_json_file(path: &Path, source: JointSource<'_>) -> Result<Self, AnimError> {
        let raw: HashMap<String, RawBone> = read_json(path)?;
        let mut bones = Vec::with_capacity(raw.len());
        for (name, b) in &raw {
            let head = place_joint(name, "head", &b.head, source)?;
            let tail = place_joint(name, "tail", &b.tail, source)?;
            bones.push((
                name.clone(),
                (!b.parent.is_empty()).then(|| b.parent.clone()),
                head,
                tail,
                b.roll,
                b.use_connect,
            ));
        }
        Self::from_blender_bones(bones)
    }

    /// Number of bones.
    pub fn len(&self) -> usize {
        self.bones.len()
    }
    /// True for a rig without bones.
    pub fn is_empty(&self) -> bool {
        self.bones.is_empty()
    }
    /// The index of the bone called `name`.
    pub fn bone_index(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }
    /// The children of every bone, in bone order. O(B).
    pub fn children(&self) -> Vec<Vec<usize>> {
        let mut c = vec![Vec::new(); self.bones.len()];
        for (i, b) in self.bones.iter().enumerate() {
            if let Some(p) = b.parent {
                c[p].push(i);
            }
        }
        c
    }
}
