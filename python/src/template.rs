//! Garment templates and query surfaces (a body prior, a scan) as Python classes.

use std::path::PathBuf;
use std::str::FromStr;

use darts::query::SurfaceQuery;
use darts::template::{Category, Template};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{ids_to_numpy, points_to_numpy, MeshArrays};
use crate::errors::IntoPy;
use crate::mesh::{mesh_to_numpy, trimesh};

/// A garment template: its mesh, its named feature lines, seams and body map.
#[pyclass(module = "darts._darts", name = "Template", frozen)]
pub struct PyTemplate {
    pub template: Template,
}

#[pymethods]
impl PyTemplate {
    /// Loads the template of `category` from the library folder `library`.
    #[staticmethod]
    fn load(py: Python<'_>, library: PathBuf, category: &str) -> PyResult<Self> {
        let c = Category::from_str(category).py_err(py)?;
        let template = py.detach(|| Template::load(&library, c)).py_err(py)?;
        Ok(Self { template })
    }

    /// Writes `<category>.obj` and `<category>.json` into `folder` (created when missing), both or neither.
    fn save(&self, py: Python<'_>, folder: PathBuf) -> PyResult<()> {
        py.detach(|| self.template.save(&folder).map_err(darts::Error::from))
            .py_err(py)
    }

    /// The category's name (e.g. "skirt").
    #[getter]
    fn category(&self) -> &'static str {
        self.template.category.name()
    }

    /// `(V, F)` of the triangulated mesh.
    #[getter]
    fn mesh<'py>(&self, py: Python<'py>) -> MeshArrays<'py> {
        mesh_to_numpy(py, &self.template.mesh)
    }

    /// The feature lines: a list of dicts with `name`, `points` (k x 3), `vertices` (k,) and
    /// `closed`.
    #[getter]
    fn lines<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for l in &self.template.lines {
            let d = PyDict::new(py);
            d.set_item("name", &l.name)?;
            d.set_item("points", points_to_numpy(py, l.points.clone()))?;
            d.set_item(
                "vertices",
                l.vertices.as_deref().map(|v| ids_to_numpy(py, v)),
            )?;
            d.set_item("closed", l.closed)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The seams: a list of dicts with `name`, `vertices` and `closed`.
    #[getter]
    fn seams<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for s in &self.template.seams {
            let d = PyDict::new(py);
            d.set_item("name", &s.name)?;
            d.set_item("vertices", ids_to_numpy(py, &s.vertices))?;
            d.set_item("closed", s.closed)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// For each template vertex, the body triangle it was made from and barycentric weights:
    /// `(faces (n,), bary (n, 3))`.
    #[getter]
    fn body_map<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<f64>>) {
        let m = &self.template.body_map;
        let faces = PyArray1::from_vec(py, m.iter().map(|p| i64::from(p.face.0)).collect());
        let bary = m
            .iter()
            .map(|p| darts::math::Vec3::from(p.bary))
            .collect::<Vec<_>>();
        (faces, points_to_numpy(py, bary))
    }

    /// The outward offset from the skin used when building (body units).
    #[getter]
    fn offset(&self) -> f64 {
        self.template.offset
    }

    fn __repr__(&self) -> String {
        format!(
            "Template({:?}, {} vertices, {} faces, lines {:?})",
            self.template.category.name(),
            self.template.mesh.n_vertices(),
            self.template.mesh.n_faces(),
            self.template.line_names()
        )
    }
}

/// A closed body (prior) or a scan, prepared for closest-point and signed-distance queries.
#[pyclass(module = "darts._darts", name = "Surface", frozen)]
pub struct PySurface {
    pub query: SurfaceQuery,
    pub mesh: darts::mesh::TriMesh,
}

#[pymethods]
impl PySurface {
    /// From `(V, F)`.
    #[new]
    #[pyo3(signature = (v, f))]
    fn new(py: Python<'_>, v: &Bound<'_, PyAny>, f: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mesh = trimesh(py, v, f)?;
        Self::of(py, mesh)
    }

    /// From a mesh file.
    #[staticmethod]
    fn read(py: Python<'_>, filename: PathBuf) -> PyResult<Self> {
        let mesh = py
            .detach(|| darts::io::read_trimesh(&filename))
            .py_err(py)?;
        Self::of(py, mesh)
    }

    /// `(V, F)`.
    #[getter]
    fn mesh<'py>(&self, py: Python<'py>) -> MeshArrays<'py> {
        mesh_to_numpy(py, &self.mesh)
    }
}

impl PySurface {
    fn of(py: Python<'_>, mesh: darts::mesh::TriMesh) -> PyResult<Self> {
        let query = py.detach(|| SurfaceQuery::new(&mesh)).py_err(py)?;
        Ok(Self { query, mesh })
    }
}
