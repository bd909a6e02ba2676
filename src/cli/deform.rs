//! `darts deform`: ARAP deformation of a mesh file by handle targets ([`darts::io::read_handles`],
//! [`darts::demo::stage_deformation`]), and the printing of `darts demo`'s ARAP half
//! ([`darts::demo::arap_demo`]).

use std::path::{Path, PathBuf};

use super::ranges;
use darts::arap::{Acceleration, ArapEnergy, SolveOptions};
use darts::demo::{arap_demo, stage_deformation, Deformation};
use darts::io::atomic::{check_files, Transaction};
use darts::io::{self, read_handles};

/// Options of one deformation run (the `darts deform` command line).
#[derive(clap::Args, Debug)]
pub struct DeformArgs {
    /// Mesh file: OBJ, OFF or PLY (ASCII or binary).
    #[arg(value_parser = super::InputPath)]
    pub mesh: PathBuf,
    /// Handle file: lines `index x y z` (0-based), or a Botsch-Sorkine `.sel` with its `.def`.
    #[arg(long, value_parser = super::InputPath)]
    pub handles: PathBuf,
    /// Energy.
    #[arg(long, default_value = "spokes-and-rims", value_parser = super::names::named::<ArapEnergy>())]
    pub energy: ArapEnergy,
    /// Maximum iterations.
    #[arg(long, default_value_t = 100, value_parser = ranges::iterations)]
    pub iters: usize,
    /// Relative energy change to stop at; 0 runs exactly --iters iterations (libigl's max_iter).
    #[arg(long, default_value_t = 1e-8, value_parser = ranges::non_negative)]
    pub tol: f64,
    /// Anderson acceleration window (e.g. 5), in place of the default L-BFGS.
    #[arg(long, conflicts_with = "lbfgs", value_parser = ranges::history)]
    pub anderson: Option<usize>,
    /// L-BFGS acceleration keeping this many pairs (the default): the fastest on slow modes
    /// (twists).
    #[arg(long, default_value_t = 3, value_parser = ranges::history)]
    pub lbfgs: usize,
    /// Plain local-global iterations, unaccelerated (libigl's).
    #[arg(long, conflicts_with_all = ["anderson", "lbfgs"])]
    pub plain: bool,
    /// Also print every iteration's energy (by default one line per deformation).
    #[arg(short, long)]
    pub verbose: bool,
    /// Output mesh (OBJ, OFF or PLY), same vertex order and count as the input.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write a before/after picture (PNG), handles drawn in red.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

pub fn run(a: &DeformArgs) -> darts::Result<()> {
    let mut outputs = vec![("-o/--output", a.output.as_path())];
    outputs.extend(a.png.as_deref().map(|p| ("--png", p)));
    check_files(
        &outputs,
        &[
            ("--mesh", a.mesh.as_path()),
            ("--handles", a.handles.as_path()),
        ],
    )?;
    let built = io::read_mesh(&a.mesh, darts::mesh::BuildOptions::default())?;
    let mesh = built.mesh;
    let (handles, targets) = read_handles(&a.handles, mesh.positions.as_slice())?;
    let options = SolveOptions {
        max_iterations: a.iters,
        tolerance: a.tol,
        acceleration: match (a.plain, a.anderson) {
            (true, _) => Acceleration::None,
            (false, Some(window)) => Acceleration::Anderson { window },
            (false, None) => Acceleration::Lbfgs { memory: a.lbfgs },
        },
    };
    // The mesh and the picture appear together or not at all.
    let mut tx = Transaction::new();
    let d = stage_deformation(
        &mut tx,
        &mesh,
        &handles,
        &targets,
        a.energy,
        &options,
        &a.output,
        a.png.as_deref(),
    )?;
    print_deformation(&a.mesh, &d, a.verbose);
    tx.commit()?;
    println!("wrote {}", a.output.display());
    if let Some(png) = &a.png {
        println!("wrote {} (handles in red)", png.display());
    }
    Ok(())
}

/// Prints what a deformation of `mesh` did in one line: its size, the solve's summary and
/// timings; with `verbose`, every iteration's energy before it.
fn print_deformation(mesh: &Path, d: &Deformation, verbose: bool) {
    let report = &d.report;
    if verbose {
        for (k, e) in report.energies.iter().enumerate() {
            println!("  iteration {k:4}  energy {e:.12e}");
        }
    }
    println!(
        "{}: {} vertices, {} handles, {:?}: {} iterations, converged: {}, rejected accelerated steps: {}; set-up {:.3} s, local {:.3} s, global {:.3} s, acceleration {:.3} s",
        mesh.display(),
        d.vertices,
        d.handles,
        d.energy,
        report.iterations,
        report.converged,
        report.rejections,
        d.setup_seconds,
        report.times.local.as_secs_f64(),
        report.times.global.as_secs_f64(),
        report.times.acceleration.as_secs_f64()
    );
}

/// `darts demo`'s ARAP half ([`darts::demo::arap_demo`]) staged into `dir`, printed (each
/// iteration's energy too with `verbose`).
pub fn demo(tx: &mut Transaction, root: &Path, dir: &Path, verbose: bool) -> darts::Result<()> {
    let demo = arap_demo(tx, root, dir)?;
    super::info::print_report(&demo.body)?;
    let (l, m, staged) = &demo.laplacian;
    println!(
        "wrote {} ({}x{}, {} entries)",
        l.display(),
        staged.size,
        staged.size,
        staged.entries
    );
    println!("wrote {} (Voronoi mass matrix)", m.display());
    for (mesh, _, _, d) in &demo.deformations {
        print_deformation(mesh, d, verbose);
    }
    Ok(())
}
