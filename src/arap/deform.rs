//! The one-shot front door: deform a mesh by handle targets, starting from its rest positions.

use super::{rest_positions, Arap, ArapEnergy, ArapError, SolveOptions, SolveReport};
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
    let mut arap = Arap::with_handles(mesh, options.energy, handles)?;
    let mut positions = rest_positions(mesh);
    let report = arap.solve(targets, &mut positions, &options.solve)?;
    Ok(Deformation { positions, report })
}
