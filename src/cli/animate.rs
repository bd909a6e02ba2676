//! `darts animate`: a garment template skinned to a rig and driven by a BVH clip, with an optional
//! per-frame collision correction, written as OBJ frames, a skinned glTF and a simulation set-up.
//!
//! **Pipeline.** The body's skin weights come from the rig's weights file; the garment's are
//! transferred through the template's `body_map` ([`transfer_weights`], default options). The clip
//! is retargeted onto the rig ([`retarget`]) over `--frames` at `--fps`. Every output frame poses
//! the body and the garment by linear blend skinning. With `--correct`, an ARAP pass
//! ([`darts::fit::fit`]) on the posed garment, with its own posed feature lines as hard targets
//! (so lines stay where skinning put them) and the posed body as prior, pushes out what skinning
//! collapsed into the body (default [`FitOptions`] with `--correct-iters` iterations).
//!
//! **Units and frame.** Body frame throughout: decimetres, Y up, the character looking towards +Z;
//! times in seconds. The glTF is in metres (the glTF unit).
//!
//! **Output folder** (all files written atomically):
//! - `frames/body_NNNN.obj`, `frames/garment_NNNN.obj`: output frame `NNNN` (0-based, 4 digits)
//!   at `NNNN * frame_time` seconds; garment frames keep the template's polygons and vertex ids
//!   (corrected when `--correct`).
//! - `body_rest.obj`, `garment_rest.obj`: the rest (bind) shapes.
//! - `garment.glb`: the skinned garment (LBS weights, 4 influences), the skeleton and the animation
//!   (uncorrected: the correction is not a skinning transform).
//! - `penetration.json`: `{"frame_time", "frames": [FrameReport...]}`, each with the penetration
//!   of the garment vertices into the posed body before (and after, with `--correct`) the
//!   correction: `max` and `mean` of `max(0, -signed_distance)` over all garment vertices (dm) and
//!   `inside`, the count of vertices with a negative signed distance.
//! - `simulation.json`: the set-up of a cloth simulation, schema:
//!   ```text
//!   {
//!     "units": "decimetres, Y up, looking +Z",
//!     "category": "long-sleeve-upper",
//!     "frame_time": 0.1,                  // seconds between frames
//!     "frames": 20,                       // output frames
//!     "garment_rest": "garment_rest.obj", // paths relative to the output folder
//!     "garment_frames": "frames/garment_{frame:04}.obj",
//!     "collision_body": {
//!       "rest": "body_rest.obj",
//!       "frames": "frames/body_{frame:04}.obj"
//!     },
//!     "pinned": { "line": "waist", "vertices": [12, 13, ...] },  // line null, [] if none
//!     "seams": [ { "name": "side_L", "vertices": [...], "closed": false }, ... ],
//!     "springs": [ { "a": 3, "b": 4, "rest_length": 0.12, "kind": "along_seam" }, ... ]
//!   }
//!   ```
//!   Vertex ids index the garment OBJ files (0-based); pinned vertices are those of the `waist`
//!   line when the template has one, else of the `neck` line; spring kinds are `along_seam`,
//!   `across_seam`, `along_line`; rest lengths in dm, measured on the template as built.
//! - `frames.png`: body and garment at the first, middle and last frame, front view.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

use darts::anim::{
    retarget, skin_positions, transfer_weights, write_glb, AnimError, Bvh, GlbScene, JointSource,
    Motion, Pose, RetargetOptions, Rig, SkinWeights, SkinningMethod, TransferOptions,
};
use darts::error::FileError;
use darts::fit::{fit, FitInputs, FitOptions};
use darts::mesh::{TriMesh, Vec3, VertexId};
use darts::query::SurfaceQuery;
use darts::render::{render_panels, save_png, Framing, Scene, View};
use darts::template::garment::write_json;
use darts::template::{Category, Seam, Spring, Template};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

