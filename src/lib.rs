//! # darts
//!
//! Geometry processing for garment templates on human bodies: validated half-edge triangle meshes,
//! the cotangent Laplacian and mass matrices at libigl precision, and mesh files.
//!
//! ## Conventions (stated once)
//! - Ids are 0-based and typed ([`mesh::VertexId`], [`mesh::FaceId`], ...).
//! - Faces are counter-clockwise seen from outside; quads and n-gons are triangulated by the rule of
//!   [`mesh::polygons::triangulate_polygon`] (quads: the shorter diagonal).
//! - Positions are `f64` in the caller's units; the bundled body is in decimetres, Y up.
//! - The cotangent Laplacian is libigl's: `+1/2 (cot a + cot b)` off the diagonal, minus the row sum on
//!   it, negative semidefinite ([`mesh::cotan_laplacian`]).
//! - Sparse matrices are faer's CSC ([`linalg::SparseMatrix`]), convertible to `nalgebra-sparse` and
//!   `sprs`.

pub mod anim;
pub mod arap;
pub mod camera;
pub mod error;
pub mod fit;
pub mod io;
pub mod linalg;
pub mod lines;
pub mod math;
pub mod mesh;
pub mod query;
pub mod render;
pub mod rng;
pub mod template;

pub use error::{Error, Result};
