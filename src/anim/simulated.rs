//! A garment simulated over a clip ([`crate::sim`]) and its output files: `darts animate
//! --simulate` (skinning drives the pins and gives the first frame) and `darts simulate` (any
//! folder with a `simulation.json`).
//!
//! **Output folder** (all files appear together at the end, or none):
//! - `frames/garment_NNNN.obj`: the simulated garment at output frame `NNNN` (the template's
//!   polygons and vertex ids), at `NNNN * frame_time` seconds.
//! - `garment.pc2`: the same frames as a point cache (body units, Y up; Blender's Mesh Cache
//!   modifier, Maya and 3ds Max read it), one sample per frame from frame 0.
//! - `garment.glb`: glTF 2.0 with the frames as morph targets and an animation of their weights
//!   (metres; Blender imports shape keys with keyframes).
//! - `report.json`: the options and, per frame, the iterations, the energy, the worst stretch
//!   (edge length over rest length), the vertices inside the body and the deepest (mm), the
//!   contacts and the time; a summary over the clip.
//! - `frames.png`: body and garment at four frames, front view.
//!
//! `darts animate --simulate` also writes what `darts animate` writes (body frames, rest shapes,
//! the skinned glTF as `garment_skinned.glb`, `simulation.json`), the skinned garment's frames as
//! `frames/skinned_NNNN.obj`.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::animation::{skinned_glb, stage_rest_shapes};
use super::dressed::skin_frame;
use super::simulation::{frame_path, Simulation, SimulationFile};
use super::{morph_glb_bytes, Dressed, Motion};
use crate::io::atomic::Transaction;
use crate::io::obj::encode_obj_polygons;
use crate::io::pc2::encode_pc2;
use crate::io::{read_mesh_file, FileError};
use crate::math::Vec3;
use crate::mesh::{BuildOptions, Polygons, TriMesh, VertexId};
use crate::render::{encode_png, render_panels, Framing, Scene, View};
use crate::sim::{
    simulate_clip, Clip, ClothSpec, FrameProgress, FrameStats, SimError, SimFrame, SimOptions,
};
use crate::template::{stage_json, Spring, SpringKind};

/// One frame of `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct SimFrameReport {
    /// Output frame.
    pub frame: usize,
    /// Its time, s.
    pub time: f64,
    /// Local/global iterations over its substeps.
    pub iterations: usize,
    /// The last substep's energy, J.
    pub energy: f64,
    /// Largest edge length over rest length.
    pub worst_stretch: f64,
    /// Garment vertices inside the body.
    pub inside: usize,
    /// The deepest of them, mm.
    pub max_depth_mm: f64,
    /// Free vertices the solve left inside the body and the pass after it pushed out.
    pub pushed: usize,
    /// The deepest of those before the push, mm.
    pub pushed_depth_mm: f64,
    /// Vertices in contact with the body.
    pub contacts: usize,
    /// Vertex pairs the self-collision pass separated.
    pub self_contacts: usize,
    /// Wall time of the frame, ms.
    pub ms: f64,
}

/// The summary of `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct SimSummary {
    /// Frames.
    pub frames: usize,
    /// Median wall time per simulated frame (frames after the first), ms.
    pub median_ms: f64,
    /// Largest wall time of a frame, ms.
    pub max_ms: f64,
    /// Worst stretch over the simulated frames (frame 1 on).
    pub worst_stretch: f64,
    /// Most vertices inside the body in one frame.
    pub max_inside: usize,
    /// Deepest penetration over the clip, mm.
    pub max_depth_mm: f64,
    /// Whether any substep's energy rose within its iterations.
    pub energy_rose: bool,
}

/// `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct SimReport {
    /// Units of the figures.
    pub units: &'static str,
    /// Seconds between frames.
    pub frame_time: f64,
    /// The material and stepping options (SI).
    pub options: SimOptionsReport,
    /// Over the clip.
    pub summary: SimSummary,
    /// Per frame.
    pub frames: Vec<SimFrameReport>,
}