/// `darts animate` options.
#[derive(clap::Args, Debug, Clone)]
pub struct AnimateArgs {
    /// Folder holding `<category>.obj/.json` (the template library or a `darts fit` output).
    #[arg(long)]
    pub garment: PathBuf,
    /// Garment category (e.g. long-sleeve-upper, long-pants, skirt).
    #[arg(long)]
    pub category: String,
    /// The BVH clip.
    #[arg(long)]
    pub motion: PathBuf,
    /// Source frames `A..B` (half-open BVH frame indices); default: the whole clip.
    #[arg(long, value_parser = parse_frames)]
    pub frames: Option<Range<usize>>,
    /// Output frame rate (frames per second); default: the clip's.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Push the garment out of the body every frame with an ARAP pass (body as prior).
    #[arg(long)]
    pub correct: bool,
    /// Iteration cap of each correction pass.
    #[arg(long, default_value_t = 40)]
    pub correct_iters: usize,
    /// The body in the rig's rest pose (decimetres, Y up).
    #[arg(long, default_value = "data/makehuman/body_apose.obj")]
    pub body: PathBuf,
    /// The rig (MPFB JSON).
    #[arg(long, default_value = "data/makehuman/rig.cmu_mb.json")]
    pub rig: PathBuf,
    /// The body's skin weights for the rig (MPFB/Anny JSON).
    #[arg(long, default_value = "data/makehuman/weights.cmu_mb.json")]
    pub weights: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Parses `A..B` (two unsigned decimal integers, `A < B`) into the half-open range `A..B`.
pub fn parse_frames(s: &str) -> Result<Range<usize>, String> {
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
/// the clip's). A range beyond the clip is an [`AnimError::InvalidOption`] naming the clip's
/// length; so is an empty range.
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
    pub fn load(body: &Path, rig: &Path, weights: &Path, garment: Template) -> darts::Result<Self> {
        let body = darts::io::read_trimesh(body)?;
        let joints_path = rig.with_file_name("rig_joints.json");
        let joints = joints_path
            .exists()
            .then(|| darts::anim::rig::RigJoints::from_json_file(&joints_path))
            .transpose()?;
        let source = match &joints {
            Some(joints) => JointSource::Base {
                body: body.positions.as_slice(),
                joints,
            },
            None => JointSource::DefaultPositions,
        };
        let rig = Rig::from_json_file(rig, source)?;
        let (body_weights, _) = SkinWeights::from_json_file(weights, &rig, body.n_vertices())?;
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

/// How deep garment vertices sit inside the body.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Penetration {
    /// Largest `max(0, -signed_distance)`, dm.
    pub max: f64,
    /// Mean of `max(0, -signed_distance)` over all garment vertices, dm.
    pub mean: f64,
    /// Vertices with a negative signed distance.
    pub inside: usize,
}

impl Penetration {
    /// The penetration of `points` into the surface of `body` (pseudonormal sign). O(n log F).
    pub fn of(body: &SurfaceQuery, points: &[Vec3]) -> darts::Result<Self> {
        let depths: Vec<f64> = body
            .signed_distances(points)?
            .iter()
            .map(|s| (-s.signed_distance).max(0.0))
            .collect();
        Ok(Self {
            max: depths.iter().copied().fold(0.0, f64::max),
            mean: depths.iter().sum::<f64>() / depths.len().max(1) as f64,
            inside: depths.iter().filter(|&&d| d > 0.0).count(),
        })
    }
}

/// What happened at one output frame.
#[derive(Clone, Debug, Serialize)]
pub struct FrameReport {
    /// Output frame index (0-based).
    pub frame: usize,
    /// Time, seconds.
    pub time: f64,
    /// Penetration of the skinned garment.
    pub before: Penetration,
    /// Penetration after the correction (with `--correct`).
    pub after: Option<Penetration>,
    /// Iterations of the correction.
    pub iterations: Option<usize>,
}

/// One posed frame.
pub struct PosedFrame {
    /// The posed body.
    pub body: TriMesh,
    /// The posed garment (corrected when a correction was asked for).
    pub garment: Vec<Vec3>,
    /// Penetration figures (`frame` and `time` are 0; the caller sets them).
    pub report: FrameReport,
}

/// Poses body and garment with `pose` (linear blend skinning) and, when `correct` is given, runs
/// the correction pass with those options (see the module docs).
pub fn pose_frame(
    d: &Dressed,
    pose: &Pose,
    correct: Option<&FitOptions>,
) -> darts::Result<PosedFrame> {
    let transforms = pose.skinning_transforms(&d.rig)?;
    let skin = |positions: &[Vec3], w: &SkinWeights| {
        skin_positions(positions, w, &transforms, SkinningMethod::Linear)
    };
    let body_positions = skin(d.body.positions.as_slice(), &d.body_weights)?;
    let body = d.body.with_positions(body_positions)?;
    let mut garment = skin(d.garment.mesh.positions.as_slice(), &d.garment_weights)?;
    let query = SurfaceQuery::new(&body)?;
    let before = Penetration::of(&query, &garment)?;
    let (mut after, mut iterations) = (None, None);
    if let Some(options) = correct {
        let posed = d.garment.with_positions(garment)?;
        let result = fit(
            &posed,
            FitInputs {
                targets: &posed.lines,
                prior: Some(&query),
                scan: None,
                silhouette: None,
                progress: None,
            },
            options,
        )?;
        garment = result.template.mesh.positions.as_slice().to_vec();
        after = Some(Penetration::of(&query, &garment)?);
        iterations = Some(result.report.iterations);
    }
    Ok(PosedFrame {
        body,
        garment,
        report: FrameReport {
            frame: 0,
            time: 0.0,
            before,
            after,
            iterations,
        },
    })
}

/// The collision body of `simulation.json`.
#[derive(Serialize)]
struct CollisionBody {
    rest: String,
    frames: String,
}

/// Pinned garment vertices and the line they come from.
#[derive(Serialize)]
struct Pinned {
    line: Option<String>,
    vertices: Vec<VertexId>,
}

/// `simulation.json` (schema in the module docs).
#[derive(Serialize)]
struct Simulation<'a> {
    units: &'static str,
    category: &'static str,
    frame_time: f64,
    frames: usize,
    garment_rest: &'static str,
    garment_frames: &'static str,
    collision_body: CollisionBody,
    pinned: Pinned,
    seams: &'a [Seam],
    springs: &'a [Spring],
}

/// `penetration.json`.
#[derive(Serialize)]
struct PenetrationFile<'a> {
    frame_time: f64,
    frames: &'a [FrameReport],
}

