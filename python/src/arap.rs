//! The prefactored ARAP solver as a Python class: set up once (factorization without the GIL),
//! solve many times, each solve interruptible with Ctrl-C.

use darts::arap::{
    deform_from, Acceleration, AccelerationKind, AdjointOptions, Arap, ArapOptions, SolveOptions,
    SolveReport,
};
use darts::math::Vec3;
use darts::mesh::VertexId;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{ids_to_numpy, points, points_to_numpy, values, vertex_ids};
use crate::errors::IntoPy;
use crate::mesh::trimesh;
use crate::names::parse;
use crate::signals::Signals;

/// An acceleration by name ("none", "anderson", "lbfgs") with its history length (the kind's
/// default when `None`).
fn acceleration(name: &str, history: Option<usize>) -> PyResult<Acceleration> {
    let kind: AccelerationKind = parse(name)?;
    let a = kind.with_history(history.unwrap_or(kind.default_history()));
    a.check().map_err(PyValueError::new_err)?;
    Ok(a)
}

/// The options of a solve as the Python layer passes them: `(max_iter, tol, acceleration name,
/// history)`, the history `None` for the acceleration's default.
#[derive(FromPyObject)]
pub struct SolveArgs(usize, f64, String, Option<usize>);

impl SolveArgs {
    /// The options, checked.
    fn options(&self) -> PyResult<SolveOptions> {
        let SolveArgs(max_iterations, tol, ref name, history) = *self;
        if !(tol.is_finite() && tol >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "tol {tol} must be finite and >= 0"
            )));
        }
        Ok(SolveOptions {
            max_iterations,
            tolerance: tol,
            acceleration: acceleration(name, history)?,
        })
    }
}

/// The checked inputs of a solve: one target per handle (`n_handles`), the start (`rest` when
/// `initial_guess` is None), the options.
fn solve_inputs(
    bc: &Bound<'_, PyAny>,
    n_handles: usize,
    initial_guess: Option<&Bound<'_, PyAny>>,
    rest: &[Vec3],
    args: &SolveArgs,
) -> PyResult<(Vec<Vec3>, Vec<Vec3>, SolveOptions)> {
    let targets = points("bc", bc)?;
    if targets.len() != n_handles {
        return Err(PyValueError::new_err(format!(
            "bc has {} rows for {n_handles} handles",
            targets.len()
        )));
    }
    let start = match initial_guess {
        Some(u) => {
            let x = points("initial_guess", u)?;
            if x.len() != rest.len() {
                return Err(PyValueError::new_err(format!(
                    "initial_guess has {} rows for {} vertices",
                    x.len(),
                    rest.len()
                )));
            }
            x
        }
        None => rest.to_vec(),
    };
    Ok((targets, start, args.options()?))
}

/// ARAP in one call ([`deform_from`]): sets up with handles `b`, solves from `initial_guess`
/// (the rest positions when None) with handle `k` at `bc[k]`; returns `(U, report)`.
#[pyfunction]
#[pyo3(signature = (v, f, b, bc, energy_name, initial_guess, solve))]
#[allow(clippy::too_many_arguments)] // libigl's arap arguments, each distinct
pub fn arap<'py>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    bc: &Bound<'py, PyAny>,
    energy_name: &str,
    initial_guess: Option<&Bound<'py, PyAny>>,
    solve: SolveArgs,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
    let energy = parse(energy_name)?;
    let mesh = trimesh(py, v, f)?;
    let handles = vertex_ids("b", b, mesh.n_vertices())?;
    let rest = mesh.positions.as_slice();
    let (targets, start, solve) = solve_inputs(bc, handles.len(), initial_guess, rest, &solve)?;
    let options = ArapOptions { energy, solve };
    let signals = Signals::new();
    let interrupt = signals.interrupt();
    let result =
        py.detach(|| deform_from(&mesh, &handles, &targets, start, &options, Some(interrupt)));
    let d = signals.finish(result.py_err(py))?;
    Ok((
        points_to_numpy(py, d.positions),
        report_dict(py, &d.report)?,
    ))
}

/// A solve's report as a dict: iterations, converged, energies (one per iteration, the start
/// first), rejections, and seconds per phase.
pub fn report_dict<'py>(py: Python<'py>, r: &SolveReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iterations", r.iterations)?;
    d.set_item("converged", r.converged)?;
    d.set_item("energies", PyArray1::from_slice(py, &r.energies))?;
    d.set_item("rejections", r.rejections)?;
    let t = PyDict::new(py);
    t.set_item("local", r.times.local.as_secs_f64())?;
    t.set_item("global", r.times.global.as_secs_f64())?;
    t.set_item("solve", r.times.solve.as_secs_f64())?;
    t.set_item("acceleration", r.times.acceleration.as_secs_f64())?;
    d.set_item("seconds", t)?;
    Ok(d)
}

/// A prefactored ARAP problem (`darts.ARAP` wraps it with libigl's argument names).
#[pyclass(module = "darts._darts", name = "Arap")]
pub struct PyArap {
    arap: Arap,
    rest: Vec<Vec3>,
    soft: usize,
}

