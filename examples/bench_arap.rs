//! ARAP benchmark: darts against libigl (Python bindings) on the same problems, in one run, with
//! ratios.
//!
//! Problems (spokes-and-rims energy, handles fixed exactly):
//!
//! - `body_l2`, `body_l3`: `data/makehuman/body_tpose.obj` subdivided with
//!   [`darts::mesh::subdivide::upsample`] 2 and 3 levels (214k and 856k vertices); vertices with
//!   `y < -7.5` fixed, vertices with `y > 7.8` translated by `(0.5, -0.5, 0.8)` (decimetres);
//! - `cylinder`: an open cylinder of 400 rings x 1000 vertices (radius 1, height 4), every vertex
//!   jittered deterministically on the surface by up to 20% of the ring and angular spacing,
//!   triangulated counter-clockwise seen from outside; bottom ring fixed, top ring rotated 45 degrees
//!   about the axis (Y).
//!
//! The example writes each problem into `target/bench/arap/` (`P.off` with darts' writer, `P_b.npy`
//! handle ids int64, `P_bc.npy` targets f64 k x 3), then for every problem, one after the other:
//!
//! 1. libigl: `bench/libigl_arap.py` with `$DARTS_ORACLE_PYTHON` (default
//!    `tests/oracle/.venv/bin/python`) under `/usr/bin/time -v`: `igl.arap_precomputation` (timed;
//!    the median with `--precompute-repeats` - 1 more set-up-only processes, default 3 in all),
//!    `igl.arap_solve` with `max_iter = --iterations` (timed; per iteration = total / iterations),
//!    result written to `P_U_igl.npy`;
//! 2. darts: this example re-run as `--single P` under `/usr/bin/time -v`: `Arap::new` (timed; the
//!    median with as many more set-up-only processes), a
//!    plain solve of `--iterations` iterations with tolerance 0 (per iteration = wall / iterations,
//!    local/global split from `SolveReport::times`), the darts energy of libigl's result (a solve with
//!    `max_iterations: 0` on a copy of `U_igl`: energy with optimal rotations), an Anderson run (window
//!    `--anderson-window`) and an L-BFGS run (memory `--lbfgs-memory`), each with tolerance 0 and up to
//!    `--iterations` iterations, and the wall time at which each one's energy first reaches libigl's
//!    (measured by re-running it for exactly that many iterations), then an untimed-in-the-table
//!    breakdown of the set-up (Laplacian, reduced system,
//!    Cholesky symbolic/numeric, one solve with 3 right-hand sides).
//!
//! Peak memory of each side is the "Maximum resident set size" that `/usr/bin/time -v` reports for
//! its process (mesh read included on both sides). Prints a table and writes it as JSON to
//! `target/bench/arap.json`. Ratios are `libigl / darts`: above 1 means darts is faster (or smaller).
//!
//! ```text
//! cargo run --release --example bench_arap                       # all problems, 100 iterations
//! cargo run --release --example bench_arap -- --quick --problems body_l2
//! ```

use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use darts::arap::{Acceleration, Arap, ArapEnergy, SolveOptions, SolveReport};
use darts::io::{read_trimesh, write_trimesh};
use darts::linalg::cholesky::Cholesky;
use darts::linalg::from_csc_parts;
use darts::math::Vec3;
use darts::mesh::subdivide::upsample;
use darts::mesh::{cotan_laplacian, TriMesh, VertexId};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

const ALL_PROBLEMS: [&str; 3] = ["body_l2", "body_l3", "cylinder"];
const TIME_BIN: &str = "/usr/bin/time";

/// darts vs libigl ARAP on subdivided MakeHuman bodies and a jittered cylinder.
#[derive(Parser, Debug)]
struct Args {
    /// Problems to run (body_l2, body_l3, cylinder).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "body_l2,body_l3,cylinder"
    )]
    problems: Vec<String>,
    /// Smoke run: 10 iterations instead of 100 (unless --iterations is given).
    #[arg(long)]
    quick: bool,
    /// Iterations of the plain runs on both sides (and the cap of the Anderson run).
    #[arg(long)]
    iterations: Option<usize>,
    /// Anderson window of the Anderson-accelerated darts run.
    #[arg(long, default_value_t = 5)]
    anderson_window: usize,
    /// L-BFGS memory of the L-BFGS darts run.
    #[arg(long, default_value_t = 3)]
    lbfgs_memory: usize,
    /// Base body mesh (relative paths are taken from the crate root).
    #[arg(long, default_value = "data/makehuman/body_tpose.obj")]
    input: PathBuf,
    /// Output directory (default: <crate>/target/bench); problem files go to its `arap/`.
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Skip libigl (no energy target, no ratios).
    #[arg(long)]
    no_libigl: bool,
    /// Set-ups per side (`Arap::new`, `igl.arap_precomputation`), each in its own process (the
    /// main run, then set-up-only runs, so the peak RSS is that of one); the precompute time is
    /// their median.
    #[arg(long, default_value_t = 3)]
    precompute_repeats: usize,
    /// Internal, with `--single`: only read the problem and time `Arap::new`.
    #[arg(long, hide = true)]
    setup_only: bool,
    /// Internal: measure darts on one problem whose files already exist, print JSON on stdout.
    #[arg(long, hide = true)]
    single: Option<String>,
}

impl Args {
    fn iterations(&self) -> usize {
        self.iterations
            .unwrap_or(if self.quick { 10 } else { 100 })
            .max(1)
    }
    fn out_dir(&self) -> PathBuf {
        self.out_dir
            .as_deref()
            .map(from_root)
            .unwrap_or_else(|| crate_root().join("target/bench"))
    }
}

fn crate_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn from_root(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        crate_root().join(p)
    }
}

/// The files of one problem.
struct Files {
    off: PathBuf,
    b: PathBuf,
    bc: PathBuf,
    u_igl: PathBuf,
}

