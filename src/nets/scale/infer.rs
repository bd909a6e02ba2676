//! `darts scale infer`: the bundled body posed at a motion frame, a pose file or its rest pose,
//! normalized as the training data is ([`crate::anim::normalized_pose`], root joint at the
//! origin), run through a [`ScaleModel`], and written as an oriented PLY (with the patch
//! triangles of grid sampling, so that `darts fit --scan` reads it as a surface) and a picture,
//! both or neither.
//!
//! **Frame of the output.** The model sees the body with its root joint at the origin (as in
//! training); the predicted points are moved back by the root's rest head, so they lie in the
//! body's own frame (decimetres, Y up, facing +Z), where the garment templates and the rest body
//! are. Global translation and orientation of a motion frame are dropped, as in training.

use std::path::{Path, PathBuf};

use super::picture::points_picture;
use super::{PhaseTimes, Sampling, ScaleModel};
use crate::anim::{
    load_rigged_body, motion_for, skin_positions, Bvh, Pose, Rig, SkinWeights, SkinningMethod,
};
use crate::anim::{normalized_pose, root_bone};
use crate::io::atomic::Transaction;
use crate::io::bundled::{BODY_PATH, RIG_PATH, UV_LAYOUT_PATH, WEIGHTS_PATH};
use crate::io::ply::encode_oriented_ply;
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::nets::scale::{Patches, UvLayout};
use crate::nets::NetsError;
use crate::render::encode_png;

/// Pixels per panel of the picture (square).
pub const PICTURE_SIZE: u32 = 600;
/// Splat diameter in the picture, pixels.
pub const SPLAT_PX: f64 = 3.0;

/// The files of a rigged body with a UV layout.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BodyFiles {
    /// The body in the rig's rest pose.
    pub body: PathBuf,
    /// The rig (MPFB JSON).
    pub rig: PathBuf,
    /// The body's skin weights.
    pub weights: PathBuf,
    /// The body with its UV layout (OBJ with `vt`).
    pub uv: PathBuf,
}

impl BodyFiles {
    /// The bundled body's files under the repository root `root`.
    pub fn bundled(root: &Path) -> Self {
        Self {
            body: root.join(BODY_PATH),
            rig: root.join(RIG_PATH),
            weights: root.join(WEIGHTS_PATH),
            uv: root.join(UV_LAYOUT_PATH),
        }
    }
}

/// A rigged body with its UV layout, ready to be posed for a SCALE model.
pub struct ScaleBody {
    /// The body in the rig's rest pose.
    pub body: TriMesh,
    /// The rig.
    pub rig: Rig,
    /// The body's skin weights.
    pub weights: SkinWeights,
    /// The UV layout of the body.
    pub layout: UvLayout,
    /// The root bone's rest head, subtracted from the positions the model sees.
    pub origin: Vec3,
}

impl ScaleBody {
    /// Loads the body, its rig, weights and UV layout.
    ///
    /// # Errors
    /// The errors of [`load_rigged_body`] and [`UvLayout::from_obj`]; [`NetsError::Invalid`] for a
    /// rig without a root bone.
    pub fn load(files: &BodyFiles) -> crate::Result<Self> {
        let (body, rig, weights) = load_rigged_body(&files.body, &files.rig, &files.weights)?;
        let layout = UvLayout::from_obj(&files.uv, &body)?;
        let root = root_bone(&rig).ok_or_else(|| {
            NetsError::Invalid(format!("{} has no root bone", files.rig.display()))
        })?;
        let origin = rig.bones[root].head;
        Ok(Self {
            body,
            rig,
            weights,
            layout,
            origin,
        })
    }

    /// The body's positions at `pose` normalized (see the module docs): the model's input.
    ///
    /// # Errors
    /// An [`crate::anim::AnimError`] when the pose does not fit the rig.
    pub fn normalized_positions(&self, pose: &Pose) -> crate::Result<Vec<Vec3>> {
        let transforms = normalized_pose(pose, &self.rig).skinning_transforms(&self.rig)?;
        let posed = skin_positions(
            self.body.positions.as_slice(),
            &self.weights,
            &transforms,
            SkinningMethod::Linear,
        )?;
        Ok(posed.into_iter().map(|p| p - self.origin).collect())
    }
}

/// Which pose to predict.
#[derive(Clone, Debug, PartialEq)]
pub enum PoseChoice {
    /// The rig's rest pose.
    Rest,
    /// Frame `frame` (0-based) of a BVH clip, retargeted onto the rig.
    Frame {
        /// The clip.
        motion: PathBuf,
        /// The frame.
        frame: usize,
    },
    /// An MPFB pose JSON ([`Pose::from_json_file`]).
    File(PathBuf),
}

