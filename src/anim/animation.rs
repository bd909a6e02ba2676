//! An animated garment: a garment template skinned to a rig and driven by a motion, with an
//! optional per-frame collision correction, written as OBJ frames, a skinned glTF and a simulation
//! set-up.
//!
//! **Pipeline.** The body's skin weights come from the rig's weights file; the garment's are
//! transferred through the template's `body_map` ([`super::transfer_weights`], default options;
//! [`Dressed::load`]). A BVH clip is retargeted onto the rig ([`motion_for`]). Every output frame
//! poses the body and the garment by linear blend skinning ([`super::pose_frame`]). With a
//! correction, an ARAP pass ([`crate::fit::fit`]) on the posed garment, with its own posed feature
//! lines as hard targets and the posed body as prior, pushes out what skinning collapsed into the
//! body. By default ([`CorrectionStart::Cold`]) each frame's pass starts from the skinned garment;
//! [`CorrectionStart::Warm`] starts it from the previous frame's correction carried along by the
//! skinning rotations ([`super::pose_frame_warm`]). Warm is not the default because, measured on
//! the bundled clip at the default 40 iterations, the carried correction accumulates from frame
//! to frame (the pass stops at its cap and does not pull it back) and the mean frame-to-frame
//! jitter doubles (2.49 against 1.20 mm, long-sleeve upper, frames 0..240 at 10 fps).
//!
//! **Units and frame.** Body frame throughout: decimetres, Y up, the character looking towards +Z;
//! times in seconds. The glTF is in metres (the glTF unit).
//!
//! **In memory.** [`animate_frames`] runs the frame loop of [`animate`] and returns the frames
//! (posed body, posed and corrected garment, report) instead of writing them: the frames
//! [`animate`] writes are those frames, and the Python bindings' `animate` returns them.
//!
//! **Output folder** of [`animate`] (all files written atomically):
//! - `frames/body_NNNN.obj`, `frames/garment_NNNN.obj`: output frame `NNNN` (0-based, 4 digits)
//!   at `NNNN * frame_time` seconds; garment frames keep the template's polygons and vertex ids
//!   (corrected when a correction is asked for).
//! - `body_rest.obj`, `garment_rest.obj`: the rest (bind) shapes.
//! - `garment.glb`: the skinned garment (LBS weights, 4 influences), the skeleton and the animation
//!   (uncorrected: the correction is not a skinning transform).
//! - `penetration.json`: `{"frame_time", "correction_start", "frames": [FrameReport...]}`
//!   (`correction_start`: `"warm"`, `"cold"`, or `null` without a correction), each with the penetration
//!   of the garment vertices into the posed body before (and after, with a correction) the
//!   correction: `max` and `mean` of `max(0, -signed_distance)` over all garment vertices (dm) and
//!   `inside`, the count of vertices with a negative signed distance ([`FrameReport`]).
//! - `simulation.json`: the set-up of a cloth simulation ([`Simulation`], schema in
//!   [`super::simulation`]).
//! - `frames.png`: body and garment at the first, middle and last frame, front view.

use std::ops::Range;
use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use super::dressed::{pose_frame_warm, Dressed};
use super::penetration::FrameReport;
use super::simulation::Simulation;
use super::{glb_bytes, retarget, AnimError, Bvh, GlbScene, Motion, RetargetOptions, Rig};
use crate::fit::FitOptions;
use crate::interrupt::Interrupt;
use crate::io::atomic::Transaction;
use crate::io::obj::encode_obj_polygons;
use crate::io::trimesh_fill;
use crate::io::FileError;
use crate::math::Vec3;
use crate::mesh::Polygons;
use crate::render::{encode_png, render_panels, Framing, Scene, View};
use crate::template::stage_json;

/// Parses `A..B` (two unsigned decimal integers, `A < B`) into the half-open range `A..B`.
///
/// # Errors
/// A message naming the text when it is not of that form, or when the range is empty.
pub fn parse_frame_range(s: &str) -> Result<Range<usize>, String> {
    let bad = || format!("expected A..B with whole numbers A < B (e.g. 0..240), got {s:?}");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let number = |t: &str| {
        if t.is_empty() || !t.bytes().all(|c| c.is_ascii_digit()) {
            return Err(bad());
        }
        t.parse::<usize>().map_err(|_| bad())
    };
    let (a, b) = (number(a)?, number(b)?);
    if a >= b {
        return Err(format!(
            "frame range {a}..{b} is empty: the end (exclusive) must be greater than the start"
        ));
    }
    Ok(a..b)
}

