//! Pixel2Mesh's graph convolution on the line graph, its GResNet block, and the crease regression
//! block (paper section 3): a graph convolution into the hidden width, `N_x` GResNet blocks, then
//! the per-vertex translation (GCN-guided STM, or a graph convolution to 3 values without it).

use candle_core::{Tensor, Var};

use super::graph::TemplateLines;
use super::stm::GcnStm;
use crate::nets::shared::{Init, Params, Role};
use crate::nets::NetsError;
use crate::rng::SplitMix64;

use super::error::RegressError;

/// `y_i = x_i W0 + Σ_{j ∈ N(i)} x_j W1 + b` over each vertex's line neighbours (Pixel2Mesh's
/// graph convolution with the plain adjacency of each line's cycle or path).
pub struct GConv {
    /// `W0` `[in, out]`, the vertex's own weight.
    pub w0: Var,
    /// `W1` `[in, out]`, the neighbours' weight.
    pub w1: Var,
    /// `b` `[out]`.
    pub bias: Var,
}

impl GConv {
    /// Registers `{name}.w0`, `{name}.w1` (Xavier-uniform, as Pixel2Mesh) and `{name}.bias`
    /// (zeros, or zeros everywhere when `zero`, so the layer starts at 0).
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        [c_in, c_out]: [usize; 2],
        zero: bool,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let init = if zero {
            Init::Constant(0.0)
        } else {
            Init::Uniform((6.0 / (c_in + c_out) as f64).sqrt())
        };
        let mut weight = |w: &str| {
            p.add(
                &format!("{name}.{w}"),
                &[c_in, c_out],
                Role::Param,
                init,
                rng,
            )
        };
        let (w0, w1) = (weight("w0")?, weight("w1")?);
        let bias = p.add(
            &format!("{name}.bias"),
            &[c_out],
            Role::Param,
            Init::Constant(0.0),
            rng,
        )?;
        Ok(Self { w0, w1, bias })
    }

    /// `x` `[B, N, in]` to `[B, N, out]` on the graph of `lines`.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `x` does not fit the layer or the graph.
    pub fn forward(&self, x: &Tensor, lines: &TemplateLines) -> Result<Tensor, RegressError> {
        let own = x.broadcast_matmul(self.w0.as_tensor())?;
        let nbr = lines.neighbour_sum(&x.broadcast_matmul(self.w1.as_tensor())?)?;
        Ok((own + nbr)?.broadcast_add(self.bias.as_tensor())?)
    }
}

/// Pixel2Mesh's GResNet block: `y = (x + ReLU(G2(ReLU(G1 x)))) / 2`.
pub struct GResBlock {
    /// `G1`.
    pub conv1: GConv,
    /// `G2`.
    pub conv2: GConv,
}

impl GResBlock {
    fn new(p: &mut Params, name: &str, h: usize, rng: &mut SplitMix64) -> Result<Self, NetsError> {
        Ok(Self {
            conv1: GConv::new(p, &format!("{name}.conv1"), [h, h], false, rng)?,
            conv2: GConv::new(p, &format!("{name}.conv2"), [h, h], false, rng)?,
        })
    }

    /// `x` `[B, N, h]` to `[B, N, h]`.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `x` does not fit the block or the graph.
    pub fn forward(&self, x: &Tensor, lines: &TemplateLines) -> Result<Tensor, RegressError> {
        let y = self.conv1.forward(x, lines)?.relu()?;
        let y = self.conv2.forward(&y, lines)?.relu()?;
        Ok(((x + y)? * 0.5)?)
    }
}

/// How a crease regression block turns its hidden features into per-vertex translations.
pub enum VertexHead {
    /// The GCN-guided STM (seed Fig. 5b): a per-vertex MLP, one per line slot.
    Stm(Vec<GcnStm>),
    /// Without it (the Table 1 ablation): a graph convolution to 3 values.
    Gconv(GConv),
}

/// A crease regression block: `ReLU(G_in z)`, `N_x` GResNet blocks (output `Z_h`), then the
/// per-vertex translation of the lines.
pub struct Crb {
    /// The graph convolution into the hidden width.
    pub input: GConv,
    /// The GResNet blocks.
    pub blocks: Vec<GResBlock>,
    /// The translation head.
    pub head: VertexHead,
}

/// What one crease regression block computes.
pub struct CrbOutput {
    /// `Z_h` `[B, N, hidden]`, the last GResNet block's output.
    pub hidden: Tensor,
    /// The per-vertex translations `[B, N, 3]`.
    pub translation: Tensor,
}

impl Crb {
    /// Registers block `{name}` taking `c_in` features per vertex (see [`super::RegressConfig`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        p: &mut Params,
        name: &str,
        c_in: usize,
        hidden: usize,
        blocks: usize,
        gcn_stm: Option<(usize, usize)>,
        rng: &mut SplitMix64,
    ) -> Result<Self, NetsError> {
        let input = GConv::new(p, &format!("{name}.input"), [c_in, hidden], false, rng)?;
        let blocks = (0..blocks)
            .map(|j| GResBlock::new(p, &format!("{name}.blocks.{j}"), hidden, rng))
            .collect::<Result<Vec<_>, _>>()?;
        let head = match gcn_stm {
            Some((slots, stm_hidden)) => VertexHead::Stm(
                (0..slots)
                    .map(|s| GcnStm::new(p, &format!("{name}.stm.{s}"), hidden, stm_hidden, rng))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
            None => VertexHead::Gconv(GConv::new(
                p,
                &format!("{name}.coords"),
                [hidden, 3],
                true,
                rng,
            )?),
        };
        Ok(Self {
            input,
            blocks,
            head,
        })
    }

    /// `z` `[B, N, c_in]` to `Z_h` and the translations, on the graph of `lines`.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when `z` does not fit the block or the graph, or a line's slot has
    /// no GCN-guided STM.
    pub fn forward(&self, z: &Tensor, lines: &TemplateLines) -> Result<CrbOutput, RegressError> {
        let mut h = self.input.forward(z, lines)?.relu()?;
        for block in &self.blocks {
            h = block.forward(&h, lines)?;
        }
        let translation = match &self.head {
            VertexHead::Gconv(g) => g.forward(&h, lines)?,
            VertexHead::Stm(stms) => {
                let mut parts = Vec::with_capacity(lines.spans.len());
                for item in lines.per_line(&h) {
                    let (span, rows) = item?;
                    let stm = stms.get(span.slot).ok_or_else(|| {
                        RegressError::Lines(format!("slot {} has no GCN-guided STM", span.slot))
                    })?;
                    parts.push(stm.forward(&rows)?);
                }
                Tensor::cat(&parts, 1)?
            }
        };
        Ok(CrbOutput {
            hidden: h,
            translation,
        })
    }
}