impl Files {
    fn new(dir: &Path, name: &str) -> Self {
        Self {
            off: dir.join(format!("{name}.off")),
            b: dir.join(format!("{name}_b.npy")),
            bc: dir.join(format!("{name}_bc.npy")),
            u_igl: dir.join(format!("{name}_U_igl.npy")),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// .npy (format 1.0, little-endian, C order): just what this benchmark exchanges with numpy.

fn npy_bytes(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let shape = match shape {
        [k] => format!("({k},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn write_npy_ids(path: &Path, ids: &[VertexId]) -> std::io::Result<()> {
    let data: Vec<u8> = ids
        .iter()
        .flat_map(|v| i64::from(v.0).to_le_bytes())
        .collect();
    std::fs::write(path, npy_bytes("<i8", &[ids.len()], &data))
}

fn write_npy_points(path: &Path, points: &[Vec3]) -> std::io::Result<()> {
    let data: Vec<u8> = points
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .flat_map(f64::to_le_bytes)
        .collect();
    std::fs::write(path, npy_bytes("<f8", &[points.len(), 3], &data))
}

/// Descriptor, shape and raw data of a .npy file.
struct Npy {
    descr: String,
    shape: Vec<usize>,
    data: Vec<u8>,
}

/// Reads a C-order .npy file.
fn read_npy(path: &Path) -> Result<Npy, Box<dyn Error>> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |what: &str| format!("{}: {what}", path.display());
    if bytes.len() < 12 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file").into());
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(
        bytes
            .get(start..start + len)
            .ok_or_else(|| bad("truncated header"))?,
    )?;
    let field = |key: &str| -> Option<&str> {
        let at = header.find(key)? + key.len();
        Some(
            header[at..]
                .trim_start()
                .trim_start_matches(':')
                .trim_start(),
        )
    };
    if !field("'fortran_order'").is_some_and(|s| s.starts_with("False")) {
        return Err(bad("not in C order").into());
    }
    let descr = field("'descr'")
        .and_then(|s| s.strip_prefix('\''))
        .and_then(|s| s.split('\'').next())
        .ok_or_else(|| bad("no descr"))?
        .to_string();
    let shape_s = field("'shape'")
        .and_then(|s| s.strip_prefix('('))
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("no shape"))?;
    let shape = shape_s
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::parse)
        .collect::<Result<Vec<usize>, _>>()?;
    Ok(Npy {
        descr,
        shape,
        data: bytes[start + len..].to_vec(),
    })
}

fn read_npy_ids(path: &Path) -> Result<Vec<VertexId>, Box<dyn Error>> {
    let Npy { descr, shape, data } = read_npy(path)?;
    let n: usize = shape.iter().product();
    if descr != "<i8" || shape.len() != 1 || data.len() != 8 * n {
        return Err(format!(
            "{}: expected int64 (k,), got {descr} {shape:?}",
            path.display()
        )
        .into());
    }
    Ok(data
        .chunks_exact(8)
        .map(|c| VertexId(i64::from_le_bytes(c.try_into().unwrap()) as u32))
        .collect())
}

fn read_npy_points(path: &Path) -> Result<Vec<Vec3>, Box<dyn Error>> {
    let Npy { descr, shape, data } = read_npy(path)?;
    if descr != "<f8" || shape.len() != 2 || shape[1] != 3 || data.len() != 24 * shape[0] {
        return Err(format!(
            "{}: expected float64 (n, 3), got {descr} {shape:?}",
            path.display()
        )
        .into());
    }
    let f: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Ok(f.chunks_exact(3)
        .map(|p| Vec3::new(p[0], p[1], p[2]))
        .collect())
}

// ---------------------------------------------------------------------------------------------
// Problems.

/// Handles of the body problems, ascending ids: `y < -7.5` fixed, `y > 7.8` moved.
fn body_handles(mesh: &TriMesh) -> (Vec<VertexId>, Vec<Vec3>) {
    let shift = Vec3::new(0.5, -0.5, 0.8);
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (i, p) in mesh.positions.as_slice().iter().enumerate() {
        if p.y < -7.5 {
            ids.push(VertexId::from_idx(i));
            targets.push(*p);
        } else if p.y > 7.8 {
            ids.push(VertexId::from_idx(i));
            targets.push(p + shift);
        }
    }
    (ids, targets)
}

/// A uniform number in `[-1, 1)` from an index (splitmix64).
fn jitter(seed: u64) -> f64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A mesh with its handle ids and their targets.
type Handled = (TriMesh, Vec<VertexId>, Vec<Vec3>);

/// Open cylinder about the Y axis, `rings` x `around` vertices, jittered on the surface; bottom ring
/// fixed, top ring rotated by `angle` about the axis.
fn cylinder(
    rings: usize,
    around: usize,
    radius: f64,
    height: f64,
    angle: f64,
) -> Result<Handled, Box<dyn Error>> {
    let d_theta = std::f64::consts::TAU / around as f64;
    let d_y = height / (rings - 1) as f64;
    let mut positions = Vec::with_capacity(rings * around);
    for i in 0..rings {
        for j in 0..around {
            let k = (i * around + j) as u64;
            let theta = (j as f64 + 0.2 * jitter(2 * k)) * d_theta;
            let y = (i as f64 + 0.2 * jitter(2 * k + 1)) * d_y;
            positions.push(Vec3::new(radius * theta.cos(), y, radius * theta.sin()));
        }
    }
    let v = |i: usize, j: usize| (i * around + j % around) as u32;
    let mut tris = Vec::with_capacity(2 * (rings - 1) * around);
    for i in 0..rings - 1 {
        for j in 0..around {
            // (b - a) along +Y and (c - a) along +theta: (b - a) x (c - a) points outward.
            tris.push([v(i, j), v(i + 1, j), v(i, j + 1)]);
            tris.push([v(i, j + 1), v(i + 1, j), v(i + 1, j + 1)]);
        }
    }
    for t in &tris {
        let [a, b, c] = t.map(|k| positions[k as usize]);
        let n = (b - a).cross(&(c - a));
        let centroid = (a + b + c) / 3.0;
        let radial = Vec3::new(centroid.x, 0.0, centroid.z);
        if n.dot(&radial) <= 0.0 {
            return Err(format!("cylinder triangle {t:?} is not outward").into());
        }
    }
    let mesh = TriMesh::from_triangles(positions, &tris)?;
    let (c, s) = (angle.cos(), angle.sin());
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for j in 0..around {
        ids.push(VertexId(v(0, j)));
        targets.push(mesh.positions.as_slice()[v(0, j) as usize]);
    }
    for j in 0..around {
        let p = mesh.positions.as_slice()[v(rings - 1, j) as usize];
        ids.push(VertexId(v(rings - 1, j)));
        targets.push(Vec3::new(c * p.x - s * p.z, p.y, s * p.x + c * p.z));
    }
    Ok((mesh, ids, targets))
}

/// What the parent knows of a problem after writing it.
#[derive(Clone, Debug, Serialize)]
struct ProblemInfo {
    name: String,
    description: String,
    vertices: usize,
    faces: usize,
    handles: usize,
}

fn write_problem(
    dir: &Path,
    name: &str,
    description: String,
    mesh: &TriMesh,
    ids: &[VertexId],
    targets: &[Vec3],
) -> Result<ProblemInfo, Box<dyn Error>> {
    let f = Files::new(dir, name);
    let t0 = Instant::now();
    write_trimesh(&f.off, mesh)?;
    write_npy_ids(&f.b, ids)?;
    write_npy_points(&f.bc, targets)?;
    // A stale libigl result must never be mistaken for this run's.
    if f.u_igl.exists() {
        std::fs::remove_file(&f.u_igl)?;
    }
    eprintln!(
        "{name}: {} vertices, {} triangles, {} handles; wrote {} in {:.2} s",
        thousands(mesh.n_vertices()),
        thousands(mesh.n_faces()),
        thousands(ids.len()),
        f.off.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(ProblemInfo {
        name: name.into(),
        description,
        vertices: mesh.n_vertices(),
        faces: mesh.n_faces(),
        handles: ids.len(),
    })
}

fn make_problems(
    args: &Args,
    names: &[String],
    dir: &Path,
) -> Result<Vec<ProblemInfo>, Box<dyn Error>> {
    let mut infos = Vec::new();
    let wants = |n: &str| names.iter().any(|p| p == n);
    if wants("body_l2") || wants("body_l3") {
        let input = from_root(&args.input);
        let base = read_trimesh(&input)?;
        let l2 = upsample(&base, 2)?;
        drop(base);
        let desc = |level: usize| {
            format!(
                "{} upsampled {level} levels; y < -7.5 fixed, y > 7.8 moved by (0.5, -0.5, 0.8)",
                args.input.display()
            )
        };
        if wants("body_l2") {
            let (ids, targets) = body_handles(&l2);
            infos.push(write_problem(dir, "body_l2", desc(2), &l2, &ids, &targets)?);
        }
        if wants("body_l3") {
            let l3 = upsample(&l2, 1)?;
            drop(l2);
            let (ids, targets) = body_handles(&l3);
            infos.push(write_problem(dir, "body_l3", desc(3), &l3, &ids, &targets)?);
        }
    }
    if wants("cylinder") {
        let (mesh, ids, targets) = cylinder(400, 1000, 1.0, 4.0, std::f64::consts::FRAC_PI_4)?;
        let desc = "open cylinder 400 rings x 1000, radius 1, height 4, jitter 20% of spacing; \
                    bottom ring fixed, top ring rotated 45 deg about Y"
            .to_string();
        infos.push(write_problem(dir, "cylinder", desc, &mesh, &ids, &targets)?);
    }
    // Keep the order asked for.
    infos.sort_by_key(|i| names.iter().position(|n| *n == i.name));
    Ok(infos)
}

// ---------------------------------------------------------------------------------------------
// darts, one problem per process (`--single`).

/// One darts solve, summarized.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct RunSummary {
    iterations: usize,
    wall_s: f64,
    local_s: f64,
    global_s: f64,
    /// Of which the triangular solves.
    solve_s: f64,
    acceleration_s: f64,
    rejections: usize,
    energies: Vec<f64>,
}

impl RunSummary {
    fn new(report: &SolveReport, wall_s: f64) -> Self {
        Self {
            iterations: report.iterations,
            wall_s,
            local_s: report.times.local.as_secs_f64(),
            global_s: report.times.global.as_secs_f64(),
            solve_s: report.times.solve.as_secs_f64(),
            acceleration_s: report.times.acceleration.as_secs_f64(),
            rejections: report.rejections,
            energies: report.energies.clone(),
        }
    }
    fn final_energy(&self) -> f64 {
        self.energies.last().copied().unwrap_or(f64::NAN)
    }
}

/// An accelerated darts solve and how soon it reaches libigl's energy.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct AcceleratedRun {
    run: RunSummary,
    first_iteration_at_libigl: Option<usize>,
    /// Wall time of a solve of exactly that many iterations.
    time_to_libigl_s: Option<f64>,
    /// Its final energy (checked against the target).
    rerun_energy: Option<f64>,
}

/// Solves with `acceleration` for up to `iterations` iterations (tolerance 0), finds the first
/// iteration at or below `target`, and times a solve of exactly that many iterations (the report
/// has no per-iteration clock).
fn accelerated_run(
    arap: &mut Arap,
    targets: &[Vec3],
    rest: &[Vec3],
    acceleration: Acceleration,
    iterations: usize,
    target: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<AcceleratedRun, Box<dyn Error>> {
    let opts = SolveOptions {
        max_iterations: iterations,
        tolerance: 0.0,
        acceleration,
    };
    let mut x = rest.to_vec();
    let t0 = Instant::now();
    let report = arap.solve(targets, &mut x, &opts)?;
    let run = RunSummary::new(&report, t0.elapsed().as_secs_f64());
    let first = target.and_then(|e| run.energies.iter().position(|&v| v <= e));
    let (mut time, mut rerun_energy) = (None, None);
    if let (Some(k), Some(target)) = (first, target) {
        let mut x = rest.to_vec();
        let t0 = Instant::now();
        let r = arap.solve(
            targets,
            &mut x,
            &SolveOptions {
                max_iterations: k,
                ..opts
            },
        )?;
        time = Some(t0.elapsed().as_secs_f64());
        rerun_energy = Some(r.final_energy());
        if r.final_energy() > target {
            notes.push(format!(
                "{acceleration:?} re-run of {k} iterations ended at {:.17e} > target {target:.17e}",
                r.final_energy()
            ));
        }
    }
    Ok(AcceleratedRun {
        run,
        first_iteration_at_libigl: first,
        time_to_libigl_s: time,
        rerun_energy,
    })
}

/// Where the set-up time goes, measured separately after the solves.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct SetupBreakdown {
    laplacian_s: f64,
    reduced_system_s: f64,
    cholesky_s: f64,
    cholesky_numeric_s: f64,
    /// Median of 5 solves with 3 right-hand sides.
    solve_3rhs_s: f64,
    factor_nnz: usize,
    free_vertices: usize,
}

/// What `--single` prints.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct DartsRun {
    problem: String,
    vertices: usize,
    faces: usize,
    handles: usize,
    rayon_threads: usize,
    read_s: f64,
    /// The median of `precompute_all_s` (this run's set-up, then the parent's extra set-ups).
    precompute_s: f64,
    precompute_all_s: Vec<f64>,
    setup_time_s: f64,
    heap_bytes: usize,
    plain: RunSummary,
    per_iteration_s: f64,
    /// darts energy of libigl's result (optimal rotations), when it exists.
    energy_libigl: Option<f64>,
    /// max |U_igl[b] - bc|.
    libigl_handle_error: Option<f64>,
    plain_first_iteration_at_libigl: Option<usize>,
    anderson_window: usize,
    anderson: AcceleratedRun,
    lbfgs_memory: usize,
    lbfgs: AcceleratedRun,
    notes: Vec<String>,
    setup: SetupBreakdown,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The set-up of `Arap::new` re-done by hand from the public pieces, each phase timed.
fn setup_breakdown(mesh: &TriMesh, handles: &[VertexId]) -> Result<SetupBreakdown, Box<dyn Error>> {
    let t0 = Instant::now();
    let lap = cotan_laplacian(mesh);
    let laplacian_s = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let n = mesh.n_vertices();
    let mut free_of = vec![u32::MAX; n];
    let mut is_handle = vec![false; n];
    for h in handles {
        is_handle[h.idx()] = true;
    }
    let mut nu = 0usize;
    for (v, f) in free_of.iter_mut().enumerate() {
        if !is_handle[v] {
            *f = nu as u32;
            nu += 1;
        }
    }
    let (sym, val) = lap.parts();
    let (cp, ri) = (sym.col_ptr(), sym.row_idx());
    let mut col_ptr = Vec::with_capacity(nu + 1);
    let mut rows = Vec::new();
    let mut vals = Vec::new();
    col_ptr.push(0);
    for j in 0..n {
        let jf = free_of[j];
        if jf == u32::MAX {
            continue;
        }
        for k in cp[j]..cp[j + 1] {
            let i_f = free_of[ri[k]];
            if i_f != u32::MAX && i_f >= jf {
                rows.push(i_f as usize);
                vals.push(-val[k]);
            }
        }
        col_ptr.push(rows.len());
    }
    let lower = from_csc_parts(nu, nu, col_ptr, rows, vals);
    let reduced_system_s = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let mut chol = Cholesky::new(&lower, 3)?;
    let cholesky_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    chol.refactor(&lower)?;
    let cholesky_numeric_s = t0.elapsed().as_secs_f64();

    // The point solve the global step uses (one thread, three coordinates together).
    let mut rhs: Vec<Vec3> = (0..nu)
        .map(|i| {
            Vec3::new(
                i as f64 % 7.0 - 3.0,
                i as f64 % 5.0 - 2.0,
                i as f64 % 3.0 - 1.0,
            )
        })
        .collect();
    let mut solves = Vec::new();
    for _ in 0..5 {
        let t0 = Instant::now();
        chol.solve_points(&mut rhs);
        solves.push(t0.elapsed().as_secs_f64());
    }
    Ok(SetupBreakdown {
        laplacian_s,
        reduced_system_s,
        cholesky_s,
        cholesky_numeric_s,
        solve_3rhs_s: median(&mut solves),
        factor_nnz: chol.factor_len(),
        free_vertices: nu,
    })
}

fn run_single(args: &Args, name: &str) -> Result<(), Box<dyn Error>> {
    let dir = args.out_dir().join("arap");
    let files = Files::new(&dir, name);
    let iterations = args.iterations();
    let t0 = Instant::now();
    let mesh = read_trimesh(&files.off)?;
    let handles = read_npy_ids(&files.b)?;
    let targets = read_npy_points(&files.bc)?;
    let u_igl = if files.u_igl.exists() && !args.setup_only {
        Some(read_npy_points(&files.u_igl)?)
    } else {
        None
    };
    let read_s = t0.elapsed().as_secs_f64();
    let rest = mesh.positions.as_slice().to_vec();
    let mut notes = Vec::new();

    let t0 = Instant::now();
    let mut arap = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &handles, &[])?;
    let precompute_s = t0.elapsed().as_secs_f64();
    eprintln!("  darts {name}: Arap::new {precompute_s:.3} s");
    if args.setup_only {
        println!("{}", json!({ "precompute_s": precompute_s }));
        return Ok(());
    }

