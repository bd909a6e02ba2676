//! A small L-BFGS minimiser (two-loop recursion, Armijo backtracking) over vertex positions.

use super::FitError;
use crate::mesh::Vec3;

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
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// Minimises `f` from `x` (in place). `f(x, g)` returns the value and writes the gradient.
/// Each iteration costs one gradient evaluation plus backtracking steps and O(m V).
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
    let mut s_hist: Vec<Vec<Vec3>> = Vec::new();
    let mut y_hist: Vec<Vec<Vec3>> = Vec::new();
    let mut x_new = vec![Vec3::zeros(); n];
    let mut g_new = vec![Vec3::zeros(); n];
    let mut d = vec![Vec3::zeros(); n];
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        // Two-loop recursion: d = -H g.
        d.copy_from_slice(&g);
        let k = s_hist.len();
        let mut alpha = vec![0.0; k];
        for i in (0..k).rev() {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            alpha[i] = rho * dot(&s_hist[i], &d);
            for (dj, yj) in d.iter_mut().zip(&y_hist[i]) {
                *dj -= alpha[i] * yj;
            }
        }
        let gamma = if k > 0 {
            dot(&s_hist[k - 1], &y_hist[k - 1]) / dot(&y_hist[k - 1], &y_hist[k - 1])
        } else {
            // First step: a small move relative to the gradient.
            1e-3 / dot(&g, &g).sqrt().max(1e-300)
        };
        d.iter_mut().for_each(|v| *v *= gamma);
        for i in 0..k {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            let beta = rho * dot(&y_hist[i], &d);
            for (dj, sj) in d.iter_mut().zip(&s_hist[i]) {
                *dj += (alpha[i] - beta) * sj;
            }
        }
        d.iter_mut().for_each(|v| *v = -*v);
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            // Not a descent direction: restart from steepest descent.
            s_hist.clear();
            y_hist.clear();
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
        let s: Vec<Vec3> = x_new.iter().zip(x.iter()).map(|(a, b)| a - b).collect();
        let y: Vec<Vec3> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
        if dot(&s, &y) > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() {
            if s_hist.len() == m {
                s_hist.remove(0);
                y_hist.remove(0);
            }
            s_hist.push(s);
            y_hist.push(y);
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
