//! The feature-line regression network of the DARTs paper (section 3, Fig. 1): backbone, garment
//! classifier, one image-guided STM per line slot, then `N_y` crease regression blocks, each
//! pooling the image features at the current vertices (Eq. 2), running its graph convolutions and
//! moving the vertices by its GCN-guided STM.
//!
//! Tensor names: `backbone.*` (torchvision's ResNet names), `classifier.{weight,bias}`,
//! `stm.{slot}.{conv1,conv2,fc1,fc2}`, `crb.{k}.input`, `crb.{k}.blocks.{j}.{conv1,conv2}`,
//! `crb.{k}.stm.{slot}.{fc1,fc2,fc3}` (or `crb.{k}.coords` without the GCN-guided STM).

use candle_core::{Tensor, D};

use super::backbone::Backbone;
use super::config::RegressConfig;
use super::error::RegressError;
use super::gconv::Crb;
use super::graph::TemplateLines;
use super::pool::{pool_features, CameraBatch};
use super::stm::ImageStm;
use crate::camera::Camera;
use crate::nets::shared::layers::Linear;
use crate::nets::shared::Params;
use crate::rng::SplitMix64;

/// What the network computes for a batch of images and one set of template lines.
pub struct RegressOutput {
    /// The backbone's feature maps, finest first, `[B, C_i, h_i, w_i]`.
    pub features: Vec<Tensor>,
    /// Garment-category logits `[B, categories]`.
    pub logits: Tensor,
    /// The image-guided translation of each line `[B, L, 3]`, lines in the order given.
    pub line_translations: Tensor,
    /// `F_g^trans` `[B, N, 3]`: the template lines moved by their image-guided STM (Eq. 1).
    pub stm: Tensor,
    /// `P_g^trans` of each crease regression block `[B, N, 3]`; the last is the prediction.
    pub blocks: Vec<Tensor>,
}

impl RegressOutput {
    /// The predicted lines `[B, N, 3]` (the last block's output).
    pub fn prediction(&self) -> &Tensor {
        self.blocks.last().unwrap_or(&self.stm)
    }
}

/// The most parameter and statistic elements a regressor may have (2 GB of f32; ResNet-50's
/// configuration has about 30M).
pub const MAX_PARAMETERS: usize = 1 << 29;

/// The feature-line regressor: its sizes, named tensors and layers.
pub struct RegressNet {
    /// The sizes.
    pub config: RegressConfig,
    /// Every named tensor.
    pub params: Params,
    /// The CNN backbone.
    pub backbone: Backbone,
    /// The garment classifier: global average pooling of the deepest map, then this linear.
    pub classifier: Linear,
    /// One image-guided STM per line slot.
    pub stms: Vec<ImageStm>,
    /// The crease regression blocks.
    pub crbs: Vec<Crb>,
}

impl RegressNet {
    /// A network with weights drawn from `seed` (PyTorch's default initialization for
    /// convolutions and linears, Xavier for graph convolutions, batch norm at identity, the STMs'
    /// last layers at zero).
    ///
    /// # Errors
    /// [`RegressError::Config`] when the configuration is unusable; [`RegressError::Nets`] when
    /// it has more than [`MAX_PARAMETERS`] elements.
    pub fn new(config: RegressConfig, seed: u64) -> Result<Self, RegressError> {
        Self::build(config, seed, Params::with_budget(MAX_PARAMETERS))
    }