    let plain_opts = SolveOptions {
        max_iterations: iterations,
        tolerance: 0.0,
        acceleration: Acceleration::None,
    };
    let mut x = rest.clone();
    let t0 = Instant::now();
    let report = arap.solve(&targets, &mut x, &plain_opts)?;
    let plain = RunSummary::new(&report, t0.elapsed().as_secs_f64());
    eprintln!(
        "  darts {name}: {} plain iterations {:.3} s",
        plain.iterations, plain.wall_s
    );

    let (energy_libigl, libigl_handle_error) = match &u_igl {
        Some(u) if u.len() == rest.len() => {
            let err = handles
                .iter()
                .zip(&targets)
                .map(|(h, t)| (u[h.idx()] - t).amax())
                .fold(0.0, f64::max);
            let mut y = u.clone();
            let r = arap.solve(
                &targets,
                &mut y,
                &SolveOptions {
                    max_iterations: 0,
                    tolerance: 0.0,
                    acceleration: Acceleration::None,
                },
            )?;
            (Some(r.energies[0]), Some(err))
        }
        Some(u) => {
            notes.push(format!(
                "U_igl has {} rows, the mesh {} vertices: ignored",
                u.len(),
                rest.len()
            ));
            (None, None)
        }
        None => (None, None),
    };
    let reach =
        |energies: &[f64]| energy_libigl.and_then(|e| energies.iter().position(|&v| v <= e));

