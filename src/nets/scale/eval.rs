//! The evaluation table of SCALE (main paper Tab. 2, supplementary Tab. S1-S3) on the test frames
//! of a dataset: the model's prediction (4 x 4 grid per patch), the undressed body sampled as the
//! ground truth is (same count), the undressed body at the prediction's own samples (where its
//! points start: what the network adds to it), and the skinned garment without pose correction
//! (the ground truth's sampler), each against the ground truth, as [`super::CloudMetrics`].

use super::metrics::{cloud_metrics, CloudMetrics};
use super::predictor::{Sampling, ScaleModel};
use crate::nets::scale::{sample_surface, ScaleDataset};
use crate::nets::shared::Split;
use crate::nets::NetsError;

/// The measures of one garment's test frames.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EvalTable {
    /// The garment.
    pub garment: String,
    /// The test frames measured.
    pub frames: Vec<usize>,
    /// SCALE's prediction.
    pub scale: CloudMetrics,
    /// The undressed body, sampled as the ground truth is.
    pub body: CloudMetrics,
    /// The undressed body at the prediction's samples ([`super::Prediction::start`]).
    pub body_at_samples: CloudMetrics,
    /// The skinned garment without pose correction.
    pub skinned: CloudMetrics,
}

impl EvalTable {
    /// The table as Markdown (Chamfer-L2 in 10^-4 m², normal difference in 10^-1, as the
    /// papers' tables).
    pub fn markdown(&self) -> String {
        let row = |name: &str, m: &CloudMetrics| {
            format!(
                "| {} | {name} | {:.3} | {:.3} |\n",
                self.garment,
                m.chamfer * 1e4,
                m.normal * 10.0
            )
        };
        let mut s = String::from(
            "| garment | method | Chamfer-L2 (1e-4 m²) | normal diff (1e-1) |\n|---|---|---|---|\n",
        );
        s += &row("SCALE (darts)", &self.scale);
        s += &row("undressed body", &self.body);
        s += &row(
            "undressed body at the model's samples",
            &self.body_at_samples,
        );
        s += &row("skinned garment, no correction", &self.skinned);
        s
    }
}

/// Measures `model` on the test frames of `data` (at most `max_frames` of them, spread evenly;
/// 0 = all), its points drawn by `sampling`; the body baseline is sampled with `seed`.
///
/// # Errors
/// [`NetsError::Invalid`] when the dataset has no test frame; the errors of
/// [`ScaleModel::predict`] and [`cloud_metrics`].
pub fn evaluate(
    model: &ScaleModel,
    data: &ScaleDataset,
    max_frames: usize,
    sampling: Sampling,
    seed: u64,
) -> Result<EvalTable, NetsError> {
    let mut test = data.indices(Split::Test);
    if test.is_empty() {
        return Err(NetsError::Invalid("the dataset has no test frame".into()));
    }
    if max_frames > 0 && test.len() > max_frames {
        let step = test.len() as f64 / max_frames as f64;
        test = (0..max_frames)
            .map(|i| test[(i as f64 * step) as usize])
            .collect();
    }
    let mpu = model.meters_per_unit;
    let (mut s, mut b, mut a, mut k) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &i in &test {
        let truth = &data.truth[i];
        let p = model.predict(&data.bodies[i], sampling)?;
        s.push(cloud_metrics(&p.points, truth, mpu)?);
        a.push(cloud_metrics(&p.start, truth, mpu)?);
        let mesh = data
            .body_mesh(i)
            .map_err(|e| NetsError::Invalid(e.to_string()))?;
        b.push(cloud_metrics(
            &sample_surface(&mesh, truth.len(), seed ^ i as u64)?,
            truth,
            mpu,
        )?);
        k.push(cloud_metrics(&data.skinned[i], truth, mpu)?);
    }
    Ok(EvalTable {
        garment: data.category.name().to_string(),
        frames: test.iter().map(|&i| data.frames[i]).collect(),
        scale: CloudMetrics::mean(&s),
        body: CloudMetrics::mean(&b),
        body_at_samples: CloudMetrics::mean(&a),
        skinned: CloudMetrics::mean(&k),
    })
}