#[pymethods]
impl PyArap {
    /// Sets up (and factors) the problem: `b` the handle vertices, `soft` optional soft-target
    /// vertices with `soft_weights`.
    #[new]
    #[pyo3(signature = (v, f, b, energy_name, soft=None, soft_weights=None))]
    fn new(
        py: Python<'_>,
        v: &Bound<'_, PyAny>,
        f: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        energy_name: &str,
        soft: Option<&Bound<'_, PyAny>>,
        soft_weights: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let kind = parse(energy_name)?;
        let mesh = trimesh(py, v, f)?;
        let n = mesh.n_vertices();
        let handles = vertex_ids("b", b, n)?;
        let soft_ids = soft
            .map(|s| vertex_ids("soft", s, n))
            .transpose()?
            .unwrap_or_default();
        let weights = match soft_weights {
            Some(w) => values("soft_weights", w, soft_ids.len())?,
            None => vec![1.0; soft_ids.len()],
        };
        let pairs: Vec<(VertexId, f64)> = soft_ids.iter().copied().zip(weights).collect();
        let arap = py
            .detach(|| Arap::new(&mesh, kind, &handles, &pairs))
            .py_err(py)?;
        Ok(Self {
            arap,
            rest: mesh.positions.as_slice().to_vec(),
            soft: pairs.len(),
        })
    }

    /// Deforms from `initial_guess` (the rest positions when None) with handle `k` at `bc[k]`;
    /// returns `(U, report)`.
    #[pyo3(signature = (bc, initial_guess, solve))]
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        bc: &Bound<'py, PyAny>,
        initial_guess: Option<&Bound<'py, PyAny>>,
        solve: SolveArgs,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
        let n_handles = self.arap.handles().len();
        let (targets, mut x, options) =
            solve_inputs(bc, n_handles, initial_guess, &self.rest, &solve)?;
        let signals = Signals::new();
        self.arap.set_interrupt(Some(signals.interrupt()));
        let arap = &mut self.arap;
        let result = py.detach(|| arap.solve(&targets, &mut x, &options));
        self.arap.set_interrupt(None);
        let report = signals.finish(result.py_err(py))?;
        Ok((points_to_numpy(py, x), report_dict(py, &report)?))
    }

    /// The gradient of a loss with respect to this problem's inputs at the solution `x` of a solve
    /// with handle targets `bc` (and the current soft targets and weights), given `d_x = dL/dx`:
    /// `{"bc": (k, 3), "soft_targets": (s, 3), "soft_weights": (s,), "iterations", "residual",
    /// "stationarity"}` (`Arap::adjoint`).
    #[pyo3(signature = (x, bc, d_x, tolerance, max_iterations))]
    fn adjoint<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        bc: &Bound<'py, PyAny>,
        d_x: &Bound<'py, PyAny>,
        tolerance: f64,
        max_iterations: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = points("x", x)?;
        let bc = points("bc", bc)?;
        let d_x = points("d_x", d_x)?;
        let options = AdjointOptions {
            tolerance,
            max_iterations,
        };
        let arap = &mut self.arap;
        let g = py
            .detach(|| arap.adjoint(&x, &bc, &d_x, &options))
            .py_err(py)?;
        let d = PyDict::new(py);
        d.set_item("bc", points_to_numpy(py, g.handle_targets))?;
        d.set_item("soft_targets", points_to_numpy(py, g.soft_targets))?;
        d.set_item("soft_weights", PyArray1::from_vec(py, g.soft_weights))?;
        d.set_item("iterations", g.iterations)?;
        d.set_item("residual", g.residual)?;
        d.set_item("stationarity", g.stationarity)?;
        Ok(d)
    }

    /// Moves the soft targets (one row per soft vertex); nothing is refactored.
    fn set_soft_targets(&mut self, py: Python<'_>, targets: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = points("targets", targets)?;
        self.arap.set_soft_targets(&t).py_err(py)
    }

    /// Changes the soft weights (a numeric refactorization).
    fn set_soft_weights(&mut self, py: Python<'_>, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let w = values("weights", weights, self.soft)?;
        let arap = &mut self.arap;
        py.detach(|| arap.set_soft_weights(&w)).py_err(py)
    }

    /// Lets cells scale within `[lo, hi]` (as-similar-as-possible); None restores ARAP.
    #[pyo3(signature = (range))]
    fn set_scale_range(&mut self, py: Python<'_>, range: Option<(f64, f64)>) -> PyResult<()> {
        self.arap.set_scale_range(range).py_err(py)
    }

    /// The handle vertices.
    #[getter]
    fn handles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ids_to_numpy(py, self.arap.handles())
    }

    /// Vertex count.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.arap.n_vertices()
    }

    /// Seconds the set-up (analysis, assembly, factorization) took.
    #[getter]
    fn setup_seconds(&self) -> f64 {
        self.arap.setup_time().as_secs_f64()
    }
}