    let anderson = accelerated_run(
        &mut arap,
        &targets,
        &rest,
        Acceleration::Anderson {
            window: args.anderson_window,
        },
        iterations,
        energy_libigl,
        &mut notes,
    )?;
    eprintln!(
        "  darts {name}: {} Anderson iterations {:.3} s",
        anderson.run.iterations, anderson.run.wall_s
    );
    let lbfgs = accelerated_run(
        &mut arap,
        &targets,
        &rest,
        Acceleration::Lbfgs {
            memory: args.lbfgs_memory,
        },
        iterations,
        energy_libigl,
        &mut notes,
    )?;
    eprintln!(
        "  darts {name}: {} L-BFGS iterations {:.3} s",
        lbfgs.run.iterations, lbfgs.run.wall_s
    );
    let vertices = mesh.n_vertices();
    let faces = mesh.n_faces();
    let setup_time_s = arap.setup_time().as_secs_f64();
    let heap_bytes = arap.heap_bytes();
    drop(arap);
    let setup = setup_breakdown(&mesh, &handles)?;

    let run = DartsRun {
        problem: name.into(),
        vertices,
        faces,
        handles: handles.len(),
        rayon_threads: rayon::current_num_threads(),
        read_s,
        precompute_s,
        precompute_all_s: vec![precompute_s],
        setup_time_s,
        heap_bytes,
        per_iteration_s: plain.wall_s / plain.iterations.max(1) as f64,
        plain_first_iteration_at_libigl: reach(&plain.energies),
        plain,
        energy_libigl,
        libigl_handle_error,
        anderson_window: args.anderson_window,
        anderson,
        lbfgs_memory: args.lbfgs_memory,
        lbfgs,
        notes,
        setup,
    };
    println!("{}", serde_json::to_string(&run)?);
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The parent: subprocesses under /usr/bin/time -v.

/// What libigl_arap.py prints.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct LibiglRun {
    version: String,
    vertices: usize,
    faces: usize,
    handles: usize,
    iterations: usize,
    read_s: f64,
    precompute_s: f64,
    #[serde(default)]
    precompute_all_s: Vec<f64>,
    solve_s: f64,
    per_iteration_s: f64,
    handle_max_error: f64,
    moved_max: f64,
}