/// Retargets `clip` (read from `path`) onto `rig` over `frames` (default: all) at `fps` (default:
/// the clip's).
///
/// # Errors
/// An [`AnimError::InvalidOption`] naming the clip's length when the range is empty or beyond the
/// clip; the errors of [`retarget()`].
pub fn motion_for(
    clip: &Bvh,
    path: &Path,
    rig: &Rig,
    frames: Option<Range<usize>>,
    fps: Option<f64>,
) -> Result<Motion, AnimError> {
    let n = clip.n_frames();
    if let Some(r) = &frames {
        if r.start >= r.end || r.end > n {
            return Err(AnimError::InvalidOption(format!(
                "--frames {}..{} is not within {}, which has {n} frames (use A..B with A < B <= {n})",
                r.start,
                r.end,
                path.display()
            )));
        }
    }
    retarget(
        clip,
        rig,
        &RetargetOptions {
            frames,
            fps,
            ..RetargetOptions::default()
        },
    )
}

/// Where each frame's correction starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CorrectionStart {
    /// From the skinned garment plus the previous frame's correction, carried into the new pose by
    /// each vertex's blended skinning rotation ([`super::pose_frame_warm`]); the first frame
    /// starts cold.
    Warm,
    /// From the skinned garment at every frame.
    #[default]
    Cold,
}

/// The iteration cap of each frame's correction pass by default (`darts animate
/// --correct-iters`, the Python bindings' `animate`).
pub const CORRECTION_ITERATIONS: usize = 40;

/// What [`animate_frames`] does at every frame besides skinning.
#[derive(Clone, Debug, Default)]
pub struct AnimateOptions {
    /// The correction pass's options (see the module docs); `None`: skinning only.
    pub correct: Option<FitOptions>,
    /// Where each frame's correction starts (unused without a correction).
    pub start: CorrectionStart,
}

impl AnimateOptions {
    /// The correction of `darts animate --correct`: the default fit options with
    /// `max_iterations` iterations (e.g. [`CORRECTION_ITERATIONS`]), started as `start` says.
    pub fn corrected(max_iterations: usize, start: CorrectionStart) -> Self {
        Self {
            correct: Some(FitOptions {
                max_iterations,
                ..FitOptions::default()
            }),
            start,
        }
    }
}

/// One output frame of an animation, in memory.
#[derive(Clone, Debug)]
pub struct AnimFrame {
    /// The posed body's vertices (the rest body's triangles).
    pub body: Vec<Vec3>,
    /// The posed garment's vertices (corrected with a correction; the template's polygons).
    pub garment: Vec<Vec3>,
    /// Its report: `frame` is the output frame `k` (0 at the motion's first pose), `time` is
    /// `k * frame_time`, `jitter` the mean change of the correction since frame `k - 1`.
    pub report: FrameReport,
}

/// `penetration.json`.
#[derive(Serialize)]
struct PenetrationFile<'a> {
    frame_time: f64,
    correction_start: Option<CorrectionStart>,
    frames: &'a [FrameReport],
}

/// What [`animate`] wrote.
#[derive(Clone, Debug)]
pub struct Animation {
    /// Seconds between frames.
    pub frame_time: f64,
    /// One report per output frame.
    pub frames: Vec<FrameReport>,
    /// Wall time of the frame loop, seconds.
    pub seconds: f64,
    /// Where each frame's correction started (`None` without a correction).
    pub correction_start: Option<CorrectionStart>,
}