/// The options as `report.json` records them.
#[derive(Clone, Debug, Serialize)]
pub struct SimOptionsReport {
    /// Material name when a preset was used.
    pub material: Option<String>,
    /// kg/m².
    pub density: f64,
    /// N/m.
    pub stretch_stiffness: f64,
    /// Strain limits.
    pub min_strain: f64,
    /// Strain limits.
    pub max_strain: f64,
    /// N·m.
    pub bending_stiffness: f64,
    /// Substeps per frame.
    pub substeps: usize,
    /// Iterations per substep at most.
    pub max_iterations: usize,
    /// Clearance, mm.
    pub clearance_mm: f64,
}

impl SimReport {
    /// The report of `frames` simulated with `options` (`material`: the preset's name, if any).
    pub fn new(
        frames: &[SimFrame],
        frame_time: f64,
        options: &SimOptions,
        material: Option<&str>,
    ) -> Self {
        let rows: Vec<SimFrameReport> = frames
            .iter()
            .enumerate()
            .map(|(k, f)| row(k, k as f64 * frame_time, &f.stats))
            .collect();
        let mut ms: Vec<f64> = rows.iter().skip(1).map(|r| r.ms).collect();
        ms.sort_by(f64::total_cmp);
        let median_ms = if ms.is_empty() { 0.0 } else { ms[ms.len() / 2] };
        let summary = SimSummary {
            frames: rows.len(),
            median_ms,
            max_ms: ms.last().copied().unwrap_or(0.0),
            // Frame 0 is the start (the driver's first frame), not a simulated frame.
            worst_stretch: rows
                .iter()
                .skip(1)
                .map(|r| r.worst_stretch)
                .fold(0.0, f64::max),
            max_inside: rows.iter().map(|r| r.inside).max().unwrap_or(0),
            max_depth_mm: rows.iter().map(|r| r.max_depth_mm).fold(0.0, f64::max),
            energy_rose: frames.iter().any(|f| f.stats.energy_rose),
        };
        let m = &options.material;
        Self {
            units: "positions in body units (dm); depths in mm; times in ms; energies in J",
            frame_time,
            options: SimOptionsReport {
                material: material.map(str::to_string),
                density: m.density,
                stretch_stiffness: m.stretch_stiffness,
                min_strain: m.min_strain,
                max_strain: m.max_strain,
                bending_stiffness: m.bending_stiffness,
                substeps: options.substeps,
                max_iterations: options.max_iterations,
                clearance_mm: options.clearance * 1000.0,
            },
            summary,
            frames: rows,
        }
    }
}

fn row(frame: usize, time: f64, s: &FrameStats) -> SimFrameReport {
    SimFrameReport {
        frame,
        time,
        iterations: s.iterations,
        energy: s.energy,
        worst_stretch: s.worst_stretch,
        inside: s.inside,
        max_depth_mm: s.max_depth * 1000.0,
        pushed: s.pushed,
        pushed_depth_mm: s.pushed_depth * 1000.0,
        contacts: s.contacts,
        self_contacts: s.self_contacts,
        ms: s.seconds * 1000.0,
    }
}

/// What a simulation needs besides its options, positions in body units.
pub struct SimulationInputs {
    /// The garment's rest shape.
    pub rest: TriMesh,
    /// Its polygons as built (what the OBJ frames are written with).
    pub polygons: Polygons,
    /// Springs.
    pub springs: Vec<Spring>,
    /// Pinned vertices.
    pub pinned: Vec<VertexId>,
    /// Seconds between frames.
    pub frame_time: f64,
    /// The pins' driver per frame (the skinned garment); frame 0 is the start.
    pub drivers: Vec<Vec<Vec3>>,
    /// The body's triangles and its vertices per frame.
    pub body: Option<(TriMesh, Vec<Vec<Vec3>>)>,
    /// A name for the glTF mesh.
    pub name: String,
}

