//! Cloth materials by name, in SI units.
//!
//! Each preset is a membrane with stretch and compression limits (the deformation gradient's
//! singular values held in `[min_strain, max_strain]` by a strain element of stiffness
//! `stretch_stiffness`), a bending stiffness, an areal density and the stiffness of the template's
//! springs. Figures are typical of the fabrics' published ranges (areal density of woven and knitted
//! garments 60-400 g/m²; bending rigidity 1e-7 to 1e-4 N·m), chosen so that the garments drape
//! visibly differently, not measured on a fabric.

use crate::names::Named;

/// A cloth material (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Areal density, kg/m².
    pub density: f64,
    /// Weight of the strain elements, N/m: the energy of a triangle of rest area `A` is
    /// `stretch_stiffness * A / 2 * |F - P(F)|²`, `P(F)` the nearest deformation gradient whose
    /// singular values lie in `[min_strain, max_strain]`.
    pub stretch_stiffness: f64,
    /// The least singular value of the deformation gradient the strain element allows (compression
    /// limit, 1 = none).
    pub min_strain: f64,
    /// The largest singular value the strain element allows (stretch limit).
    pub max_strain: f64,
    /// Bending stiffness, N·m (J): each interior edge's energy is `bending_stiffness * 3 / (A1 + A2)
    /// / 2 * (|K x| - |K x_rest|)²`, `K` its hinge stencil (Bergou et al. 2006) and `A1, A2` its two
    /// triangles' rest areas.
    pub bending_stiffness: f64,
    /// Stiffness of the template's springs (along and across seams, along lines), N/m.
    pub spring_stiffness: f64,
    /// Stiffness-proportional (Rayleigh) damping of the strain elements, s: the step adds
    /// `damping / h` times the strain elements' energy of the step's displacement. Rigid motions are
    /// not damped.
    pub damping: f64,
    /// Coulomb friction coefficient against the body.
    pub friction: f64,
}

/// The named presets, in the order [`MaterialName::ALL`] lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum MaterialName {
    /// Plain-woven cotton (shirting): 150 g/m², moderately stiff.
    #[default]
    Cotton,
    /// Silk: light (60 g/m²) and limp.
    Silk,
    /// Denim: heavy (400 g/m²) and stiff.
    Denim,
    /// Cotton jersey (knit): 200 g/m², limp, stretches further.
    Jersey,
}

impl MaterialName {
    /// Every preset.
    pub const ALL: [MaterialName; 4] = [Self::Cotton, Self::Silk, Self::Denim, Self::Jersey];

    /// The preset's name as the command line and Python spell it: its name in
    /// [`Named::TABLE`].
    pub fn name(self) -> &'static str {
        Named::name(self)
    }

    /// The preset's parameters.
    pub fn material(self) -> Material {
        match self {
            Self::Cotton => Material {
                density: 0.15,
                stretch_stiffness: 60.0,
                min_strain: 0.85,
                max_strain: 1.06,
                bending_stiffness: 4e-6,
                spring_stiffness: 20.0,
                damping: 0.004,
                friction: 0.4,
            },
            Self::Silk => Material {
                density: 0.06,
                stretch_stiffness: 30.0,
                min_strain: 0.85,
                max_strain: 1.05,
                bending_stiffness: 5e-7,
                spring_stiffness: 10.0,
                damping: 0.002,
                friction: 0.25,
            },
            Self::Denim => Material {
                density: 0.40,
                stretch_stiffness: 150.0,
                min_strain: 0.9,
                max_strain: 1.04,
                bending_stiffness: 4e-5,
                spring_stiffness: 50.0,
                damping: 0.006,
                friction: 0.5,
            },
            Self::Jersey => Material {
                density: 0.20,
                stretch_stiffness: 40.0,
                min_strain: 0.8,
                max_strain: 1.12,
                bending_stiffness: 1.5e-6,
                spring_stiffness: 15.0,
                damping: 0.004,
                friction: 0.5,
            },
        }
    }
}

crate::names::named! {
    MaterialName, "material" {
        Cotton = "cotton": "plain-woven cotton (shirting): 150 g/m², moderately stiff",
        Silk = "silk": "light (60 g/m²) and limp",
        Denim = "denim": "heavy (400 g/m²) and stiff",
        Jersey = "jersey": "cotton knit: 200 g/m², limp, stretches further",
    }
}

impl Default for Material {
    fn default() -> Self {
        MaterialName::default().material()
    }
}

impl Material {
    /// Checks every parameter's range.
    ///
    /// # Errors
    /// A message naming the first parameter out of range.
    pub fn check(&self) -> Result<(), String> {
        let Material {
            density,
            stretch_stiffness,
            min_strain,
            max_strain,
            bending_stiffness,
            spring_stiffness,
            damping,
            friction,
        } = *self;
        let positive = [
            ("density", density),
            ("stretch_stiffness", stretch_stiffness),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("material {name} must be finite and > 0, got {v}"));
            }
        }
        let non_negative = [
            ("bending_stiffness", bending_stiffness),
            ("spring_stiffness", spring_stiffness),
            ("damping", damping),
            ("friction", friction),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("material {name} must be finite and >= 0, got {v}"));
            }
        }
        if !(min_strain.is_finite()
            && max_strain.is_finite()
            && 0.0 < min_strain
            && min_strain <= 1.0
            && 1.0 <= max_strain)
        {
            return Err(format!(
                "material strain limits must satisfy 0 < min_strain <= 1 <= max_strain, got {min_strain} and {max_strain}"
            ));
        }
        Ok(())
    }
}
