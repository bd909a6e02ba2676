//! The sizes of the feature-line regressor: its backbone (a small ResNet by default, ResNet-50's
//! layout as [`BackboneConfig::resnet50`]), the image it takes, the spatial transformers and the
//! crease regression blocks (paper section 3.2: `N_y` blocks of `N_x` GResNet blocks).

use serde::{Deserialize, Serialize};

use super::error::RegressError;

/// The residual block of a backbone stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BlockKind {
    /// Two 3x3 convolutions (ResNet-18/34); output channels = the stage width.
    Basic,
    /// 1x1, 3x3, 1x1 convolutions (ResNet-50); output channels = 4 x the stage width.
    Bottleneck,
}

impl BlockKind {
    /// Output channels per unit of stage width.
    pub fn expansion(self) -> usize {
        match self {
            BlockKind::Basic => 1,
            BlockKind::Bottleneck => 4,
        }
    }
}

/// A ResNet backbone (torchvision's layout and tensor names): a stem convolution (stride 2, with
/// batch norm and ReLU), an optional 3x3 stride-2 max pool, then stages of residual blocks; the
/// first stage keeps the resolution, each later one halves it. Every stage's output is one of the
/// multi-scale feature maps.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackboneConfig {
    /// The residual block.
    pub block: BlockKind,
    /// Output channels of the stem.
    pub stem: usize,
    /// The stem's kernel: 3 (padding 1) or 7 (padding 3, ResNet-50).
    pub stem_kernel: usize,
    /// Whether a 3x3 stride-2 max pool follows the stem (ResNet-50).
    pub stem_pool: bool,
    /// Width of each stage (the output has `width * expansion` channels).
    pub widths: Vec<usize>,
    /// Residual blocks per stage.
    pub depths: Vec<usize>,
}

impl BackboneConfig {
    /// The CPU default: a 3x3 stem of 16 channels, four stages of one basic block each
    /// (16, 32, 64, 128 channels), feature maps at 1/2, 1/4, 1/8 and 1/16 of the image.
    pub fn small() -> Self {
        Self {
            block: BlockKind::Basic,
            stem: 16,
            stem_kernel: 3,
            stem_pool: false,
            widths: vec![16, 32, 64, 128],
            depths: vec![1, 1, 1, 1],
        }
    }

    /// ResNet-50 as in the paper: 7x7 stem of 64, max pool, bottleneck stages of 3, 4, 6, 3 blocks
    /// (256, 512, 1024, 2048 channels at 1/4 .. 1/32 of the image).
    pub fn resnet50() -> Self {
        Self {
            block: BlockKind::Bottleneck,
            stem: 64,
            stem_kernel: 7,
            stem_pool: true,
            widths: vec![64, 128, 256, 512],
            depths: vec![3, 4, 6, 3],
        }
    }

    /// Channels of each stage's output.
    pub fn channels(&self) -> Vec<usize> {
        let e = self.block.expansion();
        self.widths.iter().map(|w| w * e).collect()
    }

    /// The downsampling factor of each stage's output relative to the image.
    pub fn strides(&self) -> Vec<usize> {
        let first = if self.stem_pool { 4 } else { 2 };
        (0..self.widths.len()).map(|i| first << i).collect()
    }

    /// Checks the sizes.
    ///
    /// # Errors
    /// [`RegressError::Config`] naming the value out of range.
    pub fn check(&self) -> Result<(), RegressError> {
        let bad = |m: String| Err(RegressError::Config(m));
        if !(1..=5).contains(&self.widths.len()) || self.widths.len() != self.depths.len() {
            return bad(format!(
                "backbone: {} stage widths and {} depths (1..=5 stages, one depth each)",
                self.widths.len(),
                self.depths.len()
            ));
        }
        if self.stem_kernel != 3 && self.stem_kernel != 7 {
            return bad(format!(
                "backbone stem kernel {} is not 3 or 7",
                self.stem_kernel
            ));
        }
        for (name, v, max) in std::iter::once(("stem", self.stem, 1024))
            .chain(self.widths.iter().map(|&w| ("stage width", w, 1024)))
            .chain(self.depths.iter().map(|&d| ("stage depth", d, 16)))
        {
            if v == 0 || v > max {
                return bad(format!("backbone {name} {v} is not in 1..={max}"));
            }
        }
        Ok(())
    }
}

