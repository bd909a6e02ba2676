//! A garment on a rigged body: loading the body, its rig and weights, transferring the weights to
//! the garment, and posing both at a frame with an optional collision correction.
//!
//! The correction is an ARAP pass ([`crate::fit::fit`]) on the posed garment, with its own posed
//! feature lines as hard targets (so lines stay where skinning put them) and the posed body as
//! prior: it pushes out what skinning collapsed into the body.

use std::path::Path;

use super::penetration::{depths, FrameReport, Penetration};
use super::rig::RigJoints;
use super::{blended_rotations, skin_positions, transfer_weights, AnimError, JointSource};
use super::{Pose, Rig, SkinWeights};
use super::{SkinningMethod, TransferOptions};
use crate::fit::collision::project_out;
use crate::fit::{fit, FitInputs, FitOptions};
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::query::SurfaceQuery;
use crate::template::Template;

/// A body with its rig and skin weights, and a garment skinned to the same rig.
pub struct Dressed {
    /// The body in the rig's rest pose.
    pub body: TriMesh,
    /// The rig.
    pub rig: Rig,
    /// The body's skin weights.
    pub body_weights: SkinWeights,
    /// The garment, in the rig's rest pose.
    pub garment: Template,
    /// The garment's skin weights, transferred from the body through its body map.
    pub garment_weights: SkinWeights,
}

impl Dressed {
    /// Loads the body, the rig, the body's weights, and transfers them to `garment`
    /// ([`transfer_weights`], default options). The rig's joints are placed where its generator put
    /// them ([`JointSource::Base`]) when `rig_joints.json` sits beside the rig file (as in
    /// `data/makehuman/`), else at their default positions ([`JointSource::DefaultPositions`]).
    ///
    /// # Errors
    /// A [`crate::io::FileError`] when a file cannot be read or parsed, an
    /// [`super::AnimError`] when the rig, the weights or the transfer are invalid.
    pub fn load(body: &Path, rig: &Path, weights: &Path, garment: Template) -> crate::Result<Self> {
        let (body, rig, body_weights) = load_rigged_body(body, rig, weights)?;
        let garment_weights = transfer_weights(
            &body,
            &body_weights,
            &garment.mesh,
            &garment.body_map,
            &TransferOptions::default(),
        )?;
        Ok(Self {
            body,
            rig,
            body_weights,
            garment,
            garment_weights,
        })
    }
}

/// Loads a body, its rig and its skin weights as [`Dressed::load`] does (joints from
/// `rig_joints.json` beside the rig when it exists), without a garment.
///
/// # Errors
/// A [`crate::io::FileError`] when a file cannot be read or parsed, an [`super::AnimError`] when
/// the rig or the weights are invalid.
pub fn load_rigged_body(
    body: &Path,
    rig: &Path,
    weights: &Path,
) -> crate::Result<(TriMesh, Rig, SkinWeights)> {
    let body = crate::io::read_trimesh(body)?;
    let joints_path = rig.with_file_name("rig_joints.json");
    let joints = joints_path
        .exists()
        .then(|| RigJoints::from_json_file(&joints_path))
        .transpose()?;
    let source = match &joints {
        Some(joints) => JointSource::Base {
            body: body.positions.as_slice(),
            joints,
        },
        None => JointSource::DefaultPositions,
    };
    let rig = Rig::from_json_file(rig, source)?;
    let (weights, _) = SkinWeights::from_json_file(weights, &rig, body.n_vertices())?;
    Ok((body, rig, weights))
}

/// The body's and the garment's vertices posed by linear blend skinning with `pose` (no query,
/// no correction: what [`pose_frame`] starts from).
///
/// # Errors
/// An [`super::AnimError`] when the pose does not fit the rig.
pub fn skin_frame(d: &Dressed, pose: &Pose) -> crate::Result<(Vec<Vec3>, Vec<Vec3>)> {
    skin_with(d, &pose.skinning_transforms(&d.rig)?)
}

/// [`skin_frame`] with the pose's skinning transforms.
fn skin_with(
    d: &Dressed,
    transforms: &[nalgebra::Isometry3<f64>],
) -> crate::Result<(Vec<Vec3>, Vec<Vec3>)> {
    let skin = |positions: &[Vec3], w: &SkinWeights| {
        skin_positions(positions, w, transforms, SkinningMethod::Linear)
    };
    Ok((
        skin(d.body.positions.as_slice(), &d.body_weights)?,
        skin(d.garment.mesh.positions.as_slice(), &d.garment_weights)?,
    ))
}

