//! The one-shot front door: deform a mesh by handle targets, starting from its rest positions.

use super::{rest_positions, Arap, ArapEnergy, ArapError, SolveOptions, SolveReport};
use crate::interrupt::Interrupt;
use crate::math::Vec3;
use crate::mesh::{TriMesh, VertexId};

/// Options of [`deform`]: the energy of the set-up and the iterations of the solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArapOptions {
    /// Which edges make up each vertex's cell.
    pub energy: ArapEnergy,
    /// Iteration cap, tolerance and acceleration.
    pub solve: SolveOptions,
}

/// What [`deform`] returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Deformation {
    /// The deformed positions, one per vertex of the mesh.
    pub positions: Vec<Vec3>,
    /// What the solve did.
    pub report: SolveReport,
}

/// Deforms `mesh` so that `handles[k]` sits at `targets[k]`, minimizing the ARAP energy from the
/// rest positions (libigl's `arap_precomputation` then `arap_solve`). For several solves on one
/// handle set, set up an [`Arap`] once and call [`Arap::solve`] repeatedly: the factorization is
/// the expensive part.
///
/// ```
/// use darts::arap::{deform, ArapOptions};
/// use darts::math::Vec3;
/// use darts::mesh::{TriMesh, VertexId};
/// // A 3 x 3 grid of unit squares' corners; lift the four corners by one: the whole grid follows.
/// let p: Vec<Vec3> = (0..9).map(|k| Vec3::new((k % 3) as f64, (k / 3) as f64, 0.0)).collect();
/// let mut faces = Vec::new();
/// for (i, j) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
///     let v = 3 * j + i;
///     faces.extend([[v, v + 1, v + 4], [v, v + 4, v + 3]]);
/// }
/// let mesh = TriMesh::from_triangles(p.clone(), &faces).unwrap();
/// let handles = [0, 2, 6, 8].map(VertexId);
/// let lift = Vec3::new(0.0, 0.0, 1.0);
/// let targets: Vec<Vec3> = handles.iter().map(|h| p[h.idx()] + lift).collect();
/// let result = deform(&mesh, &handles, &targets, &ArapOptions::default()).unwrap();
/// for (x, p) in result.positions.iter().zip(&p) {
///     assert!((x - (p + lift)).norm() < 1e-6);
/// }
/// assert!(result.report.final_energy() < 1e-10);
/// ```
///
/// # Errors
///
/// As [`Arap::new`] (bad handles, a component without a handle, an invalid mesh, a failed
/// factorization) and [`Arap::solve`] (a target count other than the handle count, a non-finite
/// target, an invalid option).
pub fn deform(
    mesh: &TriMesh,
    handles: &[VertexId],
    targets: &[Vec3],
    options: &ArapOptions,
) -> Result<Deformation, ArapError> {
    deform_from(mesh, handles, targets, rest_positions(mesh), options, None)
}

/// [`deform`] from the positions `start` (one per vertex) instead of the rest positions, asking
/// `interrupt` once per iteration (libigl's `arap_solve` with an initial guess; Python's
/// `darts.arap`).
///
/// ```
/// use darts::arap::{deform, deform_from, rest_positions, ArapError, ArapOptions};
/// use darts::interrupt::Interrupt;
/// use darts::math::Vec3;
/// use darts::mesh::{TriMesh, VertexId};
/// let p = vec![Vec3::new(0., 0., 0.), Vec3::new(1., 0., 0.), Vec3::new(1., 1., 0.), Vec3::new(0., 1., 0.)];
/// let mesh = TriMesh::from_triangles(p.clone(), &[[0, 1, 2], [0, 2, 3]])?;
/// let (handles, targets) = ([VertexId(0), VertexId(1)], [p[0], Vec3::new(0., 1., 0.)]);
/// let options = ArapOptions::default();
/// // From the rest positions it is `deform`.
/// let from_rest = deform_from(&mesh, &handles, &targets, rest_positions(&mesh), &options, None)?;
/// let one_shot = deform(&mesh, &handles, &targets, &options)?;
/// assert_eq!(from_rest.positions, one_shot.positions);
/// assert_eq!(from_rest.report.energies, one_shot.report.energies);
/// // From the result, it starts at the result's energy.
/// let again = deform_from(&mesh, &handles, &targets, from_rest.positions.clone(), &options, None)?;
/// assert_eq!(again.report.energies[0], from_rest.report.final_energy());
/// // A caller's interrupt stops it.
/// let stop = Some(Interrupt::new(|| true));
/// let e = deform_from(&mesh, &handles, &targets, rest_positions(&mesh), &options, stop);
/// assert!(matches!(e, Err(ArapError::Interrupted { .. })));
/// # Ok::<(), darts::Error>(())
/// ```
///
/// # Errors
///
/// As [`deform`]; [`ArapError::LengthMismatch`] when `start` has another length than the mesh's
/// vertex count; [`ArapError::Interrupted`] when `interrupt` asks to stop.
pub fn deform_from(
    mesh: &TriMesh,
    handles: &[VertexId],
    targets: &[Vec3],
    start: Vec<Vec3>,
    options: &ArapOptions,
    interrupt: Option<Interrupt>,
) -> Result<Deformation, ArapError> {
    let mut arap = Arap::with_handles(mesh, options.energy, handles)?;
    arap.set_interrupt(interrupt);
    let mut positions = start;
    let report = arap.solve(targets, &mut positions, &options.solve)?;
    Ok(Deformation { positions, report })
}
