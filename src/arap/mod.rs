//! As-rigid-as-possible deformation: a Cholesky-prefactored local/global solver.
//!
//! ```
//! use darts::arap::{rest_positions, Arap, ArapEnergy, SolveOptions};
//! use darts::math::Vec3;
//! use darts::mesh::{TriMesh, VertexId};
//! // A square of two triangles; keep corner 0 in place and move corner 1 a quarter turn around
//! // it: the square follows rigidly.
//! let p = vec![Vec3::new(0., 0., 0.), Vec3::new(1., 0., 0.), Vec3::new(1., 1., 0.), Vec3::new(0., 1., 0.)];
//! let mesh = TriMesh::from_triangles(p.clone(), &[[0, 1, 2], [0, 2, 3]]).unwrap();
//! let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &[VertexId(0), VertexId(1)]).unwrap();
//! let mut x = rest_positions(&mesh);
//! let report = arap.solve(&[p[0], Vec3::new(0., 1., 0.)], &mut x, &SolveOptions::default()).unwrap();
//! assert!((x[2] - Vec3::new(-1., 1., 0.)).norm() < 1e-6);
//! assert!((x[3] - Vec3::new(-1., 0., 0.)).norm() < 1e-6);
//! assert!(report.final_energy() < 1e-12);
//! ```
//!
//! [`deform`] does a one-shot solve from the rest positions; [`Arap`] keeps the factorization
//! for repeated solves with moved handles.

mod adjoint;
pub use adjoint::{AdjointOptions, ArapGradients};
mod anderson;
pub(crate) use anderson::Anderson;
mod cells;
mod deform;
mod error;
mod fixed_point;
mod lanes;
mod lbfgs;
mod options;
mod roles;
mod rotation;
mod solve;
mod solver;
mod system;

pub use deform::{deform, deform_from, ArapOptions, Deformation};
pub use error::ArapError;
pub use options::{
    Acceleration, AccelerationKind, PhaseTimes, SoftUpdate, SolveOptions, SolveReport, StopRule,
};
pub use rotation::{fit_rotation, fit_rotation_warm, fit_rotations_warm, LANES};
pub use solver::{rest_positions, Arap};

/// Which edges make up the cell of each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ArapEnergy {
    /// Every edge of every face around the vertex (Chao et al. 2010), libigl's default for triangle
    /// meshes in 3D.
    #[default]
    SpokesAndRims,
    /// The edges at the vertex (Sorkine & Alexa 2007; Eq. 6 of the DARTs paper).
    Spokes,
}

crate::names::named! {
    ArapEnergy, "ARAP energy" {
        SpokesAndRims = "spokes-and-rims": "libigl's default: all edges of the faces around each vertex",
        Spokes = "spokes": "Sorkine & Alexa 2007: the edges at each vertex",
    }
}
