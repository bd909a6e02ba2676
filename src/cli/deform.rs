//! `darts deform`: ARAP deformation of a mesh file by handle targets, and `darts demo`.

use std::path::{Path, PathBuf};

use darts::arap::{Acceleration, Arap, ArapEnergy, SolveOptions};
use darts::error::FileError;
use darts::io;
use darts::mesh::{Vec3, VertexId};
use darts::render::{render_panels, save_png, Framing, Scene, View};

/// Energy on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum EnergyArg {
    /// libigl's default: all edges of the faces around each vertex.
    SpokesAndRims,
    /// Sorkine & Alexa 2007: the edges at each vertex.
    Spokes,
}

/// Handle vertices and their targets, from `index x y z` lines or a `.sel` + `.def` pair.
pub fn read_handles(path: &Path, rest: &[Vec3]) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
    let is_sel = path.extension().is_some_and(|e| e == "sel");
    if is_sel {
        return read_sel_def(path, &text, rest);
    }
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let t: Vec<&str> = line.split_whitespace().collect();
        let bad = |m: &str| FileError::parse(path, i + 1, m.to_string());
        if t.len() != 4 {
            return Err(bad("expected 'index x y z'"));
        }
        let v: usize = t[0]
            .parse()
            .map_err(|_| bad("index is not a non-negative integer"))?;
        let c: Result<Vec<f64>, _> = t[1..].iter().map(|s| s.parse::<f64>()).collect();
        let c = c.map_err(|_| bad("coordinate is not a number"))?;
        if v >= rest.len() {
            return Err(bad(&format!(
                "vertex {v} is out of range: the mesh has {} vertices",
                rest.len()
            )));
        }
        ids.push(VertexId::from_idx(v));
        targets.push(Vec3::new(c[0], c[1], c[2]));
    }
    Ok((ids, targets))
}

/// Botsch-Sorkine benchmark format: `.sel` has one status per vertex (0 fixed, 1 free, 2 handle), the
/// `.def` beside it a 4x4 transform applied to the handles.
fn read_sel_def(
    path: &Path,
    text: &str,
    rest: &[Vec3],
) -> Result<(Vec<VertexId>, Vec<Vec3>), FileError> {
    let status: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty())
        .collect();
    if status.len() != rest.len() {
        return Err(FileError::parse(
            path,
            0,
            format!("{} statuses for {} vertices", status.len(), rest.len()),
        ));
    }
    let def = path.with_extension("def");
    let dtext = std::fs::read_to_string(&def).map_err(|e| FileError::io(&def, e))?;
    let nums: Vec<f64> = dtext
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.split_whitespace())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| FileError::parse(&def, 0, format!("'{s}' is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if nums.len() != 16 || nums.iter().any(|x| !x.is_finite()) {
        return Err(FileError::parse(&def, 0, "expected a finite 4x4 matrix"));
    }
    let m = nalgebra::Matrix4::from_row_slice(&nums);
    let mut ids = Vec::new();
    let mut targets = Vec::new();
    for (v, (line, s)) in status.iter().enumerate() {
        let p = rest[v];
        match *s {
            "0" => {
                ids.push(VertexId::from_idx(v));
                targets.push(p);
            }
            "2" => {
                let q = m * nalgebra::Vector4::new(p.x, p.y, p.z, 1.0);
                ids.push(VertexId::from_idx(v));
                targets.push(Vec3::new(q.x, q.y, q.z) / q.w);
            }
            "1" => {}
            other => {
                return Err(FileError::parse(
                    path,
                    *line,
                    format!("status '{other}' is not 0, 1 or 2"),
                ))
            }
        }
    }
    Ok((ids, targets))
}

