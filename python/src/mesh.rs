//! Meshes, files, and the cotangent Laplacian and mass matrices as scipy-ready CSC parts.

use std::path::PathBuf;

use darts::linalg::SparseMatrix;
use darts::mesh::{cotan_laplacian, mass_matrix, MassKind, TriMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{points, points_to_numpy, triangles, triangles_to_numpy};
use crate::errors::IntoPy;

/// A validated triangle mesh from `V` (n x 3 float) and `F` (m x 3 integer).
pub fn trimesh(py: Python<'_>, v: &Bound<'_, PyAny>, f: &Bound<'_, PyAny>) -> PyResult<TriMesh> {
    let positions = points("V", v)?;
    let tris = triangles("F", f, positions.len())?;
    py.detach(|| TriMesh::from_triangles(positions, &tris)).py_err(py)
}

/// The mesh's positions and triangles as numpy arrays.
pub fn mesh_to_numpy<'py>(
    py: Python<'py>,
    mesh: &TriMesh,
) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>) {
    let tris: Vec<[u32; 3]> = mesh
        .connectivity
        .triangles()
        .iter()
        .map(|t| t.map(|v| v.0))
        .collect();
    (
        points_to_numpy(py, mesh.positions.as_slice().to_vec()),
        triangles_to_numpy(py, &tris),
    )
}

/// Reads an OBJ, OFF or PLY file as `(V, F)`.
#[pyfunction]
pub fn read_triangle_mesh(
    py: Python<'_>,
    filename: PathBuf,
) -> PyResult<(Bound<'_, PyArray2<f64>>, Bound<'_, PyArray2<i64>>)> {
    let mesh = py.detach(|| darts::io::read_trimesh(&filename)).py_err(py)?;
    Ok(mesh_to_numpy(py, &mesh))
}

/// Writes `(V, F)` to an OBJ, OFF or PLY file (by extension), all or nothing.
#[pyfunction]
#[pyo3(signature = (filename, v, f))]
pub fn write_triangle_mesh(
    py: Python<'_>,
    filename: PathBuf,
    v: &Bound<'_, PyAny>,
    f: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let mesh = trimesh(py, v, f)?;
    py.detach(|| darts::io::write_trimesh(&filename, &mesh))
        .py_err(py)
}

/// CSC parts `(data, indices, indptr, n)` of a square sparse matrix.
type CscParts<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    usize,
);

fn csc_parts(py: Python<'_>, m: SparseMatrix) -> PyResult<CscParts<'_>> {
    let (pattern, values) = m.parts();
    if pattern.col_nnz().is_some() {
        return Err(PyValueError::new_err("internal: a non-compact sparse matrix"));
    }
    let indptr: Vec<i64> = pattern.col_ptr().iter().map(|&p| p as i64).collect();
    let indices: Vec<i64> = pattern.row_idx().iter().map(|&r| r as i64).collect();
    Ok((
        PyArray1::from_vec(py, values.to_vec()),
        PyArray1::from_vec(py, indices),
        PyArray1::from_vec(py, indptr),
        m.nrows(),
    ))
}

/// libigl's `cotmatrix`: the cotangent Laplacian, as CSC parts.
#[pyfunction]
#[pyo3(signature = (v, f))]
pub fn cotmatrix<'py>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
) -> PyResult<CscParts<'py>> {
    let mesh = trimesh(py, v, f)?;
    let l = py.detach(|| cotan_laplacian(&mesh));
    csc_parts(py, l)
}

/// libigl's `massmatrix`: `kind` "voronoi" or "barycentric", as CSC parts.
#[pyfunction]
#[pyo3(signature = (v, f, kind))]
pub fn massmatrix<'py>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
    kind: &str,
) -> PyResult<CscParts<'py>> {
    let kind = match kind {
        "voronoi" => MassKind::Voronoi,
        "barycentric" => MassKind::Barycentric,
        other => {
            return Err(PyValueError::new_err(format!(
                "mass matrix type {other:?}: darts has \"voronoi\" (the default) and \"barycentric\""
            )))
        }
    };
    let mesh = trimesh(py, v, f)?;
    let m = py.detach(|| mass_matrix(&mesh, kind));
    csc_parts(py, m)
}

/// Seconds darts' Rust code alone takes for `op` ("cotmatrix": mesh build and Laplacian;
/// "massmatrix": mesh build and Voronoi mass) on `(V, F)`, the median of `repeats` runs, after the
/// arrays are converted: what the benchmark compares the Python call against.
#[pyfunction]
#[pyo3(signature = (op, v, f, repeats))]
pub fn rust_seconds(
    py: Python<'_>,
    op: &str,
    v: &Bound<'_, PyAny>,
    f: &Bound<'_, PyAny>,
    repeats: usize,
) -> PyResult<f64> {
    let positions = points("V", v)?;
    let tris = triangles("F", f, positions.len())?;
    let mass = match op {
        "cotmatrix" => false,
        "massmatrix" => true,
        other => return Err(PyValueError::new_err(format!("unknown op {other:?}"))),
    };
    let mut times = py.detach(|| -> darts::Result<Vec<f64>> {
        (0..repeats.max(1))
            .map(|_| {
                let copy = positions.clone();
                let start = std::time::Instant::now();
                let mesh = TriMesh::from_triangles(copy, &tris)?;
                let m = if mass {
                    mass_matrix(&mesh, MassKind::Voronoi)
                } else {
                    cotan_laplacian(&mesh)
                };
                std::hint::black_box(m);
                Ok(start.elapsed().as_secs_f64())
            })
            .collect()
    })
    .py_err(py)?;
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}