/// What a set-up-only run prints (either side).
#[derive(Deserialize)]
struct SetupOnly {
    precompute_s: f64,
}

/// Runs `program args` (a set-up-only run) until `times` holds `--precompute-repeats` set-up
/// times; a failed run is noted and ends the repeats.
fn extra_setups(
    program: &Path,
    args: &[String],
    opts: &Args,
    times: &mut Vec<f64>,
    notes: &mut Vec<String>,
    what: &str,
) {
    while times.len() < opts.precompute_repeats {
        match run_measured(program, args, &format!("{what} set-up"))
            .and_then(|m| last_json_line::<SetupOnly>(&m.stdout, what))
        {
            Ok(r) => times.push(r.precompute_s),
            Err(e) => {
                notes.push(e);
                return;
            }
        }
    }
}

/// A finished subprocess: its stdout, peak RSS (bytes) and wall time.
struct Measured {
    stdout: String,
    peak_rss_bytes: Option<u64>,
    /// "Percent of CPU this job got" (100 = one core busy throughout).
    cpu_percent: Option<f64>,
    wall_s: f64,
    /// /proc/loadavg before and after (to spot other work on the machine).
    load: (String, String),
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn run_measured(program: &Path, args: &[String], what: &str) -> Result<Measured, String> {
    let use_time = Path::new(TIME_BIN).is_file();
    let mut cmd = if use_time {
        let mut c = Command::new(TIME_BIN);
        c.arg("-v").arg(program);
        c
    } else {
        Command::new(program)
    };
    cmd.args(args);
    let load_before = loadavg();
    let t0 = Instant::now();
    let out = cmd
        .output()
        .map_err(|e| format!("{what}: cannot start {}: {e}", program.display()))?;
    let wall_s = t0.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // /usr/bin/time -v appends its report, starting at "Command being timed".
    let (own, time_report) = match stderr.find("\tCommand being timed:") {
        Some(at) if use_time => stderr.split_at(at),
        _ => (stderr.as_ref(), ""),
    };
    for line in own.lines().filter(|l| !l.trim().is_empty()) {
        eprintln!("{line}");
    }
    if !out.status.success() {
        let tail: Vec<&str> = own.lines().rev().take(5).collect();
        return Err(format!(
            "{what} failed ({}): {}",
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        ));
    }
    let peak_rss_bytes = time_report
        .lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes):"))
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map(|kb| kb * 1024);
    let cpu_percent = time_report
        .lines()
        .find_map(|l| l.trim().strip_prefix("Percent of CPU this job got:"))
        .and_then(|v| v.trim().trim_end_matches('%').parse::<f64>().ok());
    Ok(Measured {
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        peak_rss_bytes,
        cpu_percent,
        wall_s,
        load: (load_before, loadavg()),
    })
}

