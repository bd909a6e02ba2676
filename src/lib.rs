//! # darts
//!
//! Geometry processing for garments on human bodies, after two papers: *DARTs: Deformable Animation
//! Ready Templates for Clothing Humans* (feature lines on a body, nine garment templates cut along
//! them, a template deformed so its lines follow target lines) and *SCALE: Modeling Clothed Humans
//! with a Surface Codec of Articulated Local Elements* (a clothed body as local patches on the body,
//! predicted by a UNet and an MLP: `nets::scale`).
//! Its core is a sparse solver: validated half-edge triangle meshes, the cotangent Laplacian and mass
//! matrices at libigl's precision, and a Cholesky-prefactored ARAP (as-rigid-as-possible) solver.
//!
//! ## Architecture
//!
//! Modules in layers; each uses only the layers below it (see `ARCHITECTURE.md` in the repository
//! for the data flow and where the learned plug-ins attach):
//!
//! | layer | modules | what they hold |
//! |---|---|---|
//! | 0 | [`math`], [`rng`], [`interrupt`], [`names`] | `Vec3` and finiteness checks; the one seeded generator; a caller's stop request; the name tables of option values |
//! | 1 | [`linalg`] | faer CSC sparse matrices, Cholesky (analysis, factorization, solves), L-BFGS history |
//! | 2 | [`mesh`] | typed ids, half-edge connectivity, validated construction, geometry, Laplacian, mass |
//! | 3 | [`io`], [`query`], [`camera`], [`render`], [`lines`] | files; closest points and signed distance; cameras and masks; PNG pictures; feature lines and their losses |
//! | 4 | [`arap`] | the ARAP solver: one-shot [`arap::deform`], prefactored [`arap::Arap`] |
//! | 5 | [`template`] | the 13 body lines and nine garment templates |
//! | 6 | [`fit`] | template lines to target lines, with a body or scan prior; synthetic evaluation |
//! | 7 | [`anim`] | rigs, skinning, motion, the dressed-body animation pipeline, glTF |
//! | 8 | `nets` (feature `nets`) | the SCALE plug-in: positional map, local frames, network, training, evaluation |
//!
//! Each module returns its own typed error; [`Error`] wraps them all for applications.
//!
//! ## Conventions (stated once)
//! - Ids are 0-based and typed ([`mesh::VertexId`], [`mesh::FaceId`], ...).
//! - Faces are counter-clockwise seen from outside; quads and n-gons are triangulated by the rule of
//!   [`mesh::triangulate_polygon`] (quads: the shorter diagonal).
//! - Positions are `f64` ([`math::Vec3`]) in the caller's units; the bundled body is in
//!   decimetres, Y up, facing +Z.
//! - The cotangent Laplacian is libigl's: `+1/2 (cot a + cot b)` off the diagonal, minus the row sum on
//!   it, negative semidefinite ([`mesh::cotan_laplacian`]).
//! - Sparse matrices are faer's CSC ([`linalg::SparseMatrix`]), convertible to `nalgebra-sparse` and
//!   `sprs` (cargo features of those names, on by default).
//!
//! ## Examples
//!
//! Read a mesh, look at it, write it (full `f64` round trip):
//! ```
//! # fn main() -> darts::Result<()> {
//! use std::path::Path;
//! let cactus = darts::io::read_trimesh(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/cgal_arap/cactus.off")))?;
//! assert_eq!((cactus.n_vertices(), cactus.n_faces()), (620, 1236));
//! let out = std::env::temp_dir().join(format!("darts-doc-{}.obj", std::process::id()));
//! darts::io::write_trimesh(&out, &cactus)?;
//! let back = darts::io::read_trimesh(&out)?;
//! assert_eq!(back.positions.as_slice(), cactus.positions.as_slice());
//! # std::fs::remove_file(&out).ok();
//! # Ok(()) }
//! ```
//!
//! The cotangent Laplacian (libigl's `cotmatrix`) and the Voronoi mass matrix (`massmatrix`):
//! ```
//! # fn main() -> darts::Result<()> {
//! use darts::math::Vec3;
//! use darts::mesh::{cotan_laplacian, mass_matrix, MassKind, TriMesh};
//! // A regular tetrahedron: every row of L sums to zero, the masses to the surface area.
//! let p = [[1., 1., 1.], [1., -1., -1.], [-1., 1., -1.], [-1., -1., 1.]].map(Vec3::from);
//! let mesh = TriMesh::from_triangles(p.to_vec(), &[[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])?;
//! let l = cotan_laplacian(&mesh);
//! let ones = darts::linalg::mul_vec(&l, &[1.0; 4]);
//! assert!(ones.iter().all(|r| r.abs() < 1e-12));
//! let m = mass_matrix(&mesh, MassKind::Voronoi);
//! let area: f64 = darts::linalg::mul_vec(&m, &[1.0; 4]).iter().sum();
//! assert!((area - 8.0 * 3f64.sqrt()).abs() < 1e-12);
//! # Ok(()) }
//! ```
//!
//! ARAP in one call (libigl's `arap_precomputation` + `arap_solve`), on CGAL's cactus benchmark:
//! ```
//! # fn main() -> darts::Result<()> {
//! use std::path::Path;
//! use darts::arap::{deform, ArapOptions};
//! let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/cgal_arap"));
//! let cactus = darts::io::read_trimesh(&dir.join("cactus.off"))?;
//! let (handles, targets) = darts::io::read_sel_def(&dir.join("cactus.sel"), cactus.positions.as_slice())?;
//! let result = deform(&cactus, &handles, &targets, &ArapOptions::default())?;
//! for (h, t) in handles.iter().zip(&targets) {
//!     assert_eq!(result.positions[h.idx()], *t); // handles land exactly on their targets
//! }
//! let e = &result.report.energies; // one per iteration, the start first
//! assert!(e[e.len() - 1] < 0.5 * e[0]);
//! # Ok(()) }
//! ```
//!
//! ARAP prefactored: set up once, solve for many handle positions (each solve reuses the factor):
//! ```
//! # fn main() -> darts::Result<()> {
//! use darts::arap::{rest_positions, Arap, ArapEnergy, SolveOptions};
//! use darts::math::Vec3;
//! use darts::mesh::{TriMesh, VertexId};
//! let p: Vec<Vec3> = (0..8).map(|k| Vec3::new((k % 4) as f64, (k / 4) as f64, 0.0)).collect();
//! let strip = [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6]];
//! let mesh = TriMesh::from_triangles(p.clone(), &strip)?;
//! let mut arap = Arap::with_handles(&mesh, ArapEnergy::Spokes, &[VertexId(0), VertexId(4), VertexId(3)])?;
//! let mut x = rest_positions(&mesh);
//! for lift in [0.5, 1.0, 1.5] {
//!     let targets = [p[0], p[4], p[3] + Vec3::new(0.0, 0.0, lift)];
//!     let report = arap.solve(&targets, &mut x, &SolveOptions::default())?;
//!     assert!(x[3].z == lift && x[7].z > 0.0 && report.final_energy() > 0.0);
//! }
//! # Ok(()) }
//! ```
//!
//! A garment template: a mesh whose boundary loops are its named feature lines:
//! ```
//! # fn main() -> darts::Result<()> {
//! use std::path::Path;
//! use darts::template::{Category, Template};
//! let library = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/templates"));
//! let skirt = Template::load(library, Category::Skirt)?;
//! assert_eq!(skirt.line_names(), ["waist", "hem"]);
//! assert_eq!(darts::mesh::topology::boundary_loops(&skirt.mesh.connectivity).len(), 2);
//! # Ok(()) }
//! ```
//!
//! A fit: widen the skirt's hem by a fifth and let the template follow, outside the body:
//! ```
//! # fn main() -> darts::Result<()> {
//! use std::path::Path;
//! use darts::fit::{fit, FitInputs, FitOptions};
//! use darts::query::SurfaceQuery;
//! use darts::template::{Category, Template};
//! let data = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data"));
//! let skirt = Template::load(&data.join("templates"), Category::Skirt)?;
//! let body = SurfaceQuery::new(&darts::io::read_trimesh(&data.join("makehuman/body_apose.obj"))?)?;
//! let mut targets = skirt.lines.clone();
//! let hem = &mut targets[1];
//! let c = hem.centroid();
//! for p in &mut hem.points {
//!     let r = *p - c;
//!     *p = c + darts::math::Vec3::new(1.2 * r.x, r.y, 1.2 * r.z);
//! }
//! let inputs = FitInputs { targets: &targets, prior: Some(&body), scan: None, silhouette: None, progress: None, interrupt: None, initial: None };
//! let result = fit(&skirt, inputs, &FitOptions::default())?;
//! assert!(result.report.line_error_max < 0.01); // decimetres: under 1 mm
//! # Ok(()) }
//! ```
//!
//! Animation: pose the body with a retargeted motion-capture frame (linear blend skinning):
//! ```
//! # fn main() -> darts::Result<()> {
//! use std::path::Path;
//! use darts::anim::{motion_for, pose_mesh, Bvh, JointSource, Rig, SkinWeights, SkinningMethod};
//! let data = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data"));
//! let body = darts::io::read_trimesh(&data.join("makehuman/body_apose.obj"))?;
//! let rig = Rig::from_json_file(&data.join("makehuman/rig.cmu_mb.json"), JointSource::DefaultPositions)?;
//! let (weights, _) = SkinWeights::from_json_file(&data.join("makehuman/weights.cmu_mb.json"), &rig, body.n_vertices())?;
//! let clip_path = data.join("motion/01_01.bvh");
//! let motion = motion_for(&Bvh::from_file(&clip_path)?, &clip_path, &rig, Some(0..2), None)?;
//! let posed = pose_mesh(&body, &rig, &weights, &motion.poses[1], SkinningMethod::Linear)?;
//! assert_eq!(posed.n_vertices(), body.n_vertices());
//! # Ok(()) }
//! ```
//!
//! Feature lines and their training losses (value and analytic gradient):
//! ```
//! # fn main() -> darts::Result<()> {
//! use darts::lines::{chamfer, ChamferOptions};
//! use darts::math::Vec3;
//! let a: Vec<Vec3> = (0..16).map(|k| Vec3::new((k as f64 * 0.4).cos(), (k as f64 * 0.4).sin(), 0.0)).collect();
//! let b: Vec<Vec3> = a.iter().map(|p| p + Vec3::new(0.0, 0.0, 0.1)).collect();
//! let loss = chamfer(&a, &b, &ChamferOptions::default())?;
//! assert!(loss.value > 0.0 && loss.grad_a.len() == a.len());
//! # Ok(()) }
//! ```

// Every public function returning a `Result` says when it fails, and every one that can panic when.
#![warn(clippy::missing_errors_doc, clippy::missing_panics_doc)]

pub mod anim;
pub mod arap;
pub mod camera;
pub mod demo;
pub mod error;
pub mod fit;
pub mod interrupt;
pub mod io;
pub mod linalg;
pub mod lines;
pub mod math;
pub mod mesh;
pub mod names;
#[cfg(feature = "nets")]
pub mod nets;
pub mod query;
pub mod render;
pub mod rng;
pub mod sim;
pub mod template;

pub use error::{Error, Result};