/// The vertices of the `waist` line, else of the `neck` line, else none.
fn pinned(t: &Template) -> Pinned {
    ["waist", "neck"]
        .iter()
        .find_map(|name| {
            let line = t.line(name)?;
            Some(Pinned {
                line: Some(line.name.clone()),
                vertices: line.vertices.clone()?,
            })
        })
        .unwrap_or(Pinned {
            line: None,
            vertices: Vec::new(),
        })
}

/// What [`animate`] wrote.
pub struct Animation {
    /// Seconds between frames.
    pub frame_time: f64,
    /// One report per output frame.
    pub frames: Vec<FrameReport>,
    /// Wall time of the frame loop, seconds.
    pub seconds: f64,
}

/// Writes every output file of the module docs for `motion` into `out`.
pub fn animate(
    d: &Dressed,
    motion: &Motion,
    correct: Option<&FitOptions>,
    out: &Path,
) -> darts::Result<Animation> {
    let n = motion.poses.len();
    if n == 0 {
        return Err(AnimError::InvalidOption("the motion has no frames".into()).into());
    }
    let frames_dir = out.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|e| FileError::io(&frames_dir, e))?;
    darts::io::write_trimesh(&out.join("body_rest.obj"), &d.body)?;
    let polygons = &d.garment.polygons;
    darts::io::obj::write_obj_polygons(
        &out.join("garment_rest.obj"),
        d.garment.mesh.positions.as_slice(),
        polygons,
    )?;

    let mut shown = vec![0, n / 2, n - 1];
    shown.dedup();
    let mut pictures: Vec<(String, Scene)> = Vec::new();
    let mut reports = Vec::with_capacity(n);
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>20} [{bar:30}] {pos}/{len} frames  {msg}")
            .expect("the progress template is valid")
            .progress_chars("=> "),
    );
    bar.set_prefix(d.garment.category.name());
    let start = Instant::now();
    for (k, pose) in motion.poses.iter().enumerate() {
        let mut frame = pose_frame(d, pose, correct)?;
        frame.report.frame = k;
        frame.report.time = k as f64 * motion.frame_time;
        darts::io::write_trimesh(&frames_dir.join(format!("body_{k:04}.obj")), &frame.body)?;
        darts::io::obj::write_obj_polygons(
            &frames_dir.join(format!("garment_{k:04}.obj")),
            &frame.garment,
            polygons,
        )?;
        if shown.contains(&k) {
            let garment = d.garment.mesh.with_positions(frame.garment.clone())?;
            let mut scene = Scene::new();
            scene.add_mesh(&frame.body, [225, 222, 218]);
            scene.add_mesh(&garment, [90, 140, 210]);
            pictures.push((format!("frame {k} ({:.2} s)", frame.report.time), scene));
        }
        bar.set_message(format!("max depth {:.3} dm", frame.report.before.max));
        bar.inc(1);
        reports.push(frame.report);
    }
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    write_json(
        &out.join("penetration.json"),
        &PenetrationFile {
            frame_time: motion.frame_time,
            frames: &reports,
        },
    )?;
    write_glb(
        &out.join("garment.glb"),
        &GlbScene {
            name: d.garment.category.name(),
            mesh: &d.garment.mesh,
            rig: &d.rig,
            weights: &d.garment_weights,
            motion: Some(motion),
        },
    )?;
    write_json(
        &out.join("simulation.json"),
        &Simulation {
            units: "decimetres, Y up, looking +Z",
            category: d.garment.category.name(),
            frame_time: motion.frame_time,
            frames: n,
            garment_rest: "garment_rest.obj",
            garment_frames: "frames/garment_{frame:04}.obj",
            collision_body: CollisionBody {
                rest: "body_rest.obj".into(),
                frames: "frames/body_{frame:04}.obj".into(),
            },
            pinned: pinned(&d.garment),
            seams: &d.garment.seams,
            springs: &d.garment.springs,
        },
    )?;
    let view = View::front().with_size(360, 720);
    save_png(
        &out.join("frames.png"),
        &render_panels(&pictures, &view, pictures.len(), Framing::Shared),
    )?;
    Ok(Animation {
        frame_time: motion.frame_time,
        frames: reports,
        seconds,
    })
}