fn python() -> PathBuf {
    let p = std::env::var_os("DARTS_ORACLE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("tests/oracle/.venv/bin/python"));
    if p.components().count() > 1 {
        from_root(&p)
    } else {
        p // a bare name such as `python3`: looked up on PATH
    }
}

fn last_json_line<T: for<'de> Deserialize<'de>>(stdout: &str, what: &str) -> Result<T, String> {
    let line = stdout
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
        .ok_or_else(|| format!("{what}: no JSON on stdout"))?;
    serde_json::from_str(line).map_err(|e| format!("{what}: bad JSON: {e}"))
}

fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn fmt_opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("n/a".into(), |x| format!("{x:.digits$}"))
}

fn ratio(other: Option<f64>, darts: Option<f64>) -> Option<f64> {
    match (other, darts) {
        (Some(o), Some(d)) if d > 0.0 => Some(o / d),
        _ => None,
    }
}

fn fmt_ratio(r: Option<f64>) -> String {
    r.map_or("n/a".into(), |r| format!("{r:.2}x"))
}

fn mb(b: Option<u64>) -> Option<f64> {
    b.map(|b| b as f64 / (1024.0 * 1024.0))
}

/// Everything measured on one problem.
struct Outcome {
    info: ProblemInfo,
    darts: Option<DartsRun>,
    darts_rss: Option<u64>,
    darts_cpu: Option<f64>,
    darts_load: Option<(String, String)>,
    libigl: Option<LibiglRun>,
    libigl_rss: Option<u64>,
    libigl_cpu: Option<f64>,
    libigl_load: Option<(String, String)>,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    if let Some(name) = args.single.clone() {
        return run_single(&args, &name);
    }
    let iterations = args.iterations();
    if args.anderson_window == 0 || args.lbfgs_memory == 0 {
        return Err("--anderson-window and --lbfgs-memory must be at least 1".into());
    }
    let mut names: Vec<String> = Vec::new();
    for p in &args.problems {
        if !ALL_PROBLEMS.contains(&p.as_str()) {
            return Err(format!("unknown problem {p:?}; choose from {ALL_PROBLEMS:?}").into());
        }
        if !names.contains(p) {
            names.push(p.clone());
        }
    }
    let out_dir = args.out_dir();
    let dir = out_dir.join("arap");
    std::fs::create_dir_all(&dir)?;
    let mut notes: Vec<String> = Vec::new();
    if !Path::new(TIME_BIN).is_file() {
        notes.push(format!(
            "{TIME_BIN} not found (apt-get install time): no peak RSS"
        ));
    }

    // 1. Problem files.
    let infos = make_problems(&args, &names, &dir)?;

    // 2. Each problem: libigl, then darts, one process each, nothing concurrent.
    let exe = std::env::current_exe()?;
    let py = python();
    let script = crate_root().join("bench/libigl_arap.py");
    let mut outcomes = Vec::new();
    for info in infos {
        let name = info.name.clone();
        let files = Files::new(&dir, &name);
        let (mut libigl, mut libigl_rss, mut libigl_cpu, mut libigl_load) =
            (None, None, None, None);
        if args.no_libigl {
            notes.push(format!("{name}: libigl skipped (--no-libigl)"));
        } else {
            eprintln!("libigl {name}: {} {} ...", py.display(), script.display());
            let py_args: Vec<String> = vec![
                script.display().to_string(),
                "--mesh".into(),
                files.off.display().to_string(),
                "--b".into(),
                files.b.display().to_string(),
                "--bc".into(),
                files.bc.display().to_string(),
                "--iterations".into(),
                iterations.to_string(),
                "--out".into(),
                files.u_igl.display().to_string(),
            ];
            match run_measured(&py, &py_args, &format!("libigl {name}"))
                .and_then(|m| Ok((last_json_line::<LibiglRun>(&m.stdout, "libigl")?, m)))
            {
                Ok((mut run, m)) => {
                    let mut only = py_args[..7].to_vec();
                    only.push("--precompute-only".into());
                    run.precompute_all_s = vec![run.precompute_s];
                    extra_setups(
                        &py,
                        &only,
                        &args,
                        &mut run.precompute_all_s,
                        &mut notes,
                        "libigl",
                    );
                    run.precompute_s = median(&mut run.precompute_all_s.clone());
                    eprintln!(
                        "  libigl {name}: precompute {:.3} s (median of {:.3?}), {} iterations {:.3} s \
                         (process {:.1} s)",
                        run.precompute_s,
                        run.precompute_all_s,
                        run.iterations,
                        run.solve_s,
                        m.wall_s
                    );
                    libigl = Some(run);
                    libigl_rss = m.peak_rss_bytes;
                    libigl_cpu = m.cpu_percent;
                    libigl_load = Some(m.load);
                }
                Err(e) => notes.push(e),
            }
        }
        eprintln!("darts {name}: {} --single {name} ...", exe.display());
        let mut d_args = vec![
            "--single".to_string(),
            name.clone(),
            "--iterations".into(),
            iterations.to_string(),
            "--anderson-window".into(),
            args.anderson_window.to_string(),
            "--lbfgs-memory".into(),
            args.lbfgs_memory.to_string(),
            "--out-dir".into(),
            out_dir.display().to_string(),
        ];
        if args.quick {
            d_args.push("--quick".into());
        }
        let (mut darts, mut darts_rss, mut darts_cpu, mut darts_load) = (None, None, None, None);
        match run_measured(&exe, &d_args, &format!("darts {name}"))
            .and_then(|m| Ok((last_json_line::<DartsRun>(&m.stdout, "darts")?, m)))
        {
            Ok((mut run, m)) => {
                let mut only = d_args.clone();
                only.push("--setup-only".into());
                extra_setups(
                    &exe,
                    &only,
                    &args,
                    &mut run.precompute_all_s,
                    &mut notes,
                    "darts",
                );
                run.precompute_s = median(&mut run.precompute_all_s.clone());
                eprintln!(
                    "  darts {name}: process {:.1} s; precompute {:.3} s (median of {:.3?})",
                    m.wall_s, run.precompute_s, run.precompute_all_s
                );
                notes.extend(run.notes.iter().map(|n| format!("{name}: {n}")));
                darts = Some(run);
                darts_rss = m.peak_rss_bytes;
                darts_cpu = m.cpu_percent;
                darts_load = Some(m.load);
            }
            Err(e) => notes.push(e),
        }
        outcomes.push(Outcome {
            info,
            darts,
            darts_rss,
            darts_cpu,
            darts_load,
            libigl,
            libigl_rss,
            libigl_cpu,
            libigl_load,
        });
    }

