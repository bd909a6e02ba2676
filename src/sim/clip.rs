//! A garment simulated over a clip: the body and the pins' driver given per frame, the cloth
//! stepped from frame to frame.

use super::{Cloth, ClothSpec, CollisionBody, FrameStats, SimError, SimOptions};
use crate::interrupt::Interrupt;
use crate::math::Vec3;
use crate::mesh::TriMesh;

/// What [`simulate_clip`] simulates; positions in body units.
#[derive(Clone, Copy)]
pub struct Clip<'a> {
    /// The garment.
    pub cloth: ClothSpec<'a>,
    /// Seconds between frames.
    pub frame_time: f64,
    /// Per frame, a position for every garment vertex that the pinned vertices follow (the
    /// skinned garment); frame 0 is also where the cloth starts.
    pub drivers: &'a [Vec<Vec3>],
    /// The body (any pose: its triangles are what counts) and its vertices per frame, one pose per
    /// driver frame; `None`: no collision body.
    pub body: Option<(&'a TriMesh, &'a [Vec<Vec3>])>,
    /// Asked once per frame: a stop request ends the simulation with [`SimError::Interrupted`].
    pub interrupt: Option<&'a Interrupt>,
}

/// Called after each simulated frame with its index and figures.
pub type FrameProgress<'a> = &'a dyn Fn(usize, &FrameStats);

/// One simulated frame.
#[derive(Clone, Debug)]
pub struct SimFrame {
    /// Garment positions, body units.
    pub positions: Vec<Vec3>,
    /// What the frame's substeps did (frame 0: the start, no iterations).
    pub stats: FrameStats,
}

/// Simulates `clip`: the cloth starts at frame 0's driver (pushed out of the body to the
/// clearance where the driver is inside it), settles for [`SimOptions::settle_frames`] frames
/// with the body and pins held at frame 0, starts again at rest, and is stepped frame by frame, the pins moving to
/// each frame's driver, the body from one frame's pose to the next. `progress` is called after
/// every frame with its index and figures. Deterministic: the same inputs give the same bytes.
///
/// # Errors
/// [`SimError::Interrupted`] when the interrupt is requested, [`SimError::InvalidOption`] for no
/// frames or bad options, [`SimError::LengthMismatch`] when a
/// driver or body frame does not fit, and the errors of [`Cloth::new`] and [`Cloth::step_frame`].
pub fn simulate_clip(
    clip: &Clip<'_>,
    options: &SimOptions,
    progress: Option<FrameProgress<'_>>,
) -> Result<Vec<SimFrame>, SimError> {
    let Some(first) = clip.drivers.first() else {
        return Err(SimError::InvalidOption("the clip has no frames".into()));
    };
    if let Some((_, bodies)) = clip.body {
        if bodies.len() != clip.drivers.len() {
            return Err(SimError::LengthMismatch {
                what: "body frames (one per garment frame)",
                expected: clip.drivers.len(),
                got: bodies.len(),
            });
        }
    }
    let mut cloth = Cloth::new(clip.cloth, clip.frame_time, options)?;
    cloth.set_positions(first)?;
    let collision = clip.body.map(|(mesh, _)| CollisionBody::whole(mesh));
    let pinned: Vec<usize> = cloth.pinned().map(|v| v.idx()).collect();
    let pins_of = |frame: &[Vec3]| -> Result<Vec<Vec3>, SimError> {
        let expected = clip.cloth.rest.len();
        if frame.len() != expected {
            return Err(SimError::LengthMismatch {
                what: "driver positions (one per garment vertex)",
                expected,
                got: frame.len(),
            });
        }
        Ok(pinned.iter().map(|&p| frame[p]).collect())
    };
    let mut start = FrameStats::default();
    if let (Some(c), Some((_, bodies))) = (&collision, clip.body) {
        start.contacts = cloth.push_out(c, &bodies[0])?;
    }
    // Settling: the driver's first frame can be far from a rest state (skinning stretches edges
    // several times their length); the cloth relaxes with the body and pins held at frame 0,
    // then starts at rest.
    // The collision body moving from frame `a`'s pose to frame `b`'s.
    let body_between = |a: usize, b: usize| match (&collision, clip.body) {
        (Some(c), Some((_, bodies))) => Some((c, bodies[a].as_slice(), bodies[b].as_slice())),
        _ => None,
    };
    let pins0 = pins_of(first)?;
    for _ in 0..options.settle_frames {
        let s = cloth.step_frame(body_between(0, 0), &pins0)?;
        start.iterations += s.iterations;
        start.energy_rose |= s.energy_rose;
        start.inside = s.inside;
        start.max_depth = s.max_depth;
    }
    cloth.stop();
    start.worst_stretch = cloth.worst_stretch();
    if let Some(p) = progress {
        p(0, &start);
    }
    let mut frames = Vec::with_capacity(clip.drivers.len());
    frames.push(SimFrame {
        positions: cloth.positions(),
        stats: start,
    });
    for f in 1..clip.drivers.len() {
        if clip.interrupt.is_some_and(Interrupt::requested) {
            return Err(SimError::Interrupted);
        }
        let pins = pins_of(&clip.drivers[f])?;
        let stats = cloth.step_frame(body_between(f - 1, f), &pins)?;
        if let Some(p) = progress {
            p(f, &stats);
        }
        frames.push(SimFrame {
            positions: cloth.positions(),
            stats,
        });
    }
    Ok(frames)
}
