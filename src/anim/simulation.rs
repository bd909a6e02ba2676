//! The set-up of a cloth simulation of an animated garment (`simulation.json` of [`super::animate`]).
//!
//! Schema:
//! ```text
//! {
//!   "units": "decimetres, Y up, looking +Z",
//!   "category": "long-sleeve-upper",
//!   "frame_time": 0.1,                  // seconds between frames
//!   "frames": 20,                       // output frames
//!   "garment_rest": "garment_rest.obj", // paths relative to the output folder
//!   "garment_frames": "frames/garment_{frame:04}.obj",
//!   "collision_body": {
//!     "rest": "body_rest.obj",
//!     "frames": "frames/body_{frame:04}.obj"
//!   },
//!   "pinned": { "line": "waist", "vertices": [12, 13, ...] },  // line null, [] if none
//!   "seams": [ { "name": "side_L", "vertices": [...], "closed": false }, ... ],
//!   "springs": [ { "a": 3, "b": 4, "rest_length": 0.12, "kind": "along_seam" }, ... ]
//! }
//! ```
//! Vertex ids index the garment OBJ files (0-based); pinned vertices are those of the seam
//! `collar` when the garment has a collar sewn on, else of the `waist` line when the template has
//! one, else of the `neck` line; spring kinds are `along_seam`,
//! `across_seam`, `along_line`; rest lengths in dm, measured on the template as built.

use serde::{Deserialize, Serialize};

use crate::mesh::VertexId;
use crate::template::{Seam, Spring, Template};

/// The collision body of a [`Simulation`]: file paths relative to the output folder.
#[derive(Clone, Debug, Serialize)]
pub struct CollisionBody {
    /// The body in the rest pose.
    pub rest: String,
    /// The posed body per frame (`{frame:04}` stands for the frame index).
    pub frames: String,
}

/// Pinned garment vertices and the line they come from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Pinned {
    /// The line (`None` when the template has neither a waist nor a neck line).
    pub line: Option<String>,
    /// Its vertices (empty when `line` is `None`).
    pub vertices: Vec<VertexId>,
}

impl Pinned {
    /// The vertices of the `waist` line of `t`, else of its `neck` line, else none.
    pub fn of(t: &Template) -> Self {
        // A collar is sewn on the old neck: that seam is what the body holds, not the collar's
        // free top edge (which took the name `neck`).
        if let Some(seam) = t
            .seams
            .iter()
            .find(|s| s.name == crate::template::collar::COLLAR_SEAM)
        {
            return Self {
                line: Some(seam.name.clone()),
                vertices: seam.vertices.clone(),
            };
        }
        ["waist", "neck"]
            .iter()
            .find_map(|name| {
                let line = t.line(name)?;
                Some(Self {
                    line: Some(line.name.clone()),
                    vertices: line.vertices.clone()?,
                })
            })
            .unwrap_or(Self {
                line: None,
                vertices: Vec::new(),
            })
    }
}

/// `simulation.json` (schema in the module docs), as written.
#[derive(Clone, Debug, Serialize)]
pub struct Simulation<'a> {
    /// Units and frame of every position.
    pub units: &'static str,
    /// The garment category.
    pub category: &'static str,
    /// Seconds between frames.
    pub frame_time: f64,
    /// Output frames.
    pub frames: usize,
    /// The garment's rest shape.
    pub garment_rest: &'static str,
    /// The garment per frame.
    pub garment_frames: &'static str,
    /// The body to collide with.
    pub collision_body: CollisionBody,
    /// Pinned vertices.
    pub pinned: Pinned,
    /// The garment's seams.
    pub seams: &'a [Seam],
    /// The garment's springs.
    pub springs: &'a [Spring],
}

impl<'a> Simulation<'a> {
    /// The set-up for `garment` animated over `frames` frames `frame_time` seconds apart, with the
    /// file names [`super::animate`] writes.
    pub fn new(garment: &'a Template, frame_time: f64, frames: usize) -> Self {
        Self::with_garment_frames(garment, frame_time, frames, "frames/garment_{frame:04}.obj")
    }

    /// As [`Simulation::new`], the skinned garment's frames named by `garment_frames`.
    pub fn with_garment_frames(
        garment: &'a Template,
        frame_time: f64,
        frames: usize,
        garment_frames: &'static str,
    ) -> Self {
        Self {
            units: "decimetres, Y up, looking +Z",
            category: garment.category.name(),
            frame_time,
            frames,
            garment_rest: "garment_rest.obj",
            garment_frames,
            collision_body: CollisionBody {
                rest: "body_rest.obj".into(),
                frames: "frames/body_{frame:04}.obj".into(),
            },
            pinned: Pinned::of(garment),
            seams: &garment.seams,
            springs: &garment.springs,
        }
    }
}

/// A spring of a read `simulation.json`.
#[derive(Clone, Debug, Deserialize)]
pub struct SpringEntry {
    /// One end.
    pub a: u32,
    /// The other end.
    pub b: u32,
    /// Rest length (body units).
    pub rest_length: f64,
}

/// The collision body of a read `simulation.json`.
#[derive(Clone, Debug, Deserialize)]
pub struct CollisionBodyEntry {
    /// The body's rest shape, relative to the file's folder.
    pub rest: String,
    /// Its frames (`{frame:04}` for the frame index).
    pub frames: String,
}

/// Pinned vertices of a read `simulation.json`.
#[derive(Clone, Debug, Deserialize)]
pub struct PinnedEntry {
    /// Their vertex ids.
    pub vertices: Vec<u32>,
}

/// `simulation.json` as read back (the fields a simulator needs; unknown fields are ignored).
#[derive(Clone, Debug, Deserialize)]
pub struct SimulationFile {
    /// Seconds between frames.
    pub frame_time: f64,
    /// Frames.
    pub frames: usize,
    /// The garment category (for names).
    #[serde(default)]
    pub category: String,
    /// The garment's rest shape, relative to the file's folder.
    pub garment_rest: String,
    /// The skinned garment per frame (`{frame:04}`): the pins' driver and the start.
    pub garment_frames: String,
    /// The body, if any.
    pub collision_body: Option<CollisionBodyEntry>,
    /// Pinned vertices.
    pub pinned: PinnedEntry,
    /// Springs.
    #[serde(default)]
    pub springs: Vec<SpringEntry>,
}

/// `pattern` with `{frame:04}` replaced by `frame` in four digits.
pub fn frame_path(pattern: &str, frame: usize) -> String {
    pattern.replace("{frame:04}", &format!("{frame:04}"))
}