    // 3. Table.
    let threads = outcomes
        .iter()
        .find_map(|o| o.darts.as_ref().map(|d| d.rayon_threads))
        .unwrap_or_else(rayon::current_num_threads);
    println!();
    println!(
        "ARAP benchmark (spokes-and-rims): {iterations} iterations from the rest pose; darts on {threads} \
         rayon threads; Anderson window {}, L-BFGS memory {}; ratio = libigl / darts (> 1: darts \
         faster / smaller)",
        args.anderson_window, args.lbfgs_memory
    );
    println!(
        "time to E100: wall time until the energy first reaches libigl's energy after {iterations} \
         iterations (darts: Anderson (AA) and L-BFGS (QN) runs; libigl: its {iterations} iterations)"
    );
    println!();
    println!(
        "{:<9} {:>9} | {:^24} | {:^28} | {:^45} | {:^17}",
        "", "", "precompute (s)", "per iteration (ms, plain)", "time to E100 (s)", "peak RSS (MB)"
    );
    println!(
        "{:<9} {:>9} | {:>7} {:>7} {:>8} | {:>8} {:>8} {:>10} | {:>7} {:>7} {:>7} {:>10} {:>10} | {:>8} {:>8}",
        "problem",
        "vertices",
        "darts",
        "libigl",
        "ratio",
        "darts",
        "libigl",
        "ratio",
        "AA",
        "QN",
        "libigl",
        "ratio AA",
        "ratio QN",
        "darts",
        "libigl"
    );
    let mut rows = Vec::new();
    for o in &outcomes {
        let d = o.darts.as_ref();
        let l = o.libigl.as_ref();
        let pre = (d.map(|d| d.precompute_s), l.map(|l| l.precompute_s));
        let it = (
            d.map(|d| d.per_iteration_s * 1e3),
            l.map(|l| l.per_iteration_s * 1e3),
        );
        let tt = (
            d.and_then(|d| d.anderson.time_to_libigl_s),
            d.and_then(|d| d.lbfgs.time_to_libigl_s),
            l.map(|l| l.solve_s),
        );
        let rss = (mb(o.darts_rss), mb(o.libigl_rss));
        println!(
            "{:<9} {:>9} | {:>7} {:>7} {:>8} | {:>8} {:>8} {:>10} | {:>7} {:>7} {:>7} {:>10} {:>10} | {:>8} {:>8}",
            o.info.name,
            thousands(o.info.vertices),
            fmt_opt(pre.0, 3),
            fmt_opt(pre.1, 3),
            fmt_ratio(ratio(pre.1, pre.0)),
            fmt_opt(it.0, 1),
            fmt_opt(it.1, 1),
            fmt_ratio(ratio(it.1, it.0)),
            fmt_opt(tt.0, 3),
            fmt_opt(tt.1, 3),
            fmt_opt(tt.2, 3),
            fmt_ratio(ratio(tt.2, tt.0)),
            fmt_ratio(ratio(tt.2, tt.1)),
            fmt_opt(rss.0, 0),
            fmt_opt(rss.1, 0),
        );
        rows.push(json!({
            "problem": o.info.name, "vertices": o.info.vertices, "faces": o.info.faces,
            "handles": o.info.handles,
            "precompute_s": {"darts": pre.0, "libigl": pre.1, "ratio": ratio(pre.1, pre.0)},
            "per_iteration_ms": {"darts": it.0, "libigl": it.1, "ratio": ratio(it.1, it.0)},
            "time_to_libigl_energy_s": {"darts_anderson": tt.0, "darts_lbfgs": tt.1, "libigl": tt.2,
                "ratio_anderson": ratio(tt.2, tt.0), "ratio_lbfgs": ratio(tt.2, tt.1),
                "darts_anderson_iterations": d.and_then(|d| d.anderson.first_iteration_at_libigl),
                "darts_lbfgs_iterations": d.and_then(|d| d.lbfgs.first_iteration_at_libigl)},
            "peak_rss_mb": {"darts": rss.0, "libigl": rss.1, "ratio": ratio(rss.1, rss.0)},
        }));
    }