/// The sizes of a feature-line regressor.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressConfig {
    /// Image height, pixels.
    pub height: usize,
    /// Image width, pixels.
    pub width: usize,
    /// Image channels (3: RGB).
    pub channels: usize,
    /// The backbone.
    pub backbone: BackboneConfig,
    /// Garment categories of the classifier (9 in the paper).
    pub categories: usize,
    /// Feature-line slots, one image-guided STM each (`N_f = 13` in the paper).
    pub slots: usize,
    /// Channels of the image-guided STMs' two 3x3 stride-2 convolutions.
    pub stm_channels: usize,
    /// Width of the STMs' hidden linear layers (image- and GCN-guided).
    pub stm_hidden: usize,
    /// Width of the graph convolutions (Pixel2Mesh: 192).
    pub hidden: usize,
    /// GResNet blocks per crease regression block (`N_x`, 6 in the paper).
    pub gres_blocks: usize,
    /// Crease regression blocks (`N_y`, 3 in the paper).
    pub crbs: usize,
    /// Whether each block moves the vertices by a GCN-guided STM (per-vertex MLP, one per slot);
    /// without it (the paper's Table 1 ablation), by a graph convolution to 3 values.
    pub gcn_stm: bool,
}

impl Default for RegressConfig {
    /// The CPU default: 128x128 RGB images, [`BackboneConfig::small`], 9 categories, 13 slots,
    /// STMs of 32 channels and 64 hidden, graph convolutions of 64, `N_x = 3`, `N_y = 3`, with
    /// the GCN-guided STM.
    fn default() -> Self {
        Self {
            height: 128,
            width: 128,
            channels: 3,
            backbone: BackboneConfig::small(),
            categories: 9,
            slots: 13,
            stm_channels: 32,
            stm_hidden: 64,
            hidden: 64,
            gres_blocks: 3,
            crbs: 3,
            gcn_stm: true,
        }
    }
}

/// Changes to a named configuration ([`RegressConfig::named`]): the Table 1 ablations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ConfigOverrides {
    /// Crease regression blocks (`N_y`) instead of the configuration's.
    pub crbs: Option<usize>,
    /// GResNet blocks per crease regression block (`N_x`) instead of the configuration's.
    pub gres_blocks: Option<usize>,
    /// Move the vertices by a graph convolution instead of the GCN-guided STM.
    pub no_gcn_stm: bool,
}

impl RegressConfig {
    /// The configuration `spec` names: `small` ([`RegressConfig::default`], the CPU size),
    /// `seed` ([`RegressConfig::seed`], the paper's) or the path of a JSON file of one, for
    /// images of `width` x `height` (a dataset's), with `overrides` applied, checked.
    ///
    /// # Errors
    /// [`RegressError::Nets`] when the file cannot be read or parsed (naming it and the line);
    /// [`RegressError::Config`] when a value is out of range.
    pub fn named(
        spec: &str,
        width: u32,
        height: u32,
        overrides: &ConfigOverrides,
    ) -> Result<Self, RegressError> {
        let mut c = match spec {
            "small" => Self::default(),
            "seed" => Self::seed(),
            path => {
                let path = std::path::Path::new(path);
                let file = |e: crate::io::FileError| RegressError::Nets(e.into());
                let text = std::fs::read_to_string(path)
                    .map_err(|e| file(crate::io::FileError::io(path, e)))?;
                serde_json::from_str(&text)
                    .map_err(|e| file(crate::io::FileError::parse(path, e.line(), e.to_string())))?
            }
        };
        c.width = width as usize;
        c.height = height as usize;
        let ConfigOverrides {
            crbs,
            gres_blocks,
            no_gcn_stm,
        } = *overrides;
        if let Some(n) = crbs {
            c.crbs = n;
        }
        if let Some(n) = gres_blocks {
            c.gres_blocks = n;
        }
        if no_gcn_stm {
            c.gcn_stm = false;
        }
        c.check()?;
        Ok(c)
    }

