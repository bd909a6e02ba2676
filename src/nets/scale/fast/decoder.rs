//! The decoder prepared for inference: every batch norm folded into the linear before it, the
//! input layers split into a part evaluated once per patch and a part per point, every weight
//! packed once for [`super::packed_gemm`], and the points decoded in blocks of [`BLOCK_ROWS`]
//! rows, one block per thread through all eight layers while its activations stay in the cache,
//! Softplus applied in place ([`super::fast_softplus`]). Same values as [`Decoder::forward`] in
//! evaluation mode, to rounding.

use candle_core::Tensor;
use rayon::prelude::*;

use super::packed_gemm::{matmul, PackedWeights, Start};
use super::softplus::softplus_in_place;
use crate::nets::scale::model::{Decoder, Hidden};
use crate::nets::shared::layers::{Linear, Norm};
use crate::nets::NetsError;

/// Points decoded together by one thread (a multiple of the kernel's 6-row tile; three hidden
/// activations of this many rows of 256 fit a 512 KiB second-level cache).
pub const BLOCK_ROWS: usize = 96;

/// A linear with its batch norm folded in: `y = x w + b`, `w` `[in, out]` packed.
struct Folded {
    w: PackedWeights,
    b: Vec<f32>,
}

/// The row-major values of a 2-D tensor.
fn matrix_values(t: &Tensor) -> Result<(Vec<f32>, usize, usize), NetsError> {
    let (rows, cols) = t.dims2()?;
    Ok((t.flatten_all()?.to_vec1::<f32>()?, rows, cols))
}

/// Columns `start..start + len` of `linear`'s input as a row-major `[len, out]` matrix with its
/// bias, `norm` (when given) folded into both.
fn folded_values(
    linear: &Linear,
    norm: Option<&Norm>,
    start: usize,
    len: usize,
) -> Result<(Vec<f32>, Vec<f32>), NetsError> {
    let (mut w, _, n) = matrix_values(&linear.columns(start, len)?.t()?.contiguous()?)?;
    let mut b = linear.bias.as_tensor().to_vec1::<f32>()?;
    if let Some(norm) = norm {
        let (scale, shift) = norm.eval_affine()?;
        for row in w.chunks_exact_mut(n) {
            for (v, s) in row.iter_mut().zip(&scale) {
                *v *= s;
            }
        }
        for ((v, s), t) in b.iter_mut().zip(&scale).zip(&shift) {
            *v = *v * s + t;
        }
    }
    Ok((w, b))
}

impl Folded {
    /// Columns `start..start + len` of the layer's input, folded with `norm` when given.
    fn new(
        linear: &Linear,
        norm: Option<&Norm>,
        start: usize,
        len: usize,
    ) -> Result<Self, NetsError> {
        let (w, b) = folded_values(linear, norm, start, len)?;
        let n = b.len();
        Ok(Self {
            w: PackedWeights::new(&w, len, n),
            b,
        })
    }

    fn whole(h: &Hidden) -> Result<Self, NetsError> {
        let cols = h.linear.weight.dims()[1];
        Self::new(&h.linear, Some(&h.norm), 0, cols)
    }

    /// `out = softplus(x w + b)` on `rows` rows.
    fn hidden(&self, x: &[f32], rows: usize, out: &mut [f32]) {
        let (k, n) = (self.w.k(), self.w.n());
        matmul(x, k, rows, &self.w, out, n, Start::Bias(&self.b));
        softplus_in_place(&mut out[..rows * n]);
    }
}

/// An input layer split in its patch columns and its two point columns `(p, q)`.
struct SplitInput {
    patch: Folded,
    /// The point columns' rows, `[2][out]`.
    point: [Vec<f32>; 2],
}

impl SplitInput {
    fn new(h: &Hidden, width: usize) -> Result<Self, NetsError> {
        let patch = Folded::new(&h.linear, Some(&h.norm), 0, width)?;
        let (w, _) = folded_values(&h.linear, Some(&h.norm), width, 2)?;
        let n = patch.w.n();
        Ok(Self {
            patch,
            point: [w[..n].to_vec(), w[n..2 * n].to_vec()],
        })
    }

    /// The patch part of every patch, with the bias: `[P, out]`.
    fn per_patch(&self, patch: &[f32], n_patch: usize) -> Vec<f32> {
        let n = self.patch.w.n();
        let mut out = vec![0f32; n_patch * n];
        matmul(
            patch,
            self.patch.w.k(),
            n_patch,
            &self.patch.w,
            &mut out,
            n,
            Start::Bias(&self.patch.b),
        );
        out
    }

    /// The layer's pre-activation of each row: its patch's row of `per_patch` plus the point
    /// part of its `(p, q)`.
    fn fill(&self, per_patch: &[f32], patch_of_row: &[u32], pq: &[[f32; 2]], out: &mut [f32]) {
        let n = self.patch.w.n();
        for ((row, &k), &[p, q]) in out.chunks_exact_mut(n).zip(patch_of_row).zip(pq) {
            let base = &per_patch[k as usize * n..(k as usize + 1) * n];
            for (((v, &b), &wp), &wq) in row
                .iter_mut()
                .zip(base)
                .zip(&self.point[0])
                .zip(&self.point[1])
            {
                *v = b + p * wp + q * wq;
            }
        }
    }
}

/// One head folded: layers 6 and 7 (Softplus), layer 8 (linear, 3 outputs).
struct FoldedHead {
    h6: Folded,
    h7: Folded,
    out: Folded,
}

