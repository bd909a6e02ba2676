//! Character animation: MakeHuman/MPFB rigs, skin weights, poses, linear blend and dual-quaternion
//! skinning, BVH motion capture, retargeting onto a rig, skin-weight transfer to garments and
//! glTF 2.0 binary export; garments dressed on a rigged body ([`Dressed`]), posed per frame with an
//! optional collision correction ([`pose_frame`]) and animated in memory ([`animate_frames`]) or
//! into files ([`animate`]).
//!
//! ## Conventions
//! - Everything is in the **body frame**: decimetres, Y up, the character looking towards +Z, its
//!   left side at +X. Rig files (Blender: metres, Z up) are converted on load
//!   ([`rig::blender_to_body`]); bone frames follow Blender ([`rig::vec_roll_to_mat3`]).
//! - A bone's local pose rotates in its rest frame; `M(b) = M(parent) Rest(parent)^-1 Rest(b) L(b)`
//!   and skinning uses `S(b) = M(b) Rest(b)^-1` ([`Pose`]).
//! - BVH files keep their own units (CMU: about 1/0.45 inch); retargeting scales them to the rig.
//! - glTF export writes metres (the glTF unit), Y up.
//!
//! ## Typical use
//! ```no_run
//! # fn main() -> Result<(), darts::anim::AnimError> {
//! use darts::anim::*;
//! use std::path::Path;
//! let body = darts::io::read_trimesh(Path::new("data/makehuman/body_apose.obj"))?;
//! let rig = Rig::from_json_file(Path::new("data/makehuman/rig.cmu_mb.json"), JointSource::DefaultPositions)?;
//! let (weights, _) = SkinWeights::from_json_file(Path::new("data/makehuman/weights.cmu_mb.json"), &rig, body.n_vertices())?;
//! let clip = Bvh::from_file(Path::new("data/motion/01_01.bvh"))?;
//! let motion = retarget(&clip, &rig, &RetargetOptions::default())?;
//! let posed = pose_mesh(&body, &rig, &weights, &motion.poses[0], SkinningMethod::Linear)?;
//! # let _ = posed; Ok(()) }
//! ```

mod animation;
mod bvh;
mod dressed;
mod error;
mod gltf;
mod penetration;
mod pose;
mod retarget;
mod rig;
mod simulated;
mod simulation;
mod skinning;
mod transfer;
mod weights;

pub use animation::ANIMATION_OUTPUTS;
pub use animation::{animate, animate_frames, animate_from, motion_for, parse_frame_range};
pub use animation::{AnimFrame, AnimateOptions, Animation, CorrectionStart, CORRECTION_ITERATIONS};
pub use bvh::{Bvh, BvhJoint, Channel};
pub use dressed::{load_rigged_body, pose_frame, pose_frame_warm, skin_frame, Dressed, PosedFrame};
pub use error::{AnimError, BvhError, BvhErrorKind};
pub use gltf::GLTF_METRES_PER_BODY_UNIT;
pub use gltf::{glb_bytes, morph_glb_bytes, write_glb, GlbScene};
pub use penetration::{depths, FrameReport, Penetration};
pub use pose::{euler_xyz, normalized_pose, root_bone, Pose};
pub use retarget::{retarget, Motion, RetargetOptions};
pub use rig::{blender_axes, blender_to_body, body_to_blender, RigJoints, BODY_UNITS_PER_METRE};
pub use rig::{vec_roll_to_mat3, Bone, JointSource, Rig};
pub use simulated::{animate_simulated, read_simulation, simulate_file, simulate_inputs};
pub use simulated::{
    SimFrameReport, SimOptionsReport, SimReport, SimSummary, Simulated, SimulationInputs,
};
pub use simulation::{frame_path, CollisionBody, Pinned, Simulation, SimulationFile};
pub use skinning::{blended_rotations, pose_mesh, skin_positions, SkinningMethod};
pub use transfer::{transfer_weights, SmoothingWeights, TransferOptions};
pub use weights::{SkinWeights, WeightsReport};
