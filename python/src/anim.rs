//! Animation as arrays: a garment dressed on the rigged body, posed by motion-capture frames.

use std::path::PathBuf;

use darts::anim::{
    animate_frames, motion_for, AnimateOptions, Bvh, CorrectionStart, Dressed, Motion, SimReport,
    SimulationInputs,
};
use darts::sim::{MaterialName, SimOptions};
use numpy::ndarray::Array3;
use numpy::PyArray3;
use pyo3::prelude::*;

use crate::errors::IntoPy;
use crate::template::PyTemplate;

/// A garment skinned to the rigged body (weights transferred through its body map).
#[pyclass(module = "darts._darts", name = "Dressed", frozen)]
pub struct PyDressed {
    dressed: Dressed,
}

/// Posed bodies and garments `(T, n, 3)` and the frame reports as JSON.
type Frames<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>, String);

/// `frames` poses stacked as a `(T, n, 3)` array.
fn stack<'py>(py: Python<'py>, frames: &[Vec<darts::math::Vec3>]) -> Bound<'py, PyArray3<f64>> {
    let n = frames.first().map_or(0, Vec::len);
    let flat: Vec<f64> = frames
        .iter()
        .flat_map(|f| f.iter().flat_map(|p| [p.x, p.y, p.z]))
        .collect();
    let a = Array3::from_shape_vec((frames.len(), n, 3), flat)
        .expect("every frame has the same vertex count");
    PyArray3::from_owned_array(py, a)
}

/// Frames `start..stop` (to the clip's end when `None`) of the BVH clip at `path`, retargeted onto
/// `d`'s rig at `fps` (the clip's when `None`).
fn clip_motion(
    d: &Dressed,
    path: &std::path::Path,
    start: usize,
    stop: Option<usize>,
    fps: Option<f64>,
) -> darts::Result<Motion> {
    let clip = Bvh::from_file(path)?;
    let stop = stop.unwrap_or(clip.n_frames());
    Ok(motion_for(&clip, path, &d.rig, Some(start..stop), fps)?)
}

#[pymethods]
impl PyDressed {
    /// Loads the body, its rig and skin weights, and skins `garment` to them.
    #[new]
    fn new(
        py: Python<'_>,
        garment: &PyTemplate,
        body: PathBuf,
        rig: PathBuf,
        weights: PathBuf,
    ) -> PyResult<Self> {
        let g = garment.template.clone();
        let dressed = py
            .detach(|| Dressed::load(&body, &rig, &weights, g))
            .py_err(py)?;
        Ok(Self { dressed })
    }

    /// Poses body and garment at frames `start..stop` of a BVH clip at `fps` (the clip's when
    /// `None`) as `darts animate` does ([`animate_frames`]): linear blend skinning and, when
    /// `correct`, the correction pass capped at `correct_iters` iterations, started from the
    /// previous frame's correction when `warm`. Returns `(bodies (T, nb, 3), garments (T, ng, 3),
    /// reports JSON)`, report `k` numbered `k` (0 at `start`) at `k * frame_time` seconds.
    #[pyo3(signature = (motion, start, stop, correct, warm, correct_iters, fps))]
    #[allow(clippy::too_many_arguments)]
    fn animate<'py>(
        &self,
        py: Python<'py>,
        motion: PathBuf,
        start: usize,
        stop: Option<usize>,
        correct: bool,
        warm: bool,
        correct_iters: usize,
        fps: Option<f64>,
    ) -> PyResult<Frames<'py>> {
        if warm && !correct {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "warm=True needs correct=True (it warm-starts the correction)",
            ));
        }
        let start_from = if warm {
            CorrectionStart::Warm
        } else {
            CorrectionStart::Cold
        };
        let options = if correct {
            AnimateOptions::corrected(correct_iters, start_from)
        } else {
            AnimateOptions::default()
        };
        let signals = crate::signals::Signals::new();
        let interrupt = signals.interrupt();
        let d = &self.dressed;
        let result = py.detach(|| -> darts::Result<_> {
            let m = clip_motion(d, &motion, start, stop, fps)?;
            let frames = animate_frames(d, &m, &options, Some(&interrupt), None)?;
            let reports: Vec<_> = frames.iter().map(|f| &f.report).collect();
            let reports = serde_json::to_string(&reports)
                .map_err(|e| darts::anim::AnimError::InvalidOption(format!("the reports: {e}")))?;
            let (bodies, garments) = frames.into_iter().map(|f| (f.body, f.garment)).unzip();
            Ok((bodies, garments, reports))
        });
        let (bodies, garments, reports): (Vec<_>, Vec<_>, _) = signals.finish(result.py_err(py))?;
        Ok((stack(py, &bodies), stack(py, &garments), reports))
    }

    /// Poses body and garment at frames `start..stop` of a BVH clip at `fps` (the clip's when
    /// `None`) by skinning, then simulates the cloth (`darts::sim`, material preset `material`,
    /// `substeps` per frame, at most `iterations` per substep) with the skinned garment driving
    /// its pins; returns `(bodies (T, nb, 3), garments (T, ng, 3), report JSON)`.
    #[pyo3(signature = (motion, start, stop, fps, material, substeps, iterations))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        motion: PathBuf,
        start: usize,
        stop: Option<usize>,
        fps: Option<f64>,
        material: &str,
        substeps: usize,
        iterations: usize,
    ) -> PyResult<Frames<'py>> {
        let material: MaterialName = crate::names::parse(material)?;
        let options = SimOptions {
            material: material.material(),
            substeps,
            max_iterations: iterations,
            ..SimOptions::default()
        };
        let signals = crate::signals::Signals::new();
        let interrupt = signals.interrupt();
        let d = &self.dressed;
        let result = py.detach(|| -> darts::Result<_> {
            let m = clip_motion(d, &motion, start, stop, fps)?;
            let inputs = SimulationInputs::of_dressed(d, &m)?;
            let frames = inputs.simulate(&options, Some(&interrupt), None)?;
            let report = SimReport::new(&frames, m.frame_time, &options, Some(material.name()));
            let report = serde_json::to_string(&report)
                .map_err(|e| darts::anim::AnimError::InvalidOption(format!("the report: {e}")))?;
            let bodies = inputs.body.map(|(_, b)| b).unwrap_or_default();
            let garments: Vec<_> = frames.into_iter().map(|f| f.positions).collect();
            Ok((bodies, garments, report))
        });
        let (bodies, garments, report) = signals.finish(result.py_err(py))?;
        Ok((stack(py, &bodies), stack(py, &garments), report))
    }

    /// Body vertex count.
    #[getter]
    fn n_body_vertices(&self) -> usize {
        self.dressed.body.n_vertices()
    }
}