/// Runs `darts animate` (see the module docs) and prints a penetration table.
pub fn run(args: &AnimateArgs) -> darts::Result<Animation> {
    let category = Category::from_str(&args.category)?;
    let garment = Template::load(&args.garment, category)?;
    let d = Dressed::load(&args.body, &args.rig, &args.weights, garment)?;
    let clip = Bvh::from_file(&args.motion)?;
    let motion = motion_for(&clip, &args.motion, &d.rig, args.frames.clone(), args.fps)?;
    let options = FitOptions {
        max_iterations: args.correct_iters,
        ..FitOptions::default()
    };
    let result = animate(&d, &motion, args.correct.then_some(&options), &args.output)?;
    print_table(&result);
    println!(
        "{category}: {} frames at {:.1} fps in {:.2} s ({:.0} ms per frame); wrote {}",
        result.frames.len(),
        1.0 / result.frame_time,
        result.seconds,
        1000.0 * result.seconds / result.frames.len() as f64,
        args.output.display()
    );
    Ok(result)
}

/// Prints the penetration of the first, the last and the worst frame (by depth before).
fn print_table(a: &Animation) {
    let (Some(first), Some(last)) = (a.frames.first(), a.frames.last()) else {
        return;
    };
    let worst = a
        .frames
        .iter()
        .max_by(|x, y| x.before.max.total_cmp(&y.before.max))
        .unwrap_or(first);
    println!(
        "{:<21} | {:^26} | {:^26}",
        "penetration", "skinned", "corrected"
    );
    println!(
        "{:<6} {:>6} {:>7} | {:>9} {:>9} {:>6} | {:>9} {:>9} {:>6}",
        "", "frame", "time s", "max mm", "mean mm", "inside", "max mm", "mean mm", "inside"
    );
    let cells = |p: Option<&Penetration>| match p {
        Some(p) => format!(
            "{:>9.2} {:>9.3} {:>6}",
            100.0 * p.max,
            100.0 * p.mean,
            p.inside
        ),
        None => format!("{:>9} {:>9} {:>6}", "-", "-", "-"),
    };
    for (label, r) in [("first", first), ("last", last), ("worst", worst)] {
        println!(
            "{:<6} {:>6} {:>7.2} | {} | {}",
            label,
            r.frame,
            r.time,
            cells(Some(&r.before)),
            cells(r.after.as_ref())
        );
    }
}
