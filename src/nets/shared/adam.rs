//! Adam (Kingma and Ba 2015) over a network's trainable [`Params`], its moments kept by parameter
//! name so that a checkpoint saves them and a resumed run continues exactly. Shared by SCALE's and
//! the feature-line regressor's training.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Tensor, Var};

use super::params::{tensor_of_shape, Params, Role};
use crate::nets::NetsError;

/// Adam (Kingma and Ba), the moments kept by parameter name so that they are saved and resumed.
pub(crate) struct Adam {
    lr: f64,
    t: usize,
    moments: Vec<(String, Var, Tensor, Tensor)>,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const ADAM_EPS: f64 = 1e-8;

impl Adam {
    pub(crate) fn new(params: &Params, lr: f64) -> Result<Self, NetsError> {
        let mut moments = Vec::new();
        for (name, var, role) in params.iter() {
            if role == Role::Param {
                let z = var.as_tensor().zeros_like()?;
                moments.push((name.to_string(), var.clone(), z.clone(), z));
            }
        }
        Ok(Self { lr, t: 0, moments })
    }

    /// Sets the learning rate of the next steps (a schedule).
    pub(crate) fn set_learning_rate(&mut self, lr: f64) {
        self.lr = lr;
    }

    pub(crate) fn step(
        &mut self,
        grads: &candle_core::backprop::GradStore,
    ) -> Result<(), NetsError> {
        self.t += 1;
        let c1 = 1.0 - BETA1.powi(self.t as i32);
        let c2 = 1.0 - BETA2.powi(self.t as i32);
        for (_, var, m, v) in &mut self.moments {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            *m = ((&*m * BETA1)? + (g * (1.0 - BETA1))?)?;
            *v = ((&*v * BETA2)? + (g.sqr()? * (1.0 - BETA2))?)?;
            let update = ((&*m / c1)? / ((&*v / c2)?.sqrt()? + ADAM_EPS)?)?;
            let next = (var.as_tensor().detach() - (update * self.lr)?)?;
            var.set(&next)?;
        }
        Ok(())
    }

    pub(crate) fn tensors(&self) -> std::collections::BTreeMap<String, Tensor> {
        let mut out = std::collections::BTreeMap::new();
        for (name, _, m, v) in &self.moments {
            out.insert(format!("m.{name}"), m.clone());
            out.insert(format!("v.{name}"), v.clone());
        }
        out
    }

    pub(crate) fn restore(
        &mut self,
        t: &HashMap<String, Tensor>,
        steps: usize,
        path: &Path,
    ) -> Result<(), NetsError> {
        for (name, var, m, v) in &mut self.moments {
            for (prefix, slot) in [("m", &mut *m), ("v", &mut *v)] {
                let key = format!("{prefix}.{name}");
                let x = tensor_of_shape(t, &key, var.dims(), path)?;
                *slot = x.to_dtype(DType::F32)?;
            }
        }
        self.t = steps;
        Ok(())
    }
}

/// Checks the options every training shares: `batch` in `1..=256`, `learning_rate` in `(0, 1)`
/// and every named loss weight finite and non-negative; the message names the bad one.
pub(crate) fn check_common_options(
    batch: usize,
    learning_rate: f64,
    weights: &[(&str, f64)],
) -> Result<(), String> {
    if batch == 0 || batch > 256 {
        return Err(format!("batch {batch} is not in 1..=256"));
    }
    if !(learning_rate.is_finite() && learning_rate > 0.0 && learning_rate < 1.0) {
        return Err(format!("learning rate {learning_rate} is not in (0, 1)"));
    }
    for (n, w) in weights {
        if !(w.is_finite() && *w >= 0.0) {
            return Err(format!("{n} = {w} is not a finite non-negative weight"));
        }
    }
    Ok(())
}