/// Poses `d` at every pose of `motion` as `options` say (the frames of [`animate`], in memory):
/// linear blend skinning, and with a correction the pass of the module docs, started cold or warm,
/// each frame's report with its jitter. `interrupt` is asked before each frame; `progress`, when
/// given, is called after each frame with its report.
///
/// # Errors
/// An [`AnimError::InvalidOption`] when the motion has no frames, an [`AnimError::Interrupted`]
/// when `interrupt` asks to stop; the errors of [`pose_frame_warm`].
pub fn animate_frames(
    d: &Dressed,
    motion: &Motion,
    options: &AnimateOptions,
    interrupt: Option<&Interrupt>,
    progress: Option<&dyn Fn(&FrameReport)>,
) -> crate::Result<Vec<AnimFrame>> {
    let mut frames = Vec::with_capacity(motion.poses.len());
    visit_frames(d, motion, options, interrupt, |frame| {
        if let Some(p) = progress {
            p(&frame.report);
        }
        frames.push(frame);
        Ok(())
    })?;
    Ok(frames)
}

/// The frame loop of [`animate_frames`], each frame handed to `visit` as it is made (so that
/// [`animate_from`] writes a frame and drops it).
///
/// # Errors
/// As [`animate_frames`]; the errors of `visit`.
fn visit_frames(
    d: &Dressed,
    motion: &Motion,
    options: &AnimateOptions,
    interrupt: Option<&Interrupt>,
    mut visit: impl FnMut(AnimFrame) -> crate::Result<()>,
) -> crate::Result<()> {
    if motion.poses.is_empty() {
        return Err(AnimError::InvalidOption("the motion has no frames".into()).into());
    }
    let correct = options.correct.as_ref();
    let mut last_correction: Option<Vec<Vec3>> = None;
    let mut warm: Option<Vec<Vec3>> = None;
    for (k, pose) in motion.poses.iter().enumerate() {
        if interrupt.is_some_and(Interrupt::requested) {
            return Err(AnimError::Interrupted { frames: k }.into());
        }
        let mut frame = pose_frame_warm(d, pose, correct, warm.as_deref())?;
        if options.start == CorrectionStart::Warm {
            warm = frame.rest_correction.take();
        }
        frame.report.frame = k;
        frame.report.time = k as f64 * motion.frame_time;
        if correct.is_some() {
            let correction: Vec<Vec3> = frame
                .garment
                .iter()
                .zip(&frame.skinned)
                .map(|(x, s)| x - s)
                .collect();
            frame.report.jitter = Some(match &last_correction {
                Some(prev) => mean_change(prev, &correction),
                None => 0.0,
            });
            last_correction = Some(correction);
        }
        visit(AnimFrame {
            body: frame.body.positions.into_inner(),
            garment: frame.garment,
            report: frame.report,
        })?;
    }
    Ok(())
}

/// The fixed names `darts animate` and `darts simulate` write into their output folder (besides
/// `frames/` and `report.json`): found there, they are another run's outputs
/// ([`crate::io::atomic::check_run_folder`]).
pub const ANIMATION_OUTPUTS: &[&str] = &[
    "frames.png",
    "garment.glb",
    "garment_skinned.glb",
    "garment.pc2",
    "simulation.json",
    "penetration.json",
    "garment_rest.obj",
    "body_rest.obj",
];

/// Poses `d` at every pose of `motion` (with the correction pass when `correct` is given, started
/// from the skinned garment: [`CorrectionStart::Cold`]) and writes every output file of the module docs into
/// `out`. `progress`, when given, is called after each frame with its report.
///
/// # Errors
/// As [`animate_from`].
pub fn animate(
    d: &Dressed,
    motion: &Motion,
    correct: Option<&FitOptions>,
    out: &Path,
    progress: Option<&dyn Fn(&FrameReport)>,
) -> crate::Result<Animation> {
    animate_from(d, motion, correct, CorrectionStart::Cold, out, progress)
}

