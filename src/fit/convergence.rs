//! How far a fit is from a stationary point: the windowed energy decrease its stopping rule
//! bounds, and the gradient norm its report states.

use super::terms::Terms;
use super::FitError;
use crate::arap::Arap;
use crate::math::Vec3;
use crate::mesh::VertexId;

/// The relative energy decrease over the last `window` iterations (fewer when fewer ran; 0 for
/// fewer than two energies).
pub fn window_decrease(energies: &[f64], window: usize) -> f64 {
    if energies.len() < 2 {
        return 0.0;
    }
    let k = energies.len() - 1;
    let w = window.min(k);
    (energies[k - w] - energies[k]) / energies[k].abs().max(1e-300)
}

/// The norm of the fit energy's gradient at `x` over the vertices not in `fixed` (`scratch`: one
/// vector per vertex).
///
/// # Errors
/// When an energy or a distance cannot be evaluated.
pub fn gradient_norm(
    evaluator: &mut Arap,
    terms: &Terms<'_>,
    x: &[Vec3],
    fixed: &[VertexId],
    scratch: &mut [Vec3],
) -> Result<f64, FitError> {
    let mut g = vec![Vec3::zeros(); x.len()];
    evaluator.energy_gradient(x, &mut g)?;
    terms.evaluate(x, scratch)?;
    for (gi, si) in g.iter_mut().zip(scratch.iter()) {
        *gi += si;
    }
    for v in fixed {
        g[v.idx()] = Vec3::zeros();
    }
    Ok(g.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt())
}
