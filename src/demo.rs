//! The ARAP half of the bundled demo (`darts demo`; its fits are [`crate::fit::demo_fits`]), and
//! the staged deformation with its before/after picture that `darts deform` writes:
//! - the T-pose body's cotangent Laplacian and Voronoi mass matrix (Matrix Market);
//! - the CGAL cactus benchmark (its `.sel`/`.def` handles, Anderson acceleration);
//! - the body with its feet fixed and its hands raised by 2 dm and brought forward by 1 dm
//!   (L-BFGS acceleration), the handles written beside it.
//!
//! Nothing is printed: the results say what was done, for the caller to report.

use std::path::{Path, PathBuf};

use crate::arap::{Acceleration, Arap, ArapEnergy, SolveOptions, SolveReport};
use crate::io::atomic::Transaction;
use crate::io::mtx::encode_matrix_market;
use crate::io::{self, encode_handles, read_handles, FileError, MeshReport};
use crate::math::Vec3;
use crate::mesh::{cotan_laplacian, mass_matrix, MassKind, TriMesh, VertexId};
use crate::render::{encode_png, render_panels, Framing, Scene, View};

/// One staged deformation: what was solved and how it went.
#[derive(Clone, Debug)]
pub struct Deformation {
    /// The mesh's vertex count.
    pub vertices: usize,
    /// The handle count.
    pub handles: usize,
    /// The energy.
    pub energy: ArapEnergy,
    /// Analysis and factorization, seconds.
    pub setup_seconds: f64,
    /// The solve's report (iterations, energies, times).
    pub report: SolveReport,
}

/// Deforms `mesh` with `handles` moved to `targets` (ARAP with `energy` and `options`) and stages
/// the deformed mesh at `output` (same vertex order and count; the format follows the extension)
/// and, with `png`, the before/after picture in `tx`.
///
/// # Errors
/// The errors of [`Arap::new`] and [`Arap::solve`]; [`FileError`] when an output cannot be
/// encoded or staged.
#[allow(clippy::too_many_arguments)]
pub fn stage_deformation(
    tx: &mut Transaction,
    mesh: &TriMesh,
    handles: &[VertexId],
    targets: &[Vec3],
    energy: ArapEnergy,
    options: &SolveOptions,
    output: &Path,
    png: Option<&Path>,
) -> crate::Result<Deformation> {
    let mut arap = Arap::new(mesh, energy, handles, &[])?;
    let mut x = mesh.positions.as_slice().to_vec();
    let report = arap.solve(targets, &mut x, options)?;
    let deformed = mesh.with_positions(x)?;
    tx.write(output, io::trimesh_fill(output, &deformed)?)?;
    if let Some(png) = png {
        let bytes =
            deformation_picture(mesh, &deformed, handles).map_err(|e| FileError::io(png, e))?;
        tx.write_bytes(png, &bytes)?;
    }
    Ok(Deformation {
        vertices: mesh.n_vertices(),
        handles: handles.len(),
        energy,
        setup_seconds: arap.setup_time().as_secs_f64(),
        report,
    })
}

