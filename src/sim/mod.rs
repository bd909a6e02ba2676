//! Cloth simulation by projective dynamics on darts' factored core.
//!
//! A garment is a triangle mesh with a rest shape, springs and pinned vertices ([`ClothSpec`]).
//! [`Cloth`] steps it by implicit Euler, each step one minimization solved by local/global
//! iterations (Bouaziz et al. 2014, "Projective Dynamics: Fusing Constraint Projections for Fast
//! Simulation"; Liu et al. 2013 for springs): a constant global matrix factored once, a local step
//! of per-element projections, Anderson acceleration with an energy safeguard (Peng et al. 2018).
//!
//! **Elements.** Triangle strain with limits on the deformation gradient's singular values
//! (stretch and compression limits), hinge bending (the stencil of Bergou et al. 2006, its
//! curvature vector held at its rest length, so curved rest shapes are at rest), the template's
//! springs at their rest lengths, stiffness-proportional damping, gravity. Pinned vertices follow
//! targets given per frame (the skinned garment's waist or neck) and are eliminated from the
//! unknowns.
//!
//! **Body contact.** The body is posed per frame and interpolated linearly per substep. At each
//! substep every vertex whose predicted position is within the clearance (plus its travel) of the
//! body gets a half-space constraint at its closest body point, a diagonal weight in the global
//! matrix: contacts that appear are rank-one updates of the factor
//! ([`crate::linalg::cholesky::Cholesky::add_to_diagonal`]), a released one refactors once. A vertex that
//! was outside at the last substep and is inside at the new one is pushed back on the side it
//! came from (its tracked body point, carried by the body's motion), so fast limbs do not pull
//! the cloth through. After the solve, a vertex still inside is put on the clearance surface;
//! Coulomb friction filters the tangential velocity of vertices in contact.
//!
//! **Self-collision**: vertices closer than the thickness that are not rest neighbours are pushed
//! apart (vertex against vertex only; see `self_contact`).
//!
//! **Units.** Positions in and out are in body units (the body frame's decimetres by default,
//! [`SimOptions::metres_per_unit`]); internally, and in every option and material, SI: metres,
//! seconds, kilograms.
//!
//! **Determinism.** Every loop runs in a fixed order and the factor's solves are deterministic:
//! the same inputs give the same bytes.

mod body;
mod clip;
mod cloth;
mod elements;
mod error;
mod grid;
mod material;
mod options;
mod self_contact;
mod system;

pub use body::CollisionBody;
pub use clip::{simulate_clip, Clip, FrameProgress, SimFrame};
pub use cloth::{Cloth, ClothSpec, FrameStats};
pub use error::SimError;
pub use material::{Material, MaterialName};
pub use options::SimOptions;
