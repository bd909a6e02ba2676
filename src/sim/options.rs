//! The simulator's options: material, time stepping, iterations, contact.

use super::{Material, SimError};
use crate::math::Vec3;

/// How a [`super::Cloth`] steps (SI units: metres, seconds, kilograms).
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// The cloth's material ([`super::MaterialName`] gives the presets).
    pub material: Material,
    /// Implicit Euler steps per output frame (each a substep of the frame time).
    pub substeps: usize,
    /// Local/global iterations per substep at most.
    pub max_iterations: usize,
    /// A substep's iterations stop when an iteration lowers the step's energy by less than this
    /// fraction of it; 0 runs every one of `max_iterations`.
    pub tolerance: f64,
    /// Anderson acceleration's window (`None`: plain local/global iterations).
    pub anderson_window: Option<usize>,
    /// Distance the cloth keeps from the body, metres.
    pub clearance: f64,
    /// Weight of a contact constraint relative to the vertex's inertia `m / h²` (a stiff penalty:
    /// the contact enters the global matrix's diagonal).
    pub contact_stiffness: f64,
    /// Minimum distance kept between two garment vertices that are not neighbours on the rest
    /// garment (self-collision of vertices), metres; 0 switches it off.
    pub thickness: f64,
    /// Gravity, m/s², in the body frame (Y up).
    pub gravity: Vec3,
    /// Metres per unit of the positions given and returned (the body frame: 0.1, decimetres).
    pub metres_per_unit: f64,
    /// Frames a clip's simulation first settles for with the body and pins held at frame 0
    /// ([`super::simulate_clip`]).
    pub settle_frames: usize,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            material: Material::default(),
            substeps: 4,
            max_iterations: 30,
            tolerance: 1e-4,
            anderson_window: Some(5),
            clearance: 0.004,
            contact_stiffness: 1e3,
            thickness: 0.004,
            gravity: Vec3::new(0.0, -9.81, 0.0),
            metres_per_unit: 0.1,
            settle_frames: 12,
        }
    }
}

impl SimOptions {
    /// Checks every option's range (and the material's).
    ///
    /// # Errors
    /// [`SimError::InvalidOption`] naming the first option out of range.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |m: String| Err(SimError::InvalidOption(m));
        if let Err(m) = self.material.check() {
            return bad(m);
        }
        if !(1..=1000).contains(&self.substeps) {
            return bad(format!(
                "substeps must be in 1..=1000, got {}",
                self.substeps
            ));
        }
        if !(1..=100_000).contains(&self.max_iterations) {
            return bad(format!(
                "max_iterations must be in 1..=100000, got {}",
                self.max_iterations
            ));
        }
        if self.settle_frames > 100_000 {
            return bad(format!(
                "settle_frames must be at most 100000, got {}",
                self.settle_frames
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return bad(format!(
                "tolerance must be finite and >= 0, got {}",
                self.tolerance
            ));
        }
        if let Some(w) = self.anderson_window {
            if !(1..=50).contains(&w) {
                return bad(format!("the Anderson window must be in 1..=50, got {w}"));
            }
        }
        let lengths = [
            ("clearance", self.clearance),
            ("thickness", self.thickness),
            ("contact_stiffness", self.contact_stiffness),
        ];
        for (name, v) in lengths {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.metres_per_unit.is_finite() && self.metres_per_unit > 0.0) {
            return bad(format!(
                "metres_per_unit must be finite and > 0, got {}",
                self.metres_per_unit
            ));
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return bad("gravity must be finite".into());
        }
        Ok(())
    }
}