/// The before/after picture of a deformation as PNG bytes, handles drawn in red.
///
/// # Errors
/// The PNG encoder's I/O error.
pub fn deformation_picture(
    before: &TriMesh,
    after: &TriMesh,
    handles: &[VertexId],
) -> std::io::Result<Vec<u8>> {
    let panel = |title: &str, m: &TriMesh| {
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

/// A Laplacian staged by [`stage_laplacian`]: its size and entry count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StagedLaplacian {
    /// Rows (= columns = vertices).
    pub size: usize,
    /// Stored entries.
    pub entries: usize,
}

/// Stages the cotangent Laplacian of `mesh` at `output` and, with `mass`, its mass matrix of
/// the given kind, both Matrix Market, in `tx`.
///
/// # Errors
/// [`FileError`] when a file cannot be staged.
pub fn stage_laplacian(
    tx: &mut Transaction,
    mesh: &TriMesh,
    output: &Path,
    mass: Option<(&Path, MassKind)>,
) -> Result<StagedLaplacian, FileError> {
    let l = cotan_laplacian(mesh);
    tx.write(output, |w| encode_matrix_market(w, &l))?;
    if let Some((path, kind)) = mass {
        let m = mass_matrix(mesh, kind);
        tx.write(path, |w| encode_matrix_market(w, &m))?;
    }
    Ok(StagedLaplacian {
        size: l.nrows(),
        entries: l.compute_nnz(),
    })
}

/// What [`arap_demo`] did.
#[derive(Clone, Debug)]
pub struct ArapDemo {
    /// The report of the T-pose body (`darts info`'s).
    pub body: MeshReport,
    /// Its Laplacian and mass matrix files.
    pub laplacian: (PathBuf, PathBuf, StagedLaplacian),
    /// The deformations, each with its input, output mesh and picture: the cactus, then the body.
    pub deformations: Vec<(PathBuf, PathBuf, PathBuf, Deformation)>,
}

/// The handles of the demo's body: vertices below `y = -7.6` (the feet) fixed, those beyond
/// `|x| = 7` (the hands) raised by 2 and brought forward by 1 (decimetres).
pub fn raised_hands(mesh: &TriMesh) -> Vec<(VertexId, Vec3)> {
    mesh.positions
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
        .collect()
}

/// Stages the demo's ARAP half (see the module docs) under `dir` in `tx`, from the bundled data of
/// the repository root `root`.
///
/// # Errors
/// The errors of reading the bundled files and of [`stage_deformation`].
pub fn arap_demo(tx: &mut Transaction, root: &Path, dir: &Path) -> crate::Result<ArapDemo> {
    tx.create_dir_all(dir)?;
    let body_path = root.join("data/makehuman/body_tpose.obj");
    let body_report = MeshReport::of_file(&body_path)?;
    let body = io::read_trimesh(&body_path)?;
    let (l_path, m_path) = (dir.join("body_L.mtx"), dir.join("body_M.mtx"));
    let laplacian = stage_laplacian(tx, &body, &l_path, Some((&m_path, MassKind::Voronoi)))?;
    let cactus_path = root.join("data/cgal_arap/cactus.off");
    let cactus = io::read_mesh(&cactus_path, crate::mesh::BuildOptions::default())?.mesh;
    let cactus_handles = read_handles(
        &root.join("data/cgal_arap/cactus.sel"),
        cactus.positions.as_slice(),
    )?;
    let moved = raised_hands(&body);
    tx.write_bytes(
        &dir.join("body_handles.txt"),
        encode_handles("index x y z: feet fixed, hands raised (decimetres)", &moved).as_bytes(),
    )?;
    let body_handles: (Vec<_>, Vec<_>) = moved.into_iter().unzip();
    let runs = [
        (
            cactus_path,
            &cactus,
            cactus_handles,
            "cactus",
            Acceleration::Anderson { window: 5 },
            (200, 1e-6),
        ),
        (
            body_path,
            &body,
            body_handles,
            "body",
            Acceleration::Lbfgs { memory: 3 },
            (300, 1e-7),
        ),
    ];
    let mut deformations = Vec::new();
    for (input, mesh, (handles, targets), name, acceleration, (max_iterations, tolerance)) in runs {
        let options = SolveOptions {
            max_iterations,
            tolerance,
            acceleration,
        };
        let out = dir.join(format!("{name}_deformed.obj"));
        let png = dir.join(format!("{name}.png"));
        let d = stage_deformation(
            tx,
            mesh,
            &handles,
            &targets,
            ArapEnergy::SpokesAndRims,
            &options,
            &out,
            Some(&png),
        )?;
        deformations.push((input, out, png, d));
    }
    Ok(ArapDemo {
        body: body_report,
        laplacian: (l_path, m_path, laplacian),
        deformations,
    })
}
