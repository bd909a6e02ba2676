//! A small L-BFGS minimiser (two-loop recursion, Armijo backtracking) over vertex positions, on
//! the shared L-BFGS history (serial sums, identity initial inverse Hessian).

use super::FitError;
use crate::linalg::lbfgs::{History, Summation};
use crate::math::Vec3;

/// L-BFGS settings.
#[derive(Clone, Copy, Debug)]
pub struct LbfgsOptions {
    /// History length `m`.
    pub memory: usize,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when the energy changes by less than this, relatively (or the gradient vanishes).
    pub tolerance: f64,
}

/// What the minimiser did.
#[derive(Clone, Debug)]
pub struct LbfgsResult {
    /// Energy after each iteration (index 0: the start).
    pub energies: Vec<f64>,
    /// Iterations.
    pub iterations: usize,
    /// Whether the stopping rule was met.
    pub converged: bool,
}

fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    Summation::Serial.dot(a, b)
}

/// Minimises `f` from `x` (in place). `f(x, g)` returns the value and writes the gradient.
/// Each iteration costs one gradient evaluation plus backtracking steps and O(m V).
///
/// # Errors
///
/// Only the first error returned by `f`, unchanged.
pub fn minimize(
    x: &mut [Vec3],
    mut f: impl FnMut(&[Vec3], &mut [Vec3]) -> Result<f64, FitError>,
    options: &LbfgsOptions,
) -> Result<LbfgsResult, FitError> {
    let n = x.len();
    let m = options.memory.max(1);
    let mut g = vec![Vec3::zeros(); n];
    let mut e = f(x, &mut g)?;
    let mut energies = vec![e];
    let mut history = History::serial(m, n);
    let mut x_new = vec![Vec3::zeros(); n];
    let mut g_new = vec![Vec3::zeros(); n];
    let mut d = vec![Vec3::zeros(); n];
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        // Two-loop recursion: d = -H g.
        d.copy_from_slice(&g);
        let gamma = match history.newest() {
            Some((s, y)) => dot(s, y) / dot(y, y),
            // First step: a small move relative to the gradient.
            None => 1e-3 / dot(&g, &g).sqrt().max(1e-300),
        };
        history.apply(&mut d, &g, gamma, |_| {});
        d.iter_mut().for_each(|v| *v = -*v);
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            // Not a descent direction: restart from steepest descent.
            history.clear();
            for (dj, gj) in d.iter_mut().zip(&g) {
                *dj = -*gj * gamma.abs().max(1e-12);
            }
            slope = dot(&g, &d);
        }
        if slope.abs() < 1e-300 {
            converged = true;
            break;
        }
        // Armijo backtracking.
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..40 {
            for ((xn, xi), di) in x_new.iter_mut().zip(x.iter()).zip(&d) {
                *xn = xi + di * step;
            }
            let en = f(&x_new, &mut g_new)?;
            if en.is_finite() && en <= e + 1e-4 * step * slope {
                accepted = Some(en);
                break;
            }
            step *= 0.5;
        }
        iterations += 1;
        let Some(en) = accepted else {
            converged = true;
            energies.push(e);
            break;
        };
        let c = history.stage(&x_new, x, &g_new, &g);
        if c.sy > 1e-12 * c.yy.sqrt() * c.ss.sqrt() {
            history.commit();
        }
        x.copy_from_slice(&x_new);
        g.copy_from_slice(&g_new);
        let done = (e - en).abs() <= options.tolerance * e.abs().max(1e-300);
        e = en;
        energies.push(e);
        if done {
            converged = true;
            break;
        }
    }
    Ok(LbfgsResult {
        energies,
        iterations,
        converged,
    })
}
