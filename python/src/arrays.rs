//! numpy arrays in and out: every argument checked for its shape, dtype and layout (a clear
//! `ValueError` naming the argument otherwise), results handed to numpy without a copy.

use darts::math::Vec3;
use darts::mesh::VertexId;
use numpy::ndarray::Array2;
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The array behind `obj`, C-contiguous, or a `ValueError` naming `name`.
fn array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyUntypedArray>> {
    let a = obj.cast::<PyUntypedArray>().map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a numpy array, got {}",
            obj.get_type()
                .name()
                .map_or_else(|_| "an object".to_string(), |n| n.to_string())
        ))
    })?;
    if !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "{name} is not C-contiguous (a slice or a transpose?): pass numpy.ascontiguousarray({name})"
        )));
    }
    Ok(a.clone())
}

/// `(rows, cols)` of a 2-D array, or a `ValueError` unless it is 2-D with `cols` columns.
fn shape2(name: &str, a: &Bound<'_, PyUntypedArray>, cols: usize) -> PyResult<usize> {
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != cols {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (n, {cols}), got {shape:?}"
        )));
    }
    Ok(shape[0])
}

/// The dtype kind of `a` (`b'f'`, `b'i'`, `b'u'`, ...).
fn kind(a: &Bound<'_, PyUntypedArray>) -> u8 {
    a.dtype().kind()
}

/// `a` converted to `dtype`, or `a` itself when it has that dtype already (no copy).
fn as_dtype<'py>(a: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = pyo3::types::PyDict::new(a.py());
    kwargs.set_item("copy", false)?;
    a.call_method("astype", (dtype,), Some(&kwargs))
}

/// `a` as float64 (float32 and float16 are widened; integers and others refused).
fn as_f64<'py>(name: &str, a: &Bound<'py, PyUntypedArray>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    if kind(a) != b'f' {
        return Err(PyValueError::new_err(format!(
            "{name} must hold floats, got dtype {}",
            a.dtype()
        )));
    }
    let flat = a.call_method1("reshape", (-1,))?;
    let flat = as_dtype(&flat, "float64")?;
    Ok(flat.cast_into::<PyArray1<f64>>()?)
}

/// `a` as int64 (any integer dtype; others refused).
fn as_i64<'py>(name: &str, a: &Bound<'py, PyUntypedArray>) -> PyResult<Bound<'py, PyArray1<i64>>> {
    if !matches!(kind(a), b'i' | b'u') {
        return Err(PyValueError::new_err(format!(
            "{name} must hold integers, got dtype {}",
            a.dtype()
        )));
    }
    let flat = a.call_method1("reshape", (-1,))?;
    // Unsigned 64-bit values past i64::MAX would wrap: they are out of range anyway, so check.
    if a.dtype().kind() == b'u' && a.dtype().itemsize() == 8 {
        let max: u64 = flat
            .call_method0("max")
            .and_then(|m| m.extract())
            .unwrap_or(0);
        if max > i64::MAX as u64 {
            return Err(PyValueError::new_err(format!(
                "{name} holds index {max}, beyond any mesh"
            )));
        }
    }
    let flat = as_dtype(&flat, "int64")?;
    Ok(flat.cast_into::<PyArray1<i64>>()?)
}

/// An `(n, 3)` float array as points (copied: the library owns its positions).
///
/// # Errors
/// `ValueError` for another shape, a non-float dtype, a non-contiguous array or a non-finite
/// coordinate (naming its row and column).
pub fn points(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec3>> {
    let a = array(name, obj)?;
    let n = shape2(name, &a, 3)?;
    let flat = as_f64(name, &a)?;
    let ro = flat.readonly();
    let s = ro.as_slice()?;
    let mut out = Vec::with_capacity(n);
    for (i, c) in s.chunks_exact(3).enumerate() {
        if let Some(k) = c.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{name}[{i}, {k}] is {}: coordinates must be finite",
                c[k]
            )));
        }
        out.push(Vec3::new(c[0], c[1], c[2]));
    }
    Ok(out)
}