impl SimulationInputs {
    /// Simulates these inputs with `options` (in memory; [`simulate_inputs`] also writes them).
    ///
    /// # Errors
    /// The errors of [`simulate_clip`].
    pub fn simulate(
        &self,
        options: &SimOptions,
        interrupt: Option<&crate::interrupt::Interrupt>,
        progress: Option<FrameProgress<'_>>,
    ) -> Result<Vec<SimFrame>, SimError> {
        let triangles = self.rest.triangle_indices();
        let clip = Clip {
            cloth: ClothSpec {
                rest: self.rest.positions.as_slice(),
                triangles: &triangles,
                springs: &self.springs,
                pinned: &self.pinned,
            },
            frame_time: self.frame_time,
            drivers: &self.drivers,
            body: self.body.as_ref().map(|(m, f)| (m, f.as_slice())),
            interrupt,
        };
        simulate_clip(&clip, options, progress)
    }

    /// The inputs of `d` posed by skinning at every pose of `motion`: the skinned garment drives
    /// the pins and starts the cloth, the posed body collides (the set-up of
    /// [`animate_simulated`], in memory).
    ///
    /// # Errors
    /// The errors of [`skin_frame`]; an [`crate::anim::AnimError`] for a motion without frames.
    pub fn of_dressed(d: &Dressed, motion: &Motion) -> crate::Result<Self> {
        if motion.poses.is_empty() {
            return Err(super::AnimError::InvalidOption("the motion has no frames".into()).into());
        }
        let mut drivers = Vec::with_capacity(motion.poses.len());
        let mut bodies = Vec::with_capacity(motion.poses.len());
        for pose in &motion.poses {
            let (body, garment) = skin_frame(d, pose)?;
            bodies.push(body);
            drivers.push(garment);
        }
        Ok(Self {
            rest: d.garment.mesh.clone(),
            polygons: d.garment.polygons.clone(),
            springs: d.garment.springs.clone(),
            pinned: super::Pinned::of(&d.garment).vertices,
            frame_time: motion.frame_time,
            drivers,
            body: Some((d.body.clone(), bodies)),
            name: d.garment.category.name().to_string(),
        })
    }
}

/// What [`simulate_inputs`] and the pipelines return.
pub struct Simulated {
    /// The frames.
    pub frames: Vec<SimFrame>,
    /// `report.json`.
    pub report: SimReport,
}

/// Simulates `inputs` with `options` and stages the output files of the module docs in `out`.
///
/// # Errors
/// The errors of [`simulate_clip`], a [`FileError`] when a file cannot be staged.
pub fn simulate_inputs(
    inputs: &SimulationInputs,
    options: &SimOptions,
    material: Option<&str>,
    tx: &mut Transaction,
    out: &Path,
    progress: Option<FrameProgress<'_>>,
) -> crate::Result<Simulated> {
    let frames = inputs.simulate(options, None, progress)?;
    let triangles = inputs.rest.triangle_indices();
    let report = SimReport::new(&frames, inputs.frame_time, options, material);
    let frames_dir = out.join("frames");
    tx.create_dir_all(&frames_dir)?;
    for (k, f) in frames.iter().enumerate() {
        let positions = &f.positions;
        tx.write(&frames_dir.join(format!("garment_{k:04}.obj")), |w| {
            encode_obj_polygons(w, positions, &inputs.polygons)
        })?;
    }
    let all: Vec<&[Vec3]> = frames.iter().map(|f| f.positions.as_slice()).collect();
    tx.write(&out.join("garment.pc2"), |w| encode_pc2(w, &all, 0.0))?;
    let glb = morph_glb_bytes(&inputs.name, &all, &triangles, inputs.frame_time)?;
    tx.write_bytes(&out.join("garment.glb"), &glb)?;
    stage_json(tx, &out.join("report.json"), &report)?;
    let png = out.join("frames.png");
    let picture = frames_picture(inputs, &frames)?;
    tx.write_bytes(
        &png,
        &encode_png(&picture).map_err(|e| FileError::io(&png, e))?,
    )?;
    Ok(Simulated { frames, report })
}