/// Options of one deformation run (the `darts deform` command line).
#[derive(clap::Args, Debug)]
pub struct DeformArgs {
    /// OBJ or OFF file.
    pub mesh: PathBuf,
    /// Handle file: lines `index x y z` (0-based), or a Botsch-Sorkine `.sel` with its `.def`.
    #[arg(long)]
    pub handles: PathBuf,
    /// Energy.
    #[arg(long, value_enum, default_value = "spokes-and-rims")]
    pub energy: EnergyArg,
    /// Maximum iterations.
    #[arg(long, default_value_t = 100)]
    pub iters: usize,
    /// Relative energy change to stop at; 0 runs exactly --iters iterations (libigl's max_iter).
    #[arg(long, default_value_t = 1e-8)]
    pub tol: f64,
    /// Anderson acceleration window (e.g. 5); plain iterations when neither this nor --lbfgs.
    #[arg(long, conflicts_with = "lbfgs")]
    pub anderson: Option<usize>,
    /// L-BFGS acceleration keeping this many pairs (e.g. 3): the fastest on slow modes (twists).
    #[arg(long)]
    pub lbfgs: Option<usize>,
    /// Output mesh (OBJ, OFF or PLY), same vertex order and count as the input.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write a before/after picture (PNG), handles drawn in red.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

pub fn run(a: &DeformArgs) -> darts::Result<()> {
    let built = io::read_mesh(&a.mesh, darts::mesh::BuildOptions::default())?;
    let mesh = built.mesh;
    let (handles, targets) = read_handles(&a.handles, mesh.positions.as_slice())?;
    let energy = match a.energy {
        EnergyArg::SpokesAndRims => ArapEnergy::SpokesAndRims,
        EnergyArg::Spokes => ArapEnergy::Spokes,
    };
    let mut arap = Arap::new(&mesh, energy, &handles, &[])?;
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
    let report = arap.solve(&targets, &mut x, &opts)?;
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
    io::write_trimesh(&a.output, &deformed)?;
    println!("wrote {}", a.output.display());
    if let Some(png) = &a.png {
        let handle_points = |m: &darts::mesh::TriMesh| -> Vec<Vec3> {
            handles.iter().map(|&v| m.positions[v]).collect()
        };
        let panel = |title: &str, m: &darts::mesh::TriMesh| {
            let mut scene = Scene::new();
            scene.add_mesh(m, [200, 200, 205]);
            scene.add_points(&handle_points(m), [220, 60, 40], 4.0);
            (title.to_string(), scene)
        };
        let panels = [panel("before", &mesh), panel("after", &deformed)];
        let view = View {
            yaw_degrees: 35.0,
            pitch_degrees: 10.0,
            ..View::default()
        };
        let img = render_panels(&panels, &view, 2, Framing::Shared);
        save_png(png, &img)?;
        println!("wrote {} (handles in red)", png.display());
    }
    Ok(())
}

/// `darts demo`: the bundled data end to end: inspect the body, write its Laplacian, and run the
/// cactus ARAP benchmark, writing everything into `out/demo`.
pub fn demo(dir: &Path) -> darts::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| FileError::io(dir, e))?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = root.join("data/makehuman/body_tpose.obj");
    super::info::run(&body, false)?;
    super::laplacian::run(
        &body,
        &dir.join("body_L.mtx"),
        Some(&dir.join("body_M.mtx")),
        super::laplacian::MassArg::Voronoi,
    )?;
    run(&DeformArgs {
        mesh: root.join("data/cgal_arap/cactus.off"),
        handles: root.join("data/cgal_arap/cactus.sel"),
        energy: EnergyArg::SpokesAndRims,
        iters: 200,
        tol: 1e-6,
        anderson: Some(5),
        lbfgs: None,
        output: dir.join("cactus_deformed.obj"),
        png: Some(dir.join("cactus.png")),
    })?;
    // The body: feet pinned, hands raised by 2 dm and brought forward by 1 dm.
    let mesh = io::read_trimesh(&body)?;
    let handles_path = dir.join("body_handles.txt");
    let mut lines = String::from("# index x y z: feet fixed, hands raised (decimetres)\n");
    for (i, p) in mesh.positions.iter() {
        let target = if p.y < -7.6 {
            Some(*p)
        } else if p.x.abs() > 7.0 {
            Some(p + Vec3::new(0.0, 2.0, 1.0))
        } else {
            None
        };
        if let Some(t) = target {
            lines.push_str(&format!("{} {} {} {}\n", i.0, t.x, t.y, t.z));
        }
    }
    darts::io::atomic::write_atomic(&handles_path, |w| {
        std::io::Write::write_all(w, lines.as_bytes())
    })?;
    run(&DeformArgs {
        mesh: body,
        handles: handles_path,
        energy: EnergyArg::SpokesAndRims,
        iters: 300,
        tol: 1e-7,
        anderson: None,
        lbfgs: Some(3),
        output: dir.join("body_deformed.obj"),
        png: Some(dir.join("body.png")),
    })?;
    println!("demo outputs in {}", dir.display());
    Ok(())
}
