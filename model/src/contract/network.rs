//! Network and training configuration, one TOML file per category in `model/configs/`.

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};
use crate::render::RenderChanges;
use crate::skeleton::BUILTIN;

/// `model/configs/<category>.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// Skeleton name (`Skeleton::builtin`).
    pub category: String,
    pub keypoints: KeypointNetConfig,
    pub interpreter: InterpreterConfig,
    pub training: TrainingConfig,
    /// How a `full` preset draws the training renders of stages 1 and 3; absent: the default
    /// renders (stick figures, exact crops). Smoke runs leave it out; the command line's render
    /// flags change it (`--mesh-probability 0`: no meshes).
    #[serde(default, skip_serializing_if = "RenderChanges::is_empty")]
    pub renders: RenderChanges,
}

/// The keypoint estimator (paper Fig. 2a, b).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointNetConfig {
    /// Network input (width, height) in pixels at the finest scale; the heatmaps are it through
    /// one 2×2 pooling per convolution. The crop covers the skeleton's whole input plane at this
    /// resolution (the paper: 320×240 and three poolings; fewer pixels train faster on a CPU).
    pub input_size: [usize; 2],
    /// Number of scales (1, 1/2, 1/4, ...); the paper uses three.
    pub scales: usize,
    /// Channels of the 5×5 convolutions of every scale, each followed by a 2×2 max-pool (paper: three).
    pub conv_channels: Vec<usize>,
    /// Channels of the 9×9 convolution that ends every scale.
    pub wide_channels: usize,
    /// Channels of the first two 1×1 convolutions after the batch norm (the third gives K).
    pub head_channels: [usize; 2],
    /// Widths of the fully connected refinement (paper: 8192-4096-8192); empty: no refinement.
    pub refinement: Vec<usize>,
    /// The refinement adds a correction to the initial heatmaps instead of replacing them, and
    /// its last layer starts at zero, so the refined heatmaps start as the initial ones. (A fresh
    /// non-residual bottleneck first learns the mean heatmaps: after 1,000 warm-started sofa
    /// steps its output scored PCK@0.1 16 % against 72 % for the initial heatmaps it was given.)
    /// Absent in older configs: false, the paper's form.
    #[serde(default)]
    pub refinement_residual: bool,
    /// A builtin category whose shipped estimator (`models/<name>/keypoints.onnx`) a `full`
    /// stage-1 run starts from (the shared trunk: `--init-estimator`), for 800 steps instead of
    /// 3,000. None: a random initialisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start_from: Option<String>,
    /// The heatmap head of the estimator on the pretrained backbone (`--backbone`); absent: its
    /// default width and depth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head: Option<HeatmapHeadConfig>,
}

/// The 3D interpreter (paper Fig. 2c): fully connected layers over the K heatmaps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterpreterConfig {
    /// Features per keypoint of a first layer shared by all K heatmaps (`H·W → F`, ReLU), before
    /// the fully connected layers; 0 = none, the paper's plain fully connected net. Sharing makes
    /// the first layer K times cheaper and learns one position decoder from every keypoint.
    #[serde(default)]
    pub keypoint_features: usize,
    /// Hidden widths of the fully connected layers (paper: 2048-512-128).
    pub hidden: Vec<usize>,
}

/// Stage-2 training (the interpreter on synthetic heatmaps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingConfig {
    pub batch_size: usize,
    /// Peak learning rate of Adam (cosine decay to 1 % of it).
    pub learning_rate: f64,
    /// Salt-and-pepper level of every training sample is drawn uniformly from `[0, max]`.
    pub salt_pepper_max: f64,
    /// Weight of the 3D keypoint loss (object frame, in units of the skeleton diagonal).
    pub keypoint_3d_weight: f64,
    /// Stage 3's peak learning rate (fine-tuning through the projection layer); absent:
    /// `learning_rate`, stage 2's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finetune_learning_rate: Option<f64>,
}

impl NetworkConfig {
    pub fn from_toml(text: &str) -> Result<NetworkConfig> {
        let config: NetworkConfig = toml::from_str(text).map_err(|e| ModelError::InvalidConfig(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    pub fn from_file(path: &std::path::Path) -> Result<NetworkConfig> {
        let text = std::fs::read_to_string(path).map_err(crate::error::io_error(path))?;
        NetworkConfig::from_toml(&text).map_err(|e| ModelError::InvalidConfig(format!("{}: {e}", path.display())))
    }

    /// The config checked into `model/configs/` for a builtin category.
    pub fn builtin(category: &str) -> Result<NetworkConfig> {
        let text = match category {
            "chair" => include_str!("../../configs/chair.toml"),
            "chair_keypointnet" => include_str!("../../configs/chair_keypointnet.toml"),
            "swivelchair" => include_str!("../../configs/swivelchair.toml"),
            "bed" => include_str!("../../configs/bed.toml"),
            "sofa" => include_str!("../../configs/sofa.toml"),
            "table" => include_str!("../../configs/table.toml"),
            "car" => include_str!("../../configs/car.toml"),
            other => {
                return Err(ModelError::UnknownCategory { name: other.to_string(), known: BUILTIN.join(", ") });
            }
        };
        NetworkConfig::from_toml(text)
    }

    fn validate(&self) -> Result<()> {
        let k = &self.keypoints;
        let bad = |what: &str| Err(ModelError::InvalidConfig(what.to_string()));
        let stride = k.stride();
        if k.conv_channels.is_empty() || k.conv_channels.contains(&0) {
            return bad("keypoints.conv_channels: at least one convolution, all widths positive");
        }
        if k.scales == 0 || k.input_size.iter().any(|&s| s % (stride << (k.scales - 1)) != 0) {
            return bad("keypoints.input_size must be divisible by 2^convolutions · 2^(scales-1) and scales ≥ 1");
        }
        if self.interpreter.hidden.contains(&0) || k.refinement.contains(&0) {
            return bad("layer widths must be positive");
        }
        if let Some(from) = &k.warm_start_from
            && !BUILTIN.contains(&from.as_str())
        {
            return bad("keypoints.warm_start_from must name a builtin category");
        }
        self.renders.apply(crate::render::RenderConfig::default())?;
        let t = &self.training;
        if t.batch_size == 0
            || t.learning_rate.is_nan()
            || t.learning_rate <= 0.0
            || !(0.0..=1.0).contains(&t.salt_pepper_max)
            || t.finetune_learning_rate.is_some_and(|r| r.is_nan() || r <= 0.0)
        {
            return bad("training: batch_size > 0, learning rates > 0, salt_pepper_max in [0, 1]");
        }
        Ok(())
    }
}

impl KeypointNetConfig {
    /// Input pixels per heatmap cell: 2 per pooling.
    pub fn stride(&self) -> usize {
        1 << self.conv_channels.len()
    }

    /// Heatmap (width, height): the input through the 2×2 poolings.
    pub fn heatmap_size(&self) -> [usize; 2] {
        let s = self.stride();
        [self.input_size[0] / s, self.input_size[1] / s]
    }
}

/// Width and depth of the head (`[keypoints.head]` in a category config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeatmapHeadConfig {
    /// Channels of the summed pyramid and of every block.
    pub channels: usize,
    /// Residual depthwise-separable 3×3 blocks after the sum.
    pub blocks: usize,
}

impl Default for HeatmapHeadConfig {
    fn default() -> HeatmapHeadConfig {
        HeatmapHeadConfig { channels: 96, blocks: 3 }
    }
}