    /// The network of `config` with its tensors registered in `p` (empty: with a budget, or
    /// matching a file's tensors).
    ///
    /// # Errors
    /// [`RegressError::Config`] when the configuration is unusable; [`RegressError::Nets`] when
    /// `p` refuses a tensor.
    pub(crate) fn build(
        config: RegressConfig,
        seed: u64,
        mut p: Params,
    ) -> Result<Self, RegressError> {
        config.check()?;
        let mut rng = SplitMix64::new(seed);
        let c = &config;
        let backbone = Backbone::new(&mut p, "backbone", &c.backbone, c.channels, &mut rng)?;
        let channels = c.backbone.channels();
        let deepest = channels.last().copied().unwrap_or(c.backbone.stem);
        let classifier = Linear::new(&mut p, "classifier", deepest, c.categories, &mut rng)?;
        let stms = (0..c.slots)
            .map(|s| {
                ImageStm::new(
                    &mut p,
                    &format!("stm.{s}"),
                    deepest,
                    c.last_map(),
                    [c.stm_channels, c.stm_hidden],
                    &mut rng,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let pooled = c.pooled_width();
        let crbs = (0..c.crbs)
            .map(|k| {
                let c_in = if k == 0 { pooled } else { pooled + c.hidden };
                Crb::new(
                    &mut p,
                    &format!("crb.{k}"),
                    c_in,
                    c.hidden,
                    c.gres_blocks,
                    c.gcn_stm.then_some((c.slots, c.stm_hidden)),
                    &mut rng,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        p.end_matching();
        Ok(Self {
            config,
            params: p,
            backbone,
            classifier,
            stms,
            crbs,
        })
    }

    /// Checks that `images` is `[B, channels, height, width]` as configured; returns `B`.
    ///
    /// # Errors
    /// [`RegressError::Image`] otherwise.
    pub fn check_images(&self, images: &Tensor) -> Result<usize, RegressError> {
        let c = &self.config;
        match *images.dims() {
            [b, ch, h, w] if b > 0 && ch == c.channels && h == c.height && w == c.width => Ok(b),
            _ => Err(RegressError::Image {
                channels: c.channels,
                height: c.height,
                width: c.width,
                got: images.dims().to_vec(),
            }),
        }
    }

    /// The category logits `[B, categories]` of the deepest feature map `[B, C, h, w]`.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when the map has another channel count.
    pub fn classify(&self, deepest: &Tensor) -> Result<Tensor, RegressError> {
        Ok(self.classifier.forward(&deepest.mean((2, 3))?)?)
    }

    /// The template lines moved by their image-guided STMs (Eq. 1): `([B, N, 3], [B, L, 3])`,
    /// the moved vertices and each line's translation.
    ///
    /// # Errors
    /// [`RegressError::Lines`] when a line's slot has no STM, [`RegressError::Nets`] when the map
    /// does not fit.
    pub fn translate_lines(
        &self,
        deepest: &Tensor,
        lines: &TemplateLines,
    ) -> Result<(Tensor, Tensor), RegressError> {
        let b = deepest.dim(0)?;
        let mut moved = Vec::with_capacity(lines.spans.len());
        let mut shifts = Vec::with_capacity(lines.spans.len());
        for span in &lines.spans {
            let stm = self.stms.get(span.slot).ok_or_else(|| {
                RegressError::Lines(format!(
                    "slot {} is not in 0..{}",
                    span.slot, self.config.slots
                ))
            })?;
            let t = stm.forward(deepest)?; // [B, 3]
            let n = span.range.len();
            let base = lines.points.narrow(0, span.range.start, n)?.unsqueeze(0)?;
            moved.push(
                base.broadcast_add(&t.unsqueeze(1)?)?
                    .broadcast_as((b, n, 3))?,
            );
            shifts.push(t.unsqueeze(1)?);
        }
        Ok((Tensor::cat(&moved, 1)?, Tensor::cat(&shifts, 1)?))
    }

    /// Runs the network on `images` `[B, channels, height, width]` with one camera per image,
    /// moving `lines` (the selected template's lines, the same for every image). `train` selects
    /// batch statistics in the backbone's batch norms (and updates the running ones).
    ///
    /// # Errors
    /// [`RegressError::Image`] for images of another shape, [`RegressError::CameraCount`] /
    /// [`RegressError::Camera`] when the cameras do not fit the images, [`RegressError::Lines`]
    /// when a line's slot is out of range, [`RegressError::Nets`] when a tensor operation fails.
    pub fn forward(
        &self,
        images: &Tensor,
        cameras: &[Camera],
        lines: &TemplateLines,
        train: bool,
    ) -> Result<RegressOutput, RegressError> {
        let b = self.check_images(images)?;
        let cams = CameraBatch::new(cameras, b, (self.config.height, self.config.width))?;
        let features = self.backbone.forward(images, train)?;
        self.forward_features(features, &cams, lines)
    }

    /// [`RegressNet::forward`] from the backbone's feature maps of the images (for a second set
    /// of lines on the same images without running the backbone again).
    ///
    /// # Errors
    /// As [`RegressNet::forward`].
    pub fn forward_features(
        &self,
        features: Vec<Tensor>,
        cams: &CameraBatch,
        lines: &TemplateLines,
    ) -> Result<RegressOutput, RegressError> {
        let deepest = features
            .last()
            .ok_or_else(|| RegressError::Config("the backbone has no stage".into()))?;
        let logits = self.classify(deepest)?;
        let (stm, line_translations) = self.translate_lines(deepest, lines)?;
        let mut points = stm.clone();
        let mut hidden: Option<Tensor> = None;
        let mut blocks = Vec::with_capacity(self.crbs.len());
        for crb in &self.crbs {
            let z = pool_features(&points, cams, &features)?;
            let z = match &hidden {
                Some(h) => Tensor::cat(&[&z, h], D::Minus1)?,
                None => z,
            };
            let out = crb.forward(&z, lines)?;
            points = (points + out.translation)?;
            blocks.push(points.clone());
            hidden = Some(out.hidden);
        }
        Ok(RegressOutput {
            features,
            logits,
            line_translations,
            stm,
            blocks,
        })
    }
}