    // 4. Details: energies and where the time goes.
    println!();
    println!("Energies (darts' evaluation, optimal rotations) and iteration counts:");
    for o in &outcomes {
        let Some(d) = &o.darts else { continue };
        let e0 = d.plain.energies.first().copied().unwrap_or(f64::NAN);
        let rel = |e: f64| d.energy_libigl.map(|t| (e - t) / t);
        println!(
            "  {}: rest {:.6e}; libigl@{iterations} {}; darts plain@{} {:.6e} (rel. to libigl {}), \
             reaches libigl's at iteration {}; Anderson@{} {:.6e} ({}), reaches it at iteration {} \
             ({} rejections); L-BFGS@{} {:.6e} ({}), reaches it at iteration {} ({} rejections)",
            d.problem,
            e0,
            d.energy_libigl.map_or("n/a".into(), |e| format!("{e:.6e}")),
            d.plain.iterations,
            d.plain.final_energy(),
            rel(d.plain.final_energy()).map_or("n/a".into(), |r| format!("{r:+.2e}")),
            d.plain_first_iteration_at_libigl
                .map_or("never".into(), |k| k.to_string()),
            d.anderson.run.iterations,
            d.anderson.run.final_energy(),
            rel(d.anderson.run.final_energy()).map_or("n/a".into(), |r| format!("{r:+.2e}")),
            d.anderson
                .first_iteration_at_libigl
                .map_or("never".into(), |k| k.to_string()),
            d.anderson.run.rejections,
            d.lbfgs.run.iterations,
            d.lbfgs.run.final_energy(),
            rel(d.lbfgs.run.final_energy()).map_or("n/a".into(), |r| format!("{r:+.2e}")),
            d.lbfgs
                .first_iteration_at_libigl
                .map_or("never".into(), |k| k.to_string()),
            d.lbfgs.run.rejections,
        );
        if let Some(err) = d.libigl_handle_error {
            if err > 1e-9 {
                println!("    note: libigl's handles are off their targets by up to {err:.2e}");
            }
        }
    }
    println!("Where the darts time goes:");
    for o in &outcomes {
        let Some(d) = &o.darts else { continue };
        let s = &d.setup;
        let k = d.plain.iterations.max(1) as f64;
        let sequential = s.laplacian_s + s.reduced_system_s + s.cholesky_s;
        println!(
            "  {}: set-up {:.3} s; its parts timed one after the other: Laplacian {:.3} + reduced \
             system {:.3} + Cholesky {:.3} (AMD, symbolic analysis and numeric plan ~{:.3}, \
             numeric factorization {:.3}; nnz(L) {}) = {:.3} s (Arap::new runs the ordering and \
             the analysis beside the renumbering, the Laplacian, the values and the cells' rest \
             data, so its total can be below this sum)",
            d.problem,
            d.precompute_s,
            s.laplacian_s,
            s.reduced_system_s,
            s.cholesky_s,
            (s.cholesky_s - s.cholesky_numeric_s).max(0.0),
            s.cholesky_numeric_s,
            thousands(s.factor_nnz),
            sequential
        );
        println!(
            "    plain iteration {:.1} ms = local {:.1} ms + global {:.1} ms (of which the point \
             solve {:.1} ms; alone, on the bench's own factor of the system, {:.1} ms) + untimed \
             {:.1} ms; {} local steps for {} iterations",
            d.per_iteration_s * 1e3,
            d.plain.local_s / k * 1e3,
            d.plain.global_s / k * 1e3,
            d.plain.solve_s / k * 1e3,
            s.solve_3rhs_s * 1e3,
            (d.plain.wall_s - d.plain.local_s - d.plain.global_s) / k * 1e3,
            d.plain.iterations + 1,
            d.plain.iterations
        );
        for (what, a) in [("Anderson", &d.anderson.run), ("L-BFGS", &d.lbfgs.run)] {
            let ka = a.iterations.max(1) as f64;
            println!(
                "    {what} iteration {:.1} ms = local {:.1} + global {:.1} (of which solves {:.1}) \
                 + acceleration {:.1} ms",
                a.wall_s / ka * 1e3,
                a.local_s / ka * 1e3,
                a.global_s / ka * 1e3,
                a.solve_s / ka * 1e3,
                a.acceleration_s / ka * 1e3,
            );
        }
        println!(
            "    darts heap {:.0} MB, read {:.2} s",
            d.heap_bytes as f64 / (1024.0 * 1024.0),
            d.read_s
        );
        if let Some(l) = &o.libigl {
            println!(
                "    libigl: precompute {:.3} s, {} iterations {:.3} s, read {:.2} s (libigl {}); \
                 process CPU {} (darts process {}); load average before/after libigl {}, darts {}",
                l.precompute_s,
                l.iterations,
                l.solve_s,
                l.read_s,
                l.version,
                fmt_opt(o.libigl_cpu, 0) + "%",
                fmt_opt(o.darts_cpu, 0) + "%",
                o.libigl_load
                    .as_ref()
                    .map_or("n/a".into(), |(a, b)| format!("[{a}]/[{b}]")),
                o.darts_load
                    .as_ref()
                    .map_or("n/a".into(), |(a, b)| format!("[{a}]/[{b}]")),
            );
        }
    }
    for n in &notes {
        println!("note: {n}");
    }

    let report = json!({
        "benchmark": "arap",
        "energy": "spokes_and_rims",
        "iterations": iterations,
        "quick": args.quick,
        "anderson_window": args.anderson_window,
        "lbfgs_memory": args.lbfgs_memory,
        "rayon_threads": threads,
        "ratio": "libigl / darts (> 1: darts faster or smaller)",
        "per_iteration": "darts: wall of the plain solve / iterations (includes the initial energy \
            evaluation); libigl: arap_solve wall / iterations",
        "time_to_libigl_energy": "darts: wall of an Anderson (L-BFGS) solve of exactly the first \
            iteration count whose energy is <= darts' energy of U_igl; libigl: arap_solve wall",
        "peak_rss": "Maximum resident set size from /usr/bin/time -v, one process per side and problem",
        "rows": rows,
        "problems": outcomes.iter().map(|o| json!({
            "info": o.info,
            "darts": o.darts,
            "darts_peak_rss_bytes": o.darts_rss,
            "darts_process_cpu_percent": o.darts_cpu,
            "darts_loadavg_before_after": o.darts_load,
            "libigl": o.libigl,
            "libigl_peak_rss_bytes": o.libigl_rss,
            "libigl_process_cpu_percent": o.libigl_cpu,
            "libigl_loadavg_before_after": o.libigl_load,
        })).collect::<Vec<Value>>(),
        "notes": notes,
    });
    let json_path = out_dir.join("arap.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)? + "\n")?;
    println!("wrote {}", json_path.display());
    Ok(())
}