/// An `(m, 3)` integer array of triangles over `n_vertices` vertices.
///
/// # Errors
/// `ValueError` for another shape, a non-integer dtype, a non-contiguous array or an index out of
/// `0..n_vertices` (naming its row and column).
pub fn triangles(name: &str, obj: &Bound<'_, PyAny>, n_vertices: usize) -> PyResult<Vec<[u32; 3]>> {
    let a = array(name, obj)?;
    shape2(name, &a, 3)?;
    let flat = as_i64(name, &a)?;
    let ro = flat.readonly();
    let s = ro.as_slice()?;
    // One branch-free pass finds whether any index is out of range (it vectorises); only then
    // is the first bad one looked for, to name it.
    let bad = s.iter().fold(false, |bad, &v| {
        bad | (v < 0) | (v as u64 >= n_vertices as u64)
    });
    if bad {
        for (i, &v) in s.iter().enumerate() {
            index(name, || format!("[{}, {}]", i / 3, i % 3), v, n_vertices)?;
        }
    }
    Ok(s.chunks_exact(3)
        .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
        .collect())
}

/// A checked vertex index; `at` names its position (formatted only for the error).
fn index(name: &str, at: impl Fn() -> String, value: i64, n_vertices: usize) -> PyResult<u32> {
    if value < 0 || value as u64 >= n_vertices as u64 {
        return Err(PyValueError::new_err(format!(
            "{name}{} = {value} is out of range for {n_vertices} vertices",
            at()
        )));
    }
    Ok(value as u32)
}

/// A 1-D (or `(k, 1)`) integer array of vertex ids below `n_vertices`.
///
/// # Errors
/// `ValueError` for another shape, a non-integer dtype, a non-contiguous array or an id out of
/// range.
pub fn vertex_ids(
    name: &str,
    obj: &Bound<'_, PyAny>,
    n_vertices: usize,
) -> PyResult<Vec<VertexId>> {
    let a = array(name, obj)?;
    let shape = a.shape();
    let ok = shape.len() == 1 || (shape.len() == 2 && shape[1] == 1);
    if !ok {
        return Err(PyValueError::new_err(format!(
            "{name} must be a 1-D array of vertex ids, got shape {shape:?}"
        )));
    }
    let flat = as_i64(name, &a)?;
    let ro = flat.readonly();
    ro.as_slice()?
        .iter()
        .enumerate()
        .map(|(i, &v)| index(name, || format!("[{i}]"), v, n_vertices).map(VertexId))
        .collect()
}

/// A 1-D float array of `n` finite values.
///
/// # Errors
/// `ValueError` for another length, a non-float dtype, a non-contiguous array or a non-finite
/// value.
pub fn values(name: &str, obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let a = array(name, obj)?;
    if a.shape() != [n] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape ({n},), got {:?}",
            a.shape()
        )));
    }
    let flat = as_f64(name, &a)?;
    let v = flat.readonly().as_slice()?.to_vec();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}[{i}] is {}: values must be finite",
            v[i]
        )));
    }
    Ok(v)
}

// The layout `points_to_numpy` relies on: a `Vec3` is three packed `f64`s.
const _: () = assert!(std::mem::size_of::<Vec3>() == 24 && std::mem::align_of::<Vec3>() == 8);

/// Points as an `(n, 3)` float64 array that takes over the vector's memory (no copy).
pub fn points_to_numpy(py: Python<'_>, points: Vec<Vec3>) -> Bound<'_, PyArray2<f64>> {
    let n = points.len();
    let mut points = std::mem::ManuallyDrop::new(points);
    let (ptr, len, cap) = (points.as_mut_ptr(), points.len(), points.capacity());
    // SAFETY: `Vec3` is `#[repr(C)]` storage of three `f64` with the alignment of `f64` (asserted
    // above), so the allocation of `cap` points is exactly that of `3 cap` floats (same size, same
    // alignment), holding `3 len` initialised floats; the original vector is not dropped.
    let flat = unsafe { Vec::from_raw_parts(ptr.cast::<f64>(), 3 * len, 3 * cap) };
    let array = Array2::from_shape_vec((n, 3), flat).expect("3 n floats make n rows of 3");
    PyArray2::from_owned_array(py, array)
}

/// A mesh as numpy arrays: `(V (n, 3) float64, F (m, 3) int64)`.
pub type MeshArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// Triangles as an `(m, 3)` int64 array.
pub fn triangles_to_numpy<'py>(
    py: Python<'py>,
    triangles: &[[u32; 3]],
) -> Bound<'py, PyArray2<i64>> {
    let flat: Vec<i64> = triangles.iter().flatten().map(|&v| i64::from(v)).collect();
    let array =
        Array2::from_shape_vec((triangles.len(), 3), flat).expect("3 m indices make m rows of 3");
    PyArray2::from_owned_array(py, array)
}

/// Vertex ids as a 1-D int64 array.
pub fn ids_to_numpy<'py>(py: Python<'py>, ids: &[VertexId]) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, ids.iter().map(|v| i64::from(v.0)).collect())
}