/// Body and garment at four frames spread over the clip, front view, one panel each.
fn frames_picture(
    inputs: &SimulationInputs,
    frames: &[SimFrame],
) -> crate::Result<image::RgbImage> {
    let n = frames.len();
    let mut shown: Vec<usize> = (0..4).map(|i| i * (n - 1) / 3).collect();
    shown.dedup();
    let mut panels = Vec::new();
    for k in shown {
        let garment = inputs.rest.with_positions(frames[k].positions.clone())?;
        let mut scene = Scene::new();
        if let Some((body, poses)) = &inputs.body {
            scene.add_mesh(&body.with_positions(poses[k].clone())?, [225, 222, 218]);
        }
        scene.add_mesh(&garment, [90, 140, 210]);
        panels.push((
            format!("frame {k} ({:.2} s)", k as f64 * inputs.frame_time),
            scene,
        ));
    }
    let view = View::front().with_size(300, 600);
    Ok(render_panels(&panels, &view, panels.len(), Framing::Shared))
}

/// `darts animate --simulate`: poses `d` at every pose of `motion` by skinning, simulates the
/// garment with the skinned garment as the pins' driver and first frame, and writes the files of
/// the module docs into `out`.
///
/// # Errors
/// The errors of [`skin_frame`] and [`simulate_inputs`]; an [`crate::anim::AnimError`] for a
/// motion without frames.
pub fn animate_simulated(
    d: &Dressed,
    motion: &Motion,
    options: &SimOptions,
    material: Option<&str>,
    out: &Path,
    progress: Option<FrameProgress<'_>>,
) -> crate::Result<Simulated> {
    let inputs = SimulationInputs::of_dressed(d, motion)?;
    let n = motion.poses.len();
    let mut tx = Transaction::new();
    let frames_dir = out.join("frames");
    tx.create_dir_all(&frames_dir)?;
    let polygons = &d.garment.polygons;
    let bodies = inputs.body.as_ref().map_or(&[][..], |(_, b)| b.as_slice());
    let body_polygons = Polygons::from_triangles(&d.body.triangle_indices());
    for (k, (skinned, body)) in inputs.drivers.iter().zip(bodies).enumerate() {
        tx.write(&frames_dir.join(format!("body_{k:04}.obj")), |w| {
            encode_obj_polygons(w, body, &body_polygons)
        })?;
        tx.write(&frames_dir.join(format!("skinned_{k:04}.obj")), |w| {
            encode_obj_polygons(w, skinned, polygons)
        })?;
    }
    stage_rest_shapes(&mut tx, d, out)?;
    tx.write_bytes(&out.join("garment_skinned.glb"), &skinned_glb(d, motion)?)?;
    let setup = Simulation::with_garment_frames(
        &d.garment,
        motion.frame_time,
        n,
        "frames/skinned_{frame:04}.obj",
    );
    stage_json(&mut tx, &out.join("simulation.json"), &setup)?;
    let result = simulate_inputs(&inputs, options, material, &mut tx, out, progress)?;
    tx.commit()?;
    Ok(result)
}

