//! The decoder prepared for inference: every batch norm folded into the linear before it, the
//! input layers split into a part evaluated once per patch and a part per point, and the bias add
//! fused with Softplus ([`super::fast_softplus`]). Same values as [`Decoder::forward`] in
//! evaluation mode, to rounding.

use candle_core::Tensor;

use super::fast_softplus::bias_softplus;
use super::layers::{Linear, Norm};
use super::model::{Decoder, Hidden};
use crate::nets::NetsError;

/// A linear with its batch norm folded in: `y = x w + b`, `w` `[in, out]`.
struct Folded {
    w: Tensor,
    b: Tensor,
}

impl Folded {
    /// Columns `start..start + len` of the layer's input, folded with `norm` when given.
    fn new(
        linear: &Linear,
        norm: Option<&Norm>,
        start: usize,
        len: usize,
    ) -> Result<Self, NetsError> {
        let w = linear.columns(start, len)?.t()?.contiguous()?;
        let b = linear.bias.as_tensor().clone();
        Ok(match norm {
            Some(n) => {
                let (scale, shift) = n.eval_affine()?;
                let c = scale.len();
                let scale = Tensor::from_vec(scale, c, w.device())?;
                let shift = Tensor::from_vec(shift, c, w.device())?;
                Self {
                    w: w.broadcast_mul(&scale)?.contiguous()?,
                    b: ((b * &scale)? + shift)?,
                }
            }
            None => Self { w, b },
        })
    }

    fn whole(h: &Hidden) -> Result<Self, NetsError> {
        let cols = h.linear.weight.dims()[1];
        Self::new(&h.linear, Some(&h.norm), 0, cols)
    }

    /// `softplus(x w + b)`.
    fn hidden(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        bias_softplus(&x.matmul(&self.w)?, &self.b)
    }

    /// `x w + b`.
    fn linear(&self, x: &Tensor) -> Result<Tensor, NetsError> {
        Ok(x.matmul(&self.w)?.broadcast_add(&self.b)?)
    }
}

/// An input layer split in its patch columns and its point columns.
struct SplitInput {
    patch: Folded,
    point: Tensor,
}

impl SplitInput {
    fn new(h: &Hidden, width: usize) -> Result<Self, NetsError> {
        let patch = Folded::new(&h.linear, Some(&h.norm), 0, width)?;
        let point = Folded::new(&h.linear, Some(&h.norm), width, 2)?.w;
        Ok(Self { patch, point })
    }

    /// The layer's pre-activation on every point row without its bias: the patch part of the
    /// row's patch plus the point part of its `(p, q)`.
    fn pre(&self, patch: &Tensor, patch_of_row: &Tensor, pq: &Tensor) -> Result<Tensor, NetsError> {
        let per_patch = patch.matmul(&self.patch.w)?;
        Ok((per_patch.index_select(patch_of_row, 0)? + pq.matmul(&self.point)?)?)
    }
}

/// One head folded: layers 6 and 7 (Softplus), layer 8 (linear).
struct FoldedHead {
    h6: Folded,
    h7: Folded,
    out: Folded,
}

/// The decoder for inference (see the module docs).
pub struct FastDecoder {
    l1: SplitInput,
    trunk: [Folded; 3],
    l5: SplitInput,
    l5_skip: Tensor,
    heads: Vec<FoldedHead>,
}

impl FastDecoder {
    /// Folds `d` (its running statistics as they are now).
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be read.
    pub fn new(d: &Decoder) -> Result<Self, NetsError> {
        let width = d.trunk[0].linear.weight.dims()[1] - 2;
        let l5 = &d.trunk[4];
        let hidden = l5.linear.weight.dims()[0];
        let head = |h: &super::model::Head| -> Result<FoldedHead, NetsError> {
            Ok(FoldedHead {
                h6: Folded::whole(&h.hidden[0])?,
                h7: Folded::whole(&h.hidden[1])?,
                out: Folded::new(&h.out, None, 0, h.out.weight.dims()[1])?,
            })
        };
        let mut heads = vec![head(&d.residual)?, head(&d.normal)?];
        if let Some(c) = &d.color {
            heads.push(head(c)?);
        }
        Ok(Self {
            l1: SplitInput::new(&d.trunk[0], width)?,
            trunk: [
                Folded::whole(&d.trunk[1])?,
                Folded::whole(&d.trunk[2])?,
                Folded::whole(&d.trunk[3])?,
            ],
            l5: SplitInput::new(l5, width)?,
            l5_skip: Folded::new(&l5.linear, Some(&l5.norm), width + 2, hidden)?.w,
            heads,
        })
    }

    /// Decodes `N` points: `patch` `[P, features + 2]` (each patch's feature and `(u, v)`),
    /// `patch_of_row` `u32 [N]` (the patch of each point), `pq` `[N, 2]`. Returns residuals, raw
    /// normals and, when the network has them, colors (after the sigmoid), each `[N, 3]`.
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when the shapes do not fit.
    pub fn forward(
        &self,
        patch: &Tensor,
        patch_of_row: &Tensor,
        pq: &Tensor,
    ) -> Result<(Tensor, Tensor, Option<Tensor>), NetsError> {
        let x1 = bias_softplus(&self.l1.pre(patch, patch_of_row, pq)?, &self.l1.patch.b)?;
        let mut x = x1;
        for layer in &self.trunk {
            x = layer.hidden(&x)?;
        }
        let pre5 = (self.l5.pre(patch, patch_of_row, pq)? + x.matmul(&self.l5_skip)?)?;
        let x5 = bias_softplus(&pre5, &self.l5.patch.b)?;
        let mut outs = Vec::with_capacity(self.heads.len());
        for h in &self.heads {
            let x6 = h.h6.hidden(&x5)?;
            let x7 = h.h7.hidden(&x6)?;
            outs.push(h.out.linear(&x7)?);
        }
        let colors = match outs.get(2) {
            Some(c) => Some(candle_nn::ops::sigmoid(c)?),
            None => None,
        };
        Ok((outs[0].clone(), outs[1].clone(), colors))
    }
}