    /// The paper's network: ResNet-50 on 224x224 images, graph convolutions of 192 (Pixel2Mesh's
    /// PyTorch width), `N_x = 6`, `N_y = 3`.
    pub fn seed() -> Self {
        Self {
            height: 224,
            width: 224,
            backbone: BackboneConfig::resnet50(),
            stm_channels: 64,
            stm_hidden: 128,
            hidden: 192,
            gres_blocks: 6,
            ..Self::default()
        }
    }

    /// Width of a pooled vertex feature: `xyz` and every feature map's channels (`q + 3`).
    pub fn pooled_width(&self) -> usize {
        3 + self.backbone.channels().iter().sum::<usize>()
    }

    /// Side of the deepest feature map `(height, width)`.
    pub fn last_map(&self) -> (usize, usize) {
        let s = self.backbone.strides();
        let last = s.last().copied().unwrap_or(1);
        (self.height.div_ceil(last), self.width.div_ceil(last))
    }

    /// Checks that every size is usable.
    ///
    /// # Errors
    /// [`RegressError::Config`] naming the value out of range, or when the image is not a
    /// multiple of the backbone's total stride.
    pub fn check(&self) -> Result<(), RegressError> {
        self.backbone.check()?;
        let bad = |m: String| Err(RegressError::Config(m));
        for (name, v, max) in [
            ("height", self.height, 2048),
            ("width", self.width, 2048),
            ("channels", self.channels, 16),
            ("categories", self.categories, 1024),
            ("slots", self.slots, 64),
            ("stm_channels", self.stm_channels, 1024),
            ("stm_hidden", self.stm_hidden, 4096),
            ("hidden", self.hidden, 4096),
            ("gres_blocks", self.gres_blocks, 32),
            ("crbs", self.crbs, 16),
        ] {
            if v == 0 || v > max {
                return bad(format!("{name} = {v} is not in 1..={max}"));
            }
        }
        let total = self.backbone.strides().last().copied().unwrap_or(1);
        if self.height % total != 0 || self.width % total != 0 {
            return bad(format!(
                "the image {}x{} is not a multiple of the backbone's stride {total}",
                self.height, self.width
            ));
        }
        let estimate = self.parameter_estimate();
        let max = super::model::MAX_PARAMETERS;
        if estimate > max as u128 {
            return bad(format!(
                "the network would hold at least {estimate} parameters, more than {max}"
            ));
        }
        Ok(())
    }

    /// A lower bound of the network's parameter count: the weights of its convolutions, linears
    /// and graph convolutions without biases or norms, computed before anything is built so that
    /// [`check`](Self::check) refuses a configuration beyond
    /// [`MAX_PARAMETERS`](super::MAX_PARAMETERS) without allocating it.
    pub fn parameter_estimate(&self) -> u128 {
        let n = |v: usize| v as u128;
        let b = &self.backbone;
        let k = n(b.stem_kernel);
        let mut total = n(self.channels) * n(b.stem) * k * k;
        let mut c_in = n(b.stem);
        let e = n(b.block.expansion());
        for (&w, &d) in b.widths.iter().zip(&b.depths) {
            let (w, out) = (n(w), n(w) * e);
            for _ in 0..d {
                total += match b.block {
                    BlockKind::Basic => 9 * c_in * w + 9 * w * w,
                    BlockKind::Bottleneck => c_in * w + 9 * w * w + w * out,
                };
                c_in = out;
            }
        }
        let deepest = c_in;
        total += deepest * n(self.categories);
        let (sc, sh) = (n(self.stm_channels), n(self.stm_hidden));
        let (mh, mw) = self.last_map();
        let flat = sc * n(mh.div_ceil(4)) * n(mw.div_ceil(4));
        total += n(self.slots) * (9 * deepest * sc + 9 * sc * sc + flat * sh + 3 * sh);
        let (pooled, hidden) = (n(self.pooled_width()), n(self.hidden));
        for j in 0..self.crbs {
            let input = if j == 0 { pooled } else { pooled + hidden };
            total += input * hidden + n(self.gres_blocks) * 2 * hidden * hidden;
            if self.gcn_stm {
                total += n(self.slots) * (hidden * sh + sh * sh + 3 * sh);
            }
        }
        total
    }
}
