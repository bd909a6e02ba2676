//! As-rigid-as-possible deformation: a Cholesky-prefactored local/global solver.
//!
//! ```
//! use darts::arap::{Arap, ArapEnergy, SolveOptions};
//! use darts::mesh::{TriMesh, Vec3, VertexId};
//! // A square of two triangles; pin two corners, move one.
//! let p = vec![Vec3::new(0., 0., 0.), Vec3::new(1., 0., 0.), Vec3::new(1., 1., 0.), Vec3::new(0., 1., 0.)];
//! let mesh = TriMesh::from_triangles(p.clone(), &[[0, 1, 2], [0, 2, 3]]).unwrap();
//! let mut arap = Arap::new(&mesh, ArapEnergy::SpokesAndRims, &[VertexId(0), VertexId(1)], &[]).unwrap();
//! let mut x = p.clone();
//! let report = arap.solve(&[p[0], p[1]], &mut x, &SolveOptions::default()).unwrap();
//! assert!(report.final_energy() < 1e-20);
//! ```

mod anderson;
mod cells;
pub mod error;
mod lanes;
mod quasi_newton;
pub mod rotation;
pub mod solver;

pub use error::ArapError;
pub use solver::{rest_positions, Acceleration, Arap, PhaseTimes, SolveOptions, SolveReport};

/// Which edges make up the cell of each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ArapEnergy {
    /// Every edge of every face around the vertex (Chao et al. 2010), libigl's default for triangle
    /// meshes in 3D.
    #[default]
    SpokesAndRims,
    /// The edges at the vertex (Sorkine & Alexa 2007; Eq. 6 of the DARTs seed).
    Spokes,
}