/// What [`FastDecoder::forward`] returns, row-major `[N, 3]` each.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedPoints {
    /// Residuals in the local frames.
    pub residuals: Vec<f32>,
    /// Raw normals in the local frames.
    pub normals: Vec<f32>,
    /// Colors after the sigmoid, when the network has the color head.
    pub colors: Option<Vec<f32>>,
}

/// The decoder for inference (see the module docs).
pub struct FastDecoder {
    width: usize,
    l1: SplitInput,
    trunk: [Folded; 3],
    l5: SplitInput,
    l5_skip: PackedWeights,
    heads: Vec<FoldedHead>,
}

/// One thread's activations for a block of rows.
struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
}

impl FastDecoder {
    /// Folds `d` (its running statistics as they are now).
    ///
    /// # Errors
    /// [`NetsError::Tensor`] when a tensor cannot be read.
    pub fn new(d: &Decoder) -> Result<Self, NetsError> {
        let width = d.patch_width();
        let l5 = &d.trunk[4];
        let hidden = l5.linear.weight.dims()[0];
        let head = |h: &crate::nets::scale::model::Head| -> Result<FoldedHead, NetsError> {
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
            width,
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
    /// `patch_of_row` (the patch of each point, `N` entries), `pq` (each point's patch
    /// coordinates, `N` entries).
    ///
    /// # Errors
    /// [`NetsError::Shape`] when `patch` is not `[P, features + 2]`, or `pq` and `patch_of_row`
    /// differ in length; [`NetsError::Invalid`] when a row names a patch past `P`;
    /// [`NetsError::Tensor`] when `patch` cannot be read.
    pub fn forward(
        &self,
        patch: &Tensor,
        patch_of_row: &[u32],
        pq: &[[f32; 2]],
    ) -> Result<DecodedPoints, NetsError> {
        let (n_patch, width) = patch.dims2()?;
        if width != self.width || pq.len() != patch_of_row.len() {
            return Err(NetsError::Shape {
                what: "patch features [P, features + 2] and one (p, q) per row".into(),
                expected: vec![n_patch, self.width, patch_of_row.len()],
                got: vec![n_patch, width, pq.len()],
            });
        }
        if let Some(&bad) = patch_of_row.iter().find(|&&k| k as usize >= n_patch) {
            return Err(NetsError::Invalid(format!(
                "a point of patch {bad} among {n_patch} patches"
            )));
        }
        let patch = patch.flatten_all()?.to_vec1::<f32>()?;
        let pp1 = self.l1.per_patch(&patch, n_patch);
        let pp5 = self.l5.per_patch(&patch, n_patch);
        let n = pq.len();
        let mut out = DecodedPoints {
            residuals: vec![0f32; 3 * n],
            normals: vec![0f32; 3 * n],
            colors: (self.heads.len() > 2).then(|| vec![0f32; 3 * n]),
        };
        let hidden = self.l5.patch.w.n();
        // Without the color head each block gets an empty color slice, which the zip with the
        // two heads in `block` never reaches.
        let color_chunks: Vec<&mut [f32]> = match out.colors.as_mut() {
            Some(c) => c.chunks_mut(3 * BLOCK_ROWS).collect(),
            None => (0..n.div_ceil(BLOCK_ROWS)).map(|_| &mut [][..]).collect(),
        };
        out.residuals
            .par_chunks_mut(3 * BLOCK_ROWS)
            .zip(out.normals.par_chunks_mut(3 * BLOCK_ROWS))
            .zip(color_chunks.into_par_iter())
            .enumerate()
            .for_each_init(
                || Scratch {
                    a: vec![0f32; BLOCK_ROWS * hidden],
                    b: vec![0f32; BLOCK_ROWS * hidden],
                    c: vec![0f32; BLOCK_ROWS * hidden],
                },
                |s, (block, ((res, nrm), col))| {
                    let r0 = block * BLOCK_ROWS;
                    let rows = res.len() / 3;
                    let (patches, pqs) = (&patch_of_row[r0..r0 + rows], &pq[r0..r0 + rows]);
                    self.block(s, &pp1, &pp5, patches, pqs, [res, nrm, col]);
                },
            );
        if let Some(c) = out.colors.as_mut() {
            for v in c.iter_mut() {
                *v = 1.0 / (1.0 + (-*v).exp());
            }
        }
        Ok(out)
    }

    /// Decodes one block of rows into the heads' outputs (`[rows, 3]` each, in the heads' order:
    /// residuals, normals, colors when the network has them).
    fn block(
        &self,
        s: &mut Scratch,
        pp1: &[f32],
        pp5: &[f32],
        patches: &[u32],
        pq: &[[f32; 2]],
        outs: [&mut [f32]; 3],
    ) {
        let rows = patches.len();
        let h = self.l5.patch.w.n();
        let used = rows * h;
        self.l1.fill(pp1, patches, pq, &mut s.a[..used]);
        softplus_in_place(&mut s.a[..used]);
        self.trunk[0].hidden(&s.a, rows, &mut s.b);
        self.trunk[1].hidden(&s.b, rows, &mut s.a);
        self.trunk[2].hidden(&s.a, rows, &mut s.b);
        self.l5.fill(pp5, patches, pq, &mut s.a[..used]);
        let skip_k = self.l5_skip.k();
        matmul(
            &s.b,
            skip_k,
            rows,
            &self.l5_skip,
            &mut s.a,
            h,
            Start::Accumulate,
        );
        softplus_in_place(&mut s.a[..used]);
        for (head, out) in self.heads.iter().zip(outs) {
            head.h6.hidden(&s.a, rows, &mut s.b);
            head.h7.hidden(&s.b, rows, &mut s.c);
            let k = head.out.w.k();
            matmul(&s.c, k, rows, &head.out.w, out, 3, Start::Bias(&head.out.b));
        }
    }
}
