//! `darts.fit`: a template fitted to target lines over a body prior, with the options of
//! `darts fit` by the same names.

use std::path::{Path, PathBuf};

use darts::fit::files::{check_prior_frame, MAX_PRIOR_GAP, MAX_SCAN_GAP};
use darts::fit::{fit as fit_template, FitInputs, FitOptions, FitSettings, SilhouetteTerm};
use darts::lines::FeatureLine;
use darts::mesh::geometry::bounding_box;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::arrays::points;
use crate::errors::IntoPy;
use crate::names::parse;
use crate::signals::Signals;
use crate::template::{PySurface, PyTemplate};

/// The options `fit` accepts besides those of `darts fit` ([`FitSettings::NAMES`]).
const MORE_OPTIONS: [&str; 8] = [
    "energy",
    "stretch",
    "scan_radius",
    "scan_normal_cosine",
    "window",
    "penetration_tolerance",
    "guarantee_rounds",
    "requery",
];

/// The option names `fit` accepts: those of `darts fit`, with underscores, then a few more.
pub fn option_names() -> Vec<&'static str> {
    FitSettings::NAMES.into_iter().chain(MORE_OPTIONS).collect()
}

/// [`FitOptions`] from keyword options (CLI names, built as the command line builds them:
/// [`FitSettings::apply`]; unknown names are a `TypeError`).
pub fn fit_options(options: Option<&Bound<'_, PyDict>>) -> PyResult<FitOptions> {
    let mut s = FitSettings::default();
    let mut o = FitOptions::default();
    for (key, value) in options.into_iter().flat_map(|d| d.iter()) {
        let key: String = key.extract()?;
        match key.as_str() {
            "iters" => s.iters = value.extract()?,
            "tol" => s.tol = value.extract()?,
            "solver" => s.solver = parse(&value.extract::<String>()?)?,
            "anderson" => s.anderson = value.extract()?,
            "handle_weight" => s.handle_weight = value.extract()?,
            "fit_weight" => s.fit_weight = value.extract()?,
            "scan_weight" => s.scan_weight = value.extract()?,
            "rigid" => s.rigid = value.extract()?,
            "penetration_weight" => s.penetration_weight = value.extract()?,
            "clearance" => s.clearance = value.extract()?,
            "fit_radius" => s.fit_radius = value.extract()?,
            "silhouette_weight" => s.silhouette_weight = value.extract()?,
            "energy" => o.energy = parse(&value.extract::<String>()?)?,
            "stretch" => o.stretch = value.extract()?,
            "scan_radius" => o.scan_radius = value.extract()?,
            "scan_normal_cosine" => o.scan_normal_cosine = value.extract()?,
            "window" => o.window = value.extract()?,
            "penetration_tolerance" => o.penetration_tolerance = value.extract()?,
            "guarantee_rounds" => o.guarantee_rounds = value.extract()?,
            "requery" => o.requery = value.extract()?,
            other => {
                return Err(PyTypeError::new_err(format!(
                    "fit() got an unknown option {other:?}; the options are {}",
                    option_names().join(", ")
                )))
            }
        }
    }
    Ok(s.apply(o))
}

/// Target lines from a dict `{name: (k, 3) array}` or a list of `(name, points)` pairs.
fn target_lines(targets: &Bound<'_, PyAny>) -> PyResult<Vec<FeatureLine>> {
    let pairs: Vec<(String, Bound<'_, PyAny>)> = if let Ok(d) = targets.cast::<PyDict>() {
        d.iter()
            .map(|(k, v)| Ok((k.extract::<String>()?, v)))
            .collect::<PyResult<_>>()?
    } else if targets.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(
            "targets must be a dict {line name: (k, 3) array}; read a lines file with darts.read_target_lines",
        ));
    } else {
        targets.extract()?
    };
    pairs
        .into_iter()
        .map(|(name, p)| {
            Ok(FeatureLine {
                points: points(&format!("targets[{name:?}]"), &p)?,
                name,
                closed: true,
                vertices: None,
            })
        })
        .collect()
}

/// Fits `template` to `targets`; returns the fitted template and the report as JSON.
#[pyfunction]
#[pyo3(signature = (template, targets, prior=None, scan=None, mask=None, camera=None, options=None))]
#[allow(clippy::too_many_arguments)] // the inputs of a fit, each distinct
pub fn fit(
    py: Python<'_>,
    template: &PyTemplate,
    targets: &Bound<'_, PyAny>,
    prior: Option<&PySurface>,
    scan: Option<&PySurface>,
    mask: Option<PathBuf>,
    camera: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<(PyTemplate, String)> {
    let options = fit_options(options)?;
    let targets = target_lines(targets)?;
    let signals = Signals::new();
    let interrupt = signals.interrupt();
    let result = py.detach(|| -> darts::Result<_> {
        let silhouette = SilhouetteTerm::from_files(
            mask.as_deref(),
            camera.as_deref(),
            options.silhouette_weight,
        )?;
        // As `darts fit`: prior and scan in the template's units and frame (the fit itself
        // refuses target points far beyond the template).
        let mesh = &template.template.mesh;
        for (name, surface, gap) in [
            ("prior", prior, MAX_PRIOR_GAP),
            ("scan", scan, MAX_SCAN_GAP),
        ] {
            if let Some(s) = surface {
                check_prior_frame(Path::new(name), &s.query, &bounding_box(&s.mesh), mesh, gap)?;
            }
        }
        let fitted = fit_template(
            &template.template,
            FitInputs {
                targets: &targets,
                prior: prior.map(|p| &p.query),
                scan: scan.map(|s| &s.query),
                silhouette,
                progress: None,
                interrupt: Some(&interrupt),
                initial: None,
            },
            &options,
        )?;
        // The report as `report.json`, with the console summary of `darts fit` as "console_summary".
        let mut report = serde_json::to_value(&fitted.report)
            .map_err(|e| darts::fit::FitError::Diverged(format!("the report: {e}")))?;
        if let Some(map) = report.as_object_mut() {
            map.insert("console_summary".into(), fitted.report.summary().into());
        }
        let report = report.to_string();
        Ok((fitted.template, report))
    });
    let (template, report) = signals.finish(result.py_err(py))?;
    Ok((PyTemplate { template }, report))
}

/// Reads a target-lines JSON file as `{name: (k, 3) array}`.
#[pyfunction]
pub fn read_target_lines(py: Python<'_>, filename: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let lines = py
        .detach(|| darts::fit::files::read_target_lines(&filename))
        .py_err(py)?;
    let d = PyDict::new(py);
    for l in lines {
        d.set_item(l.name, crate::arrays::points_to_numpy(py, l.points))?;
    }
    Ok(d)
}

/// A synthetic ground truth of `template` over `prior` and its target lines
/// ([`darts::fit::synthetic_case`]); returns `(ground truth, {name: (k, 3) array})`.
#[pyfunction]
#[pyo3(signature = (template, prior, seed, clearance, rbf))]
pub fn synthetic_case<'py>(
    py: Python<'py>,
    template: &PyTemplate,
    prior: &PySurface,
    seed: u64,
    clearance: f64,
    rbf: bool,
) -> PyResult<(PyTemplate, Bound<'py, PyDict>)> {
    let (gt, targets) = py
        .detach(|| {
            darts::fit::synthetic_case(&template.template, &prior.query, clearance, rbf, seed)
        })
        .py_err(py)?;
    let d = PyDict::new(py);
    for l in targets {
        d.set_item(l.name, crate::arrays::points_to_numpy(py, l.points))?;
    }
    Ok((PyTemplate { template: gt }, d))
}