impl PoseChoice {
    /// `--pose` of the command line: none is the rest pose, a whole number a frame of `motion`,
    /// anything else a pose file.
    pub fn parse(pose: Option<&str>, motion: &Path) -> Self {
        match pose {
            None => Self::Rest,
            Some(s) => match s.parse::<usize>() {
                Ok(frame) => Self::Frame {
                    motion: motion.to_path_buf(),
                    frame,
                },
                Err(_) => Self::File(PathBuf::from(s)),
            },
        }
    }

    /// The pose on `rig`.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] for a frame beyond the clip; the errors of [`Bvh::from_file`],
    /// [`motion_for`] and [`Pose::from_json_file`].
    pub fn pose(&self, rig: &Rig) -> crate::Result<Pose> {
        match self {
            Self::Rest => Ok(Pose::rest(rig.len())),
            Self::File(path) => Ok(Pose::from_json_file(path, rig)?),
            Self::Frame { motion, frame } => {
                let clip = Bvh::from_file(motion)?;
                if *frame >= clip.n_frames() {
                    return Err(NetsError::Invalid(format!(
                        "pose frame {frame} is not in {}, which has frames 0..{}",
                        motion.display(),
                        clip.n_frames()
                    ))
                    .into());
                }
                let end = frame.checked_add(1).unwrap_or(usize::MAX);
                let mut m = motion_for(&clip, motion, rig, Some(*frame..end), None)?;
                m.poses.pop().ok_or_else(|| {
                    NetsError::Invalid(format!("{}: no pose for frame {frame}", motion.display()))
                        .into()
                })
            }
        }
    }
}

/// What [`infer`] predicts.
pub struct Inference {
    /// The patches in the body's frame; for grid sampling, the triangles darts' mesh reader
    /// accepts ([`Patches::surface_triangles`]).
    pub patches: Patches,
    /// Grid triangles left out because their patch collapsed there (zero area).
    pub dropped_triangles: usize,
    /// Phase times of the prediction.
    pub times: PhaseTimes,
}

/// Predicts the clothed body at `pose` with `model` (see the module docs).
///
/// # Errors
/// The errors of [`ScaleBody::normalized_positions`] and [`ScaleModel::predict`].
pub fn infer(
    model: &ScaleModel,
    body: &ScaleBody,
    pose: &Pose,
    sampling: Sampling,
) -> crate::Result<Inference> {
    let positions = body.normalized_positions(pose)?;
    infer_positions(model, body.origin, &positions, sampling)
}

/// Predicts the clothed body for normalized body positions `positions` and moves the result by
/// `origin` (as [`infer`] after posing).
fn infer_positions(
    model: &ScaleModel,
    origin: Vec3,
    positions: &[Vec3],
    sampling: Sampling,
) -> crate::Result<Inference> {
    let prediction = model.predict(positions, sampling)?;
    let mut patches = Patches::from(&prediction);
    patches.translate(origin);
    let (triangles, dropped_triangles) = patches.surface_triangles();
    patches.triangles = triangles;
    Ok(Inference {
        patches,
        dropped_triangles,
        times: prediction.times,
    })
}

/// Writes `inference` as an oriented PLY at `ply` ([`crate::io::ply::write_oriented_ply`]'s
/// layout) and, when `png` is given, its picture ([`points_picture`], body absent), both or
/// neither (a [`Transaction`]; missing folders are made and removed again on failure).
///
/// # Errors
/// [`crate::io::FileError::Io`] naming the file that could not be written (neither then
/// appears).
pub fn write_inference(inference: &Inference, ply: &Path, png: Option<&Path>) -> crate::Result<()> {
    let p = &inference.patches;
    let mut tx = Transaction::new();
    for path in std::iter::once(ply).chain(png) {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            tx.create_dir_all(dir)?;
        }
    }
    tx.write(ply, |w| {
        encode_oriented_ply(
            w,
            &p.points.points,
            &p.points.normals,
            &p.points.colors,
            &p.triangles,
        )
    })?;
    if let Some(png) = png {
        let bytes = encode_png(&points_picture(&p.points, None, PICTURE_SIZE, SPLAT_PX))
            .map_err(|e| crate::io::FileError::io(png, e))?;
        tx.write_bytes(png, &bytes)?;
    }
    Ok(tx.commit()?)
}
