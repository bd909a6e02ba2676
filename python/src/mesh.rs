//! Meshes, files, and the cotangent Laplacian and mass matrices as scipy-ready CSC parts.

use std::path::PathBuf;

use darts::linalg::SparseMatrix;
use darts::mesh::{cotan_laplacian, mass_matrix, MassKind, TriMesh};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{points, points_to_numpy, triangles, triangles_to_numpy, MeshArrays};
use crate::errors::IntoPy;

/// A validated triangle mesh from `V` (n x 3 float) and `F` (m x 3 integer).
pub fn trimesh(py: Python<'_>, v: &Bound<'_, PyAny>, f: &Bound<'_, PyAny>) -> PyResult<TriMesh> {
    let positions = points("V", v)?;
    let tris = triangles("F", f, positions.len())?;
    py.detach(|| TriMesh::from_triangles(positions, &tris))
        .py_err(py)
}

/// The mesh's positions and triangles as numpy arrays.
pub fn mesh_to_numpy<'py>(py: Python<'py>, mesh: &TriMesh) -> MeshArrays<'py> {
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
pub fn read_triangle_mesh(py: Python<'_>, filename: PathBuf) -> PyResult<MeshArrays<'_>> {
    let mesh = py
        .detach(|| darts::io::read_trimesh(&filename))
        .py_err(py)?;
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

// The layout `usize_to_i64` relies on.
const _: () = assert!(std::mem::size_of::<usize>() == 8 && std::mem::align_of::<usize>() == 8);

/// A sparse matrix's row indices or column offsets as `i64` in the same allocation (no copy).
fn usize_to_i64(v: Vec<usize>) -> Vec<i64> {
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: `usize` and `i64` have the same size and alignment (asserted above); every value is
    // an index into or a length of the matrix's value vector or a dimension, all bounded by
    // `isize::MAX = i64::MAX` as every allocation is; the original vector is not dropped.
    unsafe { Vec::from_raw_parts(v.as_mut_ptr().cast::<i64>(), v.len(), v.capacity()) }
}

/// The matrix's own arrays handed to numpy (no copy).
fn csc_parts(py: Python<'_>, m: SparseMatrix) -> PyResult<CscParts<'_>> {
    let n = m.nrows();
    let (symbolic, values) = m.into_parts();
    let (_, _, col_ptr, col_nnz, row_idx) = symbolic.into_parts();
    if col_nnz.is_some() {
        return Err(PyValueError::new_err(
            "internal: a non-compact sparse matrix",
        ));
    }
    let indptr = usize_to_i64(col_ptr);
    let indices = usize_to_i64(row_idx);
    Ok((
        PyArray1::from_vec(py, values),
        PyArray1::from_vec(py, indices),
        PyArray1::from_vec(py, indptr),
        n,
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
    let kind: MassKind = crate::names::parse(kind)?;
    let mesh = trimesh(py, v, f)?;
    let m = py.detach(|| mass_matrix(&mesh, kind));
    csc_parts(py, m)
}

/// Seconds darts' Rust code alone takes for `op` on `(V, F)` as a Rust caller holding the arrays
/// would run it: "cotmatrix" (mesh build and Laplacian), "massmatrix" (mesh build and Voronoi
/// mass) or "arap" (mesh build and `Arap::new` with handles `b`, spokes and rims); the median of
/// `repeats` runs. What the benchmark compares the Python calls against.
#[pyfunction]
#[pyo3(signature = (op, v, f, repeats, b=None))]
pub fn rust_seconds(
    py: Python<'_>,
    op: &str,
    v: &Bound<'_, PyAny>,
    f: &Bound<'_, PyAny>,
    repeats: usize,
    b: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    let positions = points("V", v)?;
    let tris = triangles("F", f, positions.len())?;
    let handles = match (op, b) {
        ("arap", Some(b)) => crate::arrays::vertex_ids("b", b, positions.len())?,
        ("arap", None) => return Err(PyValueError::new_err("op \"arap\" needs b")),
        ("cotmatrix" | "massmatrix", _) => Vec::new(),
        (other, _) => return Err(PyValueError::new_err(format!("unknown op {other:?}"))),
    };
    // One run: the mesh built from a fresh copy of the positions (the copy not timed), then `op`.
    let run = || -> darts::Result<f64> {
        let copy = positions.clone();
        let start = std::time::Instant::now();
        let mesh = TriMesh::from_triangles(copy, &tris)?;
        match op {
            "arap" => {
                let energy = darts::arap::ArapEnergy::SpokesAndRims;
                std::hint::black_box(darts::arap::Arap::with_handles(&mesh, energy, &handles)?);
            }
            "massmatrix" => {
                std::hint::black_box(mass_matrix(&mesh, MassKind::Voronoi));
            }
            _ => {
                std::hint::black_box(cotan_laplacian(&mesh));
            }
        }
        Ok(start.elapsed().as_secs_f64())
    };
    let mut times = py
        .detach(|| {
            (0..repeats.max(1))
                .map(|_| run())
                .collect::<darts::Result<Vec<f64>>>()
        })
        .py_err(py)?;
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}