/// Reads the inputs a `simulation.json` names (paths relative to its folder): the rest garment,
/// the skinned garment per frame, the collision body per frame, pins and springs.
///
/// # Errors
/// A [`FileError`] naming the file that cannot be read or parsed; [`SimError::LengthMismatch`]
/// naming the frame whose vertex count differs.
pub fn read_simulation(path: &Path) -> crate::Result<SimulationInputs> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let file: SimulationFile =
        serde_json::from_str(&text).map_err(|e| FileError::parse(path, e.line(), e.to_string()))?;
    if !(file.frame_time.is_finite() && file.frame_time > 0.0) {
        return Err(FileError::parse(
            path,
            0,
            format!("frame_time must be finite and > 0, got {}", file.frame_time),
        )
        .into());
    }
    if file.frames == 0 || file.frames > 100_000 {
        return Err(FileError::parse(
            path,
            0,
            format!("frames must be in 1..=100000, got {}", file.frames),
        )
        .into());
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let rest_path = dir.join(&file.garment_rest);
    let rest_file = read_mesh_file(&rest_path)?;
    let built = rest_file.to_mesh(&rest_path, BuildOptions::default())?;
    if built.vertex_source.is_some() {
        return Err(FileError::parse(
            &rest_path,
            0,
            "the garment must keep every vertex (one was dropped)",
        )
        .into());
    }
    let rest = built.mesh;
    let n = rest.n_vertices();
    let positions_of = |p: PathBuf, expected: usize| -> crate::Result<Vec<Vec3>> {
        let f = read_mesh_file(&p)?;
        if f.positions.len() != expected {
            return Err(SimError::LengthMismatch {
                what: "vertices of a frame file (as in the rest shape)",
                expected,
                got: f.positions.len(),
            }
            .into());
        }
        Ok(f.positions)
    };
    let drivers = (0..file.frames)
        .map(|k| positions_of(dir.join(frame_path(&file.garment_frames, k)), n))
        .collect::<crate::Result<Vec<_>>>()?;
    let body = match &file.collision_body {
        Some(b) => {
            let mesh = crate::io::read_trimesh(&dir.join(&b.rest))?;
            let m = mesh.n_vertices();
            let frames = (0..file.frames)
                .map(|k| positions_of(dir.join(frame_path(&b.frames, k)), m))
                .collect::<crate::Result<Vec<_>>>()?;
            Some((mesh, frames))
        }
        None => None,
    };
    let check = |v: u32, what: &'static str| -> crate::Result<VertexId> {
        if (v as usize) < n {
            Ok(VertexId(v))
        } else {
            Err(SimError::VertexOutOfRange {
                what,
                index: v as usize,
                n_vertices: n,
            }
            .into())
        }
    };
    let pinned = file
        .pinned
        .vertices
        .iter()
        .map(|&v| check(v, "pinned vertex"))
        .collect::<crate::Result<Vec<_>>>()?;
    let springs = file
        .springs
        .iter()
        .map(|s| {
            Ok(Spring {
                a: check(s.a, "spring end")?,
                b: check(s.b, "spring end")?,
                rest_length: s.rest_length,
                kind: SpringKind::AlongSeam,
            })
        })
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(SimulationInputs {
        rest,
        polygons: rest_file.faces,
        springs,
        pinned,
        frame_time: file.frame_time,
        drivers,
        body,
        name: if file.category.is_empty() {
            "garment".into()
        } else {
            file.category
        },
    })
}

/// `darts simulate SIMULATION.json -o OUT`: reads the set-up ([`read_simulation`]), simulates it
/// and writes the files of the module docs into `out`, which must not be the set-up's own folder
/// (its frames are the inputs).
///
/// # Errors
/// [`FileError::SameOutput`]-like refusal as an invalid option when `out` is the input folder; the
/// errors of [`read_simulation`] and [`simulate_inputs`].
pub fn simulate_file(
    path: &Path,
    options: &SimOptions,
    material: Option<&str>,
    out: &Path,
    progress: Option<FrameProgress<'_>>,
) -> crate::Result<Simulated> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let same = match (std::fs::canonicalize(dir), std::fs::canonicalize(out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(SimError::InvalidOption(format!(
            "the output folder {} holds the simulation's inputs: choose another",
            out.display()
        ))
        .into());
    }
    let inputs = read_simulation(path)?;
    let mut tx = Transaction::new();
    let result = simulate_inputs(&inputs, options, material, &mut tx, out, progress)?;
    tx.commit()?;
    Ok(result)
}
