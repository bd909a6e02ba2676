//! The native part of the `darts` Python package (`darts._darts`). The package's Python layer
//! (`python/darts/`) gives it libigl's names and argument shapes, scipy matrices and docstrings.
//!
//! Every call checks its arrays (shape, dtype, layout, index range) and raises `ValueError`
//! naming the argument; darts' own errors become `darts.errors` exceptions; long calls run
//! without the GIL and stop on Ctrl-C.

mod anim;
mod arap;
mod arrays;
mod errors;
mod fit;
mod mesh;
mod names;
mod signals;
mod template;

use pyo3::prelude::*;

#[pymodule]
fn _darts(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mesh::read_triangle_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::write_triangle_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::cotmatrix, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::massmatrix, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::rust_seconds, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit::read_target_lines, m)?)?;
    m.add_function(wrap_pyfunction!(fit::synthetic_case, m)?)?;
    m.add_function(wrap_pyfunction!(arap::arap, m)?)?;
    m.add_function(wrap_pyfunction!(names::categories, m)?)?;
    m.add_function(wrap_pyfunction!(names::materials, m)?)?;
    m.add_function(wrap_pyfunction!(names::energies, m)?)?;
    m.add_function(wrap_pyfunction!(names::mass_kinds, m)?)?;
    m.add_function(wrap_pyfunction!(names::accelerations, m)?)?;
    m.add_function(wrap_pyfunction!(names::solvers, m)?)?;
    m.add_function(wrap_pyfunction!(names::data_dir, m)?)?;
    m.add_class::<arap::PyArap>()?;
    m.add_class::<template::PyTemplate>()?;
    m.add_class::<template::PySurface>()?;
    m.add_class::<anim::PyDressed>()?;
    m.add("CORRECTION_ITERATIONS", darts::anim::CORRECTION_ITERATIONS)?;
    m.add("FIT_OPTIONS", fit::option_names())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