/// One posed frame.
pub struct PosedFrame {
    /// The posed body.
    pub body: TriMesh,
    /// The posed garment (corrected when a correction was asked for).
    pub garment: Vec<Vec3>,
    /// The skinned garment, before any correction.
    pub skinned: Vec<Vec3>,
    /// With a correction, its displacement `garment - skinned` per vertex carried back into the
    /// rest pose by the inverse of the vertex's blended skinning rotation
    /// ([`super::blended_rotations`]): what warm-starts the next frame's correction
    /// ([`pose_frame_warm`]). `None` without a correction.
    pub rest_correction: Option<Vec<Vec3>>,
    /// Penetration figures (`frame`, `time` and `jitter` are unset; the caller sets them).
    pub report: FrameReport,
}

/// Poses body and garment with `pose` (linear blend skinning) and, when `correct` is given, runs
/// the correction pass with those options (see the module docs), started from the skinned garment
/// (a cold start; [`pose_frame_warm`] with `None`).
///
/// # Errors
/// As [`pose_frame_warm`].
pub fn pose_frame(
    d: &Dressed,
    pose: &Pose,
    correct: Option<&FitOptions>,
) -> crate::Result<PosedFrame> {
    pose_frame_warm(d, pose, correct, None)
}

/// As [`pose_frame`], the correction's fit started from `warm` when it is given: the previous
/// frame's [`PosedFrame::rest_correction`], carried into this pose by each vertex's blended
/// skinning rotation and added to the skinned garment, so that the correction moves with the
/// garment instead of starting over every frame. The fit's rest shape stays the skinned template
/// (the fit's [`FitInputs::initial`]); `warm` is ignored without `correct`. Whatever the start, no
/// vertex ends deeper inside the body than skinning left it.
///
/// # Errors
/// An [`super::AnimError`] when the pose does not fit the rig or `warm` does not hold one offset
/// per garment vertex ([`super::AnimError::LengthMismatch`]), a [`crate::query::QueryError`] when
/// the posed body cannot be queried, a [`crate::fit::FitError`] when the correction fails (e.g.
/// [`crate::fit::FitError::InitialNotFinite`] for a non-finite `warm`).
pub fn pose_frame_warm(
    d: &Dressed,
    pose: &Pose,
    correct: Option<&FitOptions>,
    warm: Option<&[Vec3]>,
) -> crate::Result<PosedFrame> {
    let transforms = pose.skinning_transforms(&d.rig)?;
    let (body_positions, skinned) = skin_with(d, &transforms)?;
    let body = d.body.with_positions(body_positions)?;
    let mut garment = skinned.clone();
    let query = SurfaceQuery::new(&body)?;
    let skinned_depths = depths(&query, &skinned)?;
    let before = Penetration::from_depths(&skinned_depths);
    let (mut after, mut iterations, mut kept_skinned, mut fit_report) = (None, None, 0, None);
    let mut rest_correction = None;
    if let Some(options) = correct {
        let rotations = blended_rotations(&d.garment_weights, &transforms)?;
        let initial = warm
            .map(|w| {
                if w.len() != skinned.len() {
                    return Err(AnimError::LengthMismatch {
                        what: "warm-start corrections (garment vertices)",
                        expected: skinned.len(),
                        got: w.len(),
                    });
                }
                Ok(skinned
                    .iter()
                    .zip(&rotations)
                    .zip(w)
                    .map(|((s, r), c)| s + r * c)
                    .collect::<Vec<Vec3>>())
            })
            .transpose()?;
        let posed = d.garment.with_positions(garment)?;
        let result = fit(
            &posed,
            FitInputs {
                targets: &posed.lines,
                prior: Some(&query),
                scan: None,
                silhouette: None,
                progress: None,
                interrupt: None,
                initial: initial.as_deref(),
            },
            options,
        )?;
        garment = result.template.mesh.positions.as_slice().to_vec();
        // Never deeper than skinning: what the fit leaves inside the body (its targets, the
        // posed lines, can lie inside it: a cuff skinned into the forearm) is projected onto
        // the clearance surface; a vertex still deeper than it was skinned keeps its skinned
        // position, so no vertex (and no frame) ends deeper than skinning left it.
        let none = vec![false; garment.len()];
        project_out(&query, &mut garment, &none, 0.0, options.clearance, 8)?;
        let mut corrected = depths(&query, &garment)?;
        for (i, (d, &was)) in corrected.iter_mut().zip(&skinned_depths).enumerate() {
            if *d > was {
                garment[i] = skinned[i];
                *d = was;
                kept_skinned += 1;
            }
        }
        after = Some(Penetration::from_depths(&corrected));
        iterations = Some(result.report.iterations);
        fit_report = Some(result.report);
        rest_correction = Some(
            garment
                .iter()
                .zip(&skinned)
                .zip(&rotations)
                .map(|((x, s), r)| r.transpose() * (x - s))
                .collect(),
        );
    }
    Ok(PosedFrame {
        body,
        garment,
        skinned,
        rest_correction,
        report: FrameReport {
            frame: 0,
            time: 0.0,
            before,
            after,
            iterations,
            kept_skinned,
            jitter: None,
            fit: fit_report,
        },
    })
}