/// As [`animate`], each frame's correction started as `start` says: writes the frames of
/// [`animate_frames`].
///
/// # Errors
/// An [`AnimError::InvalidOption`] when the motion has no frames; a [`FileError`] when a file
/// cannot be written; the errors of [`pose_frame_warm`].
pub fn animate_from(
    d: &Dressed,
    motion: &Motion,
    correct: Option<&FitOptions>,
    start: CorrectionStart,
    out: &Path,
    progress: Option<&dyn Fn(&FrameReport)>,
) -> crate::Result<Animation> {
    let n = motion.poses.len();
    if n == 0 {
        return Err(AnimError::InvalidOption("the motion has no frames".into()).into());
    }
    // Every file appears at the end, all together, or none does (an error or an interrupt
    // removes what was staged and the folders made for it).
    let mut tx = Transaction::new();
    let frames_dir = out.join("frames");
    tx.create_dir_all(&frames_dir)?;
    stage_rest_shapes(&mut tx, d, out)?;
    let polygons = &d.garment.polygons;
    let body_polygons = Polygons::from_triangles(&d.body.triangle_indices());

    let mut shown = vec![0, n / 2, n - 1];
    shown.dedup();
    let mut pictures: Vec<(String, Scene)> = Vec::new();
    let mut reports = Vec::with_capacity(n);
    let clock = Instant::now();
    let options = AnimateOptions {
        correct: correct.cloned(),
        start,
    };
    visit_frames(d, motion, &options, None, |frame| {
        let k = frame.report.frame;
        tx.write(&frames_dir.join(format!("body_{k:04}.obj")), |w| {
            encode_obj_polygons(w, &frame.body, &body_polygons)
        })?;
        tx.write(&frames_dir.join(format!("garment_{k:04}.obj")), |w| {
            encode_obj_polygons(w, &frame.garment, polygons)
        })?;
        if shown.contains(&k) {
            let mut scene = Scene::new();
            scene.add_mesh(&d.body.with_positions(frame.body)?, [225, 222, 218]);
            scene.add_mesh(
                &d.garment.mesh.with_positions(frame.garment)?,
                [90, 140, 210],
            );
            pictures.push((format!("frame {k} ({:.2} s)", frame.report.time), scene));
        }
        if let Some(p) = progress {
            p(&frame.report);
        }
        reports.push(frame.report);
        Ok(())
    })?;
    let seconds = clock.elapsed().as_secs_f64();
    let correction_start = correct.map(|_| start);

    stage_json(
        &mut tx,
        &out.join("penetration.json"),
        &PenetrationFile {
            frame_time: motion.frame_time,
            correction_start,
            frames: &reports,
        },
    )?;
    tx.write_bytes(&out.join("garment.glb"), &skinned_glb(d, motion)?)?;
    stage_json(
        &mut tx,
        &out.join("simulation.json"),
        &Simulation::new(&d.garment, motion.frame_time, n),
    )?;
    let view = View::front().with_size(360, 720);
    let png = out.join("frames.png");
    let picture = render_panels(&pictures, &view, pictures.len(), Framing::Shared);
    tx.write_bytes(
        &png,
        &encode_png(&picture).map_err(|e| FileError::io(&png, e))?,
    )?;
    tx.commit()?;
    Ok(Animation {
        frame_time: motion.frame_time,
        frames: reports,
        seconds,
        correction_start,
    })
}

/// Stages `body_rest.obj` and `garment_rest.obj` (the rest, bind, shapes) in `out`.
///
/// # Errors
/// A [`FileError`] when a file cannot be staged.
pub(crate) fn stage_rest_shapes(
    tx: &mut Transaction,
    d: &Dressed,
    out: &Path,
) -> crate::Result<()> {
    let body_rest = out.join("body_rest.obj");
    tx.write(&body_rest, trimesh_fill(&body_rest, &d.body)?)?;
    let (rest, polygons) = (d.garment.mesh.positions.as_slice(), &d.garment.polygons);
    tx.write(&out.join("garment_rest.obj"), |w| {
        encode_obj_polygons(w, rest, polygons)
    })?;
    Ok(())
}

/// The skinned garment of `d` with its skeleton and `motion` as a GLB ([`glb_bytes`]).
///
/// # Errors
/// The errors of [`glb_bytes`].
pub(crate) fn skinned_glb(d: &Dressed, motion: &Motion) -> Result<Vec<u8>, AnimError> {
    glb_bytes(&GlbScene {
        name: d.garment.category.name(),
        mesh: &d.garment.mesh,
        rig: &d.rig,
        weights: &d.garment_weights,
        motion: Some(motion),
    })
}

/// The mean over vertices of `|b_i - a_i|`.
fn mean_change(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (y - x).norm()).sum::<f64>() / a.len().max(1) as f64
}
