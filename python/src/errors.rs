//! darts' errors as Python exceptions of the `darts.errors` hierarchy (`DartsError` and one
//! subclass per module), with the message the command-line tool prints.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// The `darts.errors` class for `e`.
fn class_name(e: &darts::Error) -> &'static str {
    use darts::Error as E;
    match e {
        E::Mesh(_) => "MeshError",
        E::Arap(_) => "ArapError",
        E::Query(_) => "QueryError",
        E::Camera(_) => "CameraError",
        E::Lines(_) => "LinesError",
        E::Anim(_) => "AnimError",
        E::Template(darts::template::TemplateError::File(_)) => "FileError",
        E::Template(_) => "TemplateError",
        E::Fit(darts::fit::FitError::File(_)) => "FileError",
        E::Fit(_) => "FitError",
        E::File(_) => "FileError",
        E::Sim(_) => "SimError",
        _ => "DartsError",
    }
}

/// `e` as a Python exception of its `darts.errors` class.
pub fn to_py(py: Python<'_>, e: impl Into<darts::Error>) -> PyErr {
    let e = e.into();
    let message = e.to_string();
    let class = py
        .import("darts.errors")
        .and_then(|m| m.getattr(class_name(&e)))
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
    match class {
        Ok(class) => PyErr::from_type(class, message),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// Maps a darts result's error with [`to_py`].
pub trait IntoPy<T> {
    /// The result with its error as a Python exception.
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T, E: Into<darts::Error>> IntoPy<T> for Result<T, E> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
