//! `darts deform`: ARAP deformation of a mesh file by handle targets ([`darts::io::read_handles`]),
//! and the ARAP part of `darts demo`.

use std::path::{Path, PathBuf};

use super::ranges;
use darts::arap::{Acceleration, Arap, ArapEnergy, SolveOptions};
use darts::io::atomic::{check_outputs, Transaction};
use darts::io::FileError;
use darts::io::{self, encode_handles, read_handles};
use darts::math::Vec3;
use darts::render::{encode_png, render_panels, Framing, Scene, View};

/// Options of one deformation run (the `darts deform` command line).
#[derive(clap::Args, Debug)]
pub struct DeformArgs {
    /// OBJ or OFF file.
    pub mesh: PathBuf,
    /// Handle file: lines `index x y z` (0-based), or a Botsch-Sorkine `.sel` with its `.def`.
    #[arg(long)]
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
    /// Anderson acceleration window (e.g. 5); plain iterations when neither this nor --lbfgs.
    #[arg(long, conflicts_with = "lbfgs", value_parser = ranges::history)]
    pub anderson: Option<usize>,
    /// L-BFGS acceleration keeping this many pairs (e.g. 3): the fastest on slow modes (twists).
    #[arg(long, value_parser = ranges::history)]
    pub lbfgs: Option<usize>,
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
    check_outputs(&outputs)?;
    let built = io::read_mesh(&a.mesh, darts::mesh::BuildOptions::default())?;
    let mesh = built.mesh;
    let (handles, targets) = read_handles(&a.handles, mesh.positions.as_slice())?;
    // The mesh and the picture appear together or not at all.
    let mut tx = Transaction::new();
    deform_into(&mut tx, a, &mesh, &handles, &targets)?;
    tx.commit()?;
    println!("wrote {}", a.output.display());
    if let Some(png) = &a.png {
        println!("wrote {} (handles in red)", png.display());
    }
    Ok(())
}

/// Deforms `mesh` (read from `a.mesh`) to the handle `targets` with the options of `a`, prints
/// the iterations and stages `a.output` (and `a.png`) in `tx`.
fn deform_into(
    tx: &mut Transaction,
    a: &DeformArgs,
    mesh: &darts::mesh::TriMesh,
    handles: &[darts::mesh::VertexId],
    targets: &[Vec3],
) -> darts::Result<()> {
    let energy = a.energy;
    let mut arap = Arap::new(mesh, energy, handles, &[])?;
    println!(
        "{}: {} vertices, {} handles, {energy:?}; set-up {:.3} s",
        a.mesh.display(),
        mesh.n_vertices(),
        handles.len(),
        arap.setup_time().as_secs_f64()
    );
    let mut x = mesh.positions.as_slice().to_vec();
    let opts = SolveOptions {
        max_iterations: a.iters,
        tolerance: a.tol,
        acceleration: match (a.anderson, a.lbfgs) {
            (Some(window), _) => Acceleration::Anderson { window },
            (None, Some(memory)) => Acceleration::Lbfgs { memory },
            (None, None) => Acceleration::None,
        },
    };
    let report = arap.solve(targets, &mut x, &opts)?;
    for (k, e) in report.energies.iter().enumerate() {
        println!("  iteration {k:4}  energy {e:.12e}");
    }
    println!(
        "{} iterations, converged: {}, rejected accelerated steps: {}; local {:.3} s, global {:.3} s, acceleration {:.3} s",
        report.iterations,
        report.converged,
        report.rejections,
        report.times.local.as_secs_f64(),
        report.times.global.as_secs_f64(),
        report.times.acceleration.as_secs_f64()
    );
    // Same vertex order and count as the input file (the reader keeps them; no vertex is dropped).
    let deformed = mesh.with_positions(x)?;
    tx.write(&a.output, io::trimesh_fill(&a.output, &deformed)?)?;
    if let Some(png) = &a.png {
        let bytes = picture(mesh, &deformed, handles).map_err(|e| FileError::io(png, e))?;
        tx.write_bytes(png, &bytes)?;
    }
    Ok(())
}

/// The before/after picture of a deformation as PNG bytes, handles drawn in red.
fn picture(
    before: &darts::mesh::TriMesh,
    after: &darts::mesh::TriMesh,
    handles: &[darts::mesh::VertexId],
) -> std::io::Result<Vec<u8>> {
    let panel = |title: &str, m: &darts::mesh::TriMesh| {
        let points: Vec<Vec3> = handles.iter().map(|&v| m.positions[v]).collect();
        let mut scene = Scene::new();
        scene.add_mesh(m, [200, 200, 205]);
        scene.add_points(&points, [220, 60, 40], 4.0);
        (title.to_string(), scene)
    };
    let panels = [panel("before", before), panel("after", after)];
    let view = View {
        yaw_degrees: 35.0,
        pitch_degrees: 10.0,
        ..View::default()
    };
    encode_png(&render_panels(&panels, &view, 2, Framing::Shared))
}

/// `darts demo`: the bundled data end to end: inspect the body, write its Laplacian, and run the
/// cactus ARAP benchmark, writing everything into `out/demo`.
pub fn demo(tx: &mut Transaction, root: &Path, dir: &Path) -> darts::Result<()> {
    tx.create_dir_all(dir)?;
    let body = root.join("data/makehuman/body_tpose.obj");
    super::info::run(&body, false)?;
    super::laplacian::stage(
        tx,
        &body,
        &dir.join("body_L.mtx"),
        Some(&dir.join("body_M.mtx")),
        darts::mesh::MassKind::Voronoi,
    )?;
    let cactus = DeformArgs {
        mesh: root.join("data/cgal_arap/cactus.off"),
        handles: root.join("data/cgal_arap/cactus.sel"),
        energy: ArapEnergy::SpokesAndRims,
        iters: 200,
        tol: 1e-6,
        anderson: Some(5),
        lbfgs: None,
        output: dir.join("cactus_deformed.obj"),
        png: Some(dir.join("cactus.png")),
    };
    let mesh = io::read_mesh(&cactus.mesh, darts::mesh::BuildOptions::default())?.mesh;
    let (handles, targets) = read_handles(&cactus.handles, mesh.positions.as_slice())?;
    deform_into(tx, &cactus, &mesh, &handles, &targets)?;
    // The body: feet pinned, hands raised by 2 dm and brought forward by 1 dm.
    let mesh = io::read_trimesh(&body)?;
    let handles_path = dir.join("body_handles.txt");
    let moved: Vec<_> = mesh
        .positions
        .iter()
        .filter_map(|(i, p)| {
            if p.y < -7.6 {
                Some((i, *p))
            } else if p.x.abs() > 7.0 {
                Some((i, p + Vec3::new(0.0, 2.0, 1.0)))
            } else {
                None
            }
        })
        .collect();
    tx.write_bytes(
        &handles_path,
        encode_handles("index x y z: feet fixed, hands raised (decimetres)", &moved).as_bytes(),
    )?;
    let (handles, targets): (Vec<_>, Vec<_>) = moved.into_iter().unzip();
    let body_args = DeformArgs {
        mesh: body,
        handles: handles_path,
        energy: ArapEnergy::SpokesAndRims,
        iters: 300,
        tol: 1e-7,
        anderson: None,
        lbfgs: Some(3),
        output: dir.join("body_deformed.obj"),
        png: Some(dir.join("body.png")),
    };
    deform_into(tx, &body_args, &mesh, &handles, &targets)
}
