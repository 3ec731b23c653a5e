//! The keypoint estimator (paper Fig. 2a, b, after Tompson et al.): a multi-scale CNN that
//! regresses K heatmaps at 1/8 of the input resolution, then the fully connected refinement
//! with an information bottleneck.
//!
//! Input: `[B, 3, H, W]` RGB in `[0, 1]`. Normalisation is per image and channel, to zero mean
//! and unit variance (the original code's per-channel stretch and mean subtraction, in one step;
//! the paper's LCN is local, this is global, which is what the exported graph can do cheaply).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig, InterpolateMode};
use burn::nn::pool::{AvgPool2d, AvgPool2dConfig, MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, Linear, LinearConfig, PaddingConfig2d, Relu};
use burn::prelude::*;

use super::config::KeypointNetConfig;

/// Added to the variance before the square root in the input normalisation.
pub const INPUT_EPSILON: f32 = 1e-5;

/// One scale: three [5×5 conv (zero padding), ReLU, 2×2 max-pool], then 9×9 conv + ReLU.
#[derive(Module, Debug)]
pub struct ScaleBranch {
    pub convs: Vec<Conv2d>,
    pub wide: Conv2d,
    pool: MaxPool2d,
    activation: Relu,
}

impl ScaleBranch {
    fn new(config: &KeypointNetConfig, device: &Device) -> ScaleBranch {
        let mut channels = 3;
        let mut convs = Vec::new();
        for &c in &config.conv_channels {
            convs.push(Conv2dConfig::new([channels, c], [5, 5]).with_padding(PaddingConfig2d::Same).init(device));
            channels = c;
        }
        let wide = Conv2dConfig::new([channels, config.wide_channels], [9, 9])
            .with_padding(PaddingConfig2d::Same)
            .init(device);
        ScaleBranch { convs, wide, pool: MaxPool2dConfig::new([2, 2]).init(), activation: Relu::new() }
    }

    fn forward(&self, mut x: Tensor<4>) -> Tensor<4> {
        for conv in &self.convs {
            x = self.pool.forward(self.activation.forward(conv.forward(x)));
        }
        self.activation.forward(self.wide.forward(x))
    }
}

#[derive(Module, Debug)]
pub struct KeypointNet {
    pub branches: Vec<ScaleBranch>,
    pub norm: BatchNorm,
    /// Three 1×1 convolutions; the last gives the K heatmaps.
    pub head: Vec<Conv2d>,
    /// Fully connected bottleneck over all K·h·w heatmap values (Fig. 2b).
    pub refinement: Vec<Linear>,
    downsample: AvgPool2d,
    upsample: Interpolate2d,
    activation: Relu,
    num_keypoints: usize,
    heatmap_size: [usize; 2],
    /// `refined = initial + refinement(initial)` (`KeypointNetConfig::refinement_residual`).
    residual: bool,
}

/// The estimator's two outputs: heatmaps before and after refinement, each `[B, K, h, w]`.
#[derive(Debug, Clone)]
pub struct KeypointOutput {
    pub initial: Tensor<4>,
    pub refined: Tensor<4>,
}

impl KeypointNet {
    /// Whether the refinement is residual (`refined = initial + refinement(initial)`).
    pub fn residual(&self) -> bool {
        self.residual
    }

    pub fn new(config: &KeypointNetConfig, num_keypoints: usize, device: &Device) -> KeypointNet {
        let branches = (0..config.scales).map(|_| ScaleBranch::new(config, device)).collect();
        let [h0, h1] = config.head_channels;
        let mut head = Vec::new();
        for [i, o] in [[config.wide_channels, h0], [h0, h1], [h1, num_keypoints]] {
            head.push(Conv2dConfig::new([i, o], [1, 1]).init(device));
        }
        let [w, h] = config.heatmap_size();
        let values = num_keypoints * w * h;
        let mut refinement = Vec::new();
        let mut width = values;
        let residual = config.refinement_residual && !config.refinement.is_empty();
        let widths: Vec<usize> =
            config.refinement.iter().copied().chain((!config.refinement.is_empty()).then_some(values)).collect();
        for (i, &r) in widths.iter().enumerate() {
            let layer = LinearConfig::new(width, r);
            // Residual: the correction starts at zero, so the refined heatmaps start as the
            // initial ones. Zeroed through the initializer: zeroing the parameters after init
            // with `Param::map` left them without gradients, and the shipped residual
            // refinements (bed, car, sofa, swivel chair, table) stayed exactly zero.
            let layer =
                if residual && i + 1 == widths.len() { layer.with_initializer(Initializer::Zeros) } else { layer };
            refinement.push(layer.init(device));
            width = r;
        }
        KeypointNet {
            branches,
            norm: BatchNormConfig::new(config.wide_channels).init(device),
            head,
            refinement,
            downsample: AvgPool2dConfig::new([2, 2]).init(),
            upsample: Interpolate2dConfig::new()
                .with_output_size(Some([h, w]))
                .with_mode(InterpolateMode::Nearest)
                .init(),
            activation: Relu::new(),
            num_keypoints,
            heatmap_size: [w, h],
            residual,
        }
    }

    pub fn num_keypoints(&self) -> usize {
        self.num_keypoints
    }

    /// Per image and channel: `(x - mean) / sqrt(var + eps)`.
    pub fn normalise_input(images: Tensor<4>) -> Tensor<4> {
        let mean = images.clone().mean_dim(2).mean_dim(3);
        let centred = images - mean;
        let var = centred.clone().powi_scalar(2).mean_dim(2).mean_dim(3);
        centred / (var + INPUT_EPSILON).sqrt()
    }

    pub fn forward(&self, images: Tensor<4>) -> KeypointOutput {
        let mut x = Self::normalise_input(images);
        let mut sum: Option<Tensor<4>> = None;
        for (s, branch) in self.branches.iter().enumerate() {
            if s > 0 {
                x = self.downsample.forward(x);
            }
            let y = branch.forward(x.clone());
            let y = if s > 0 { self.upsample.forward(y) } else { y };
            sum = Some(match sum {
                Some(acc) => acc + y,
                None => y,
            });
        }
        let mut y = self.norm.forward(sum.expect("at least one scale"));
        let last = self.head.len() - 1;
        for (i, conv) in self.head.iter().enumerate() {
            y = conv.forward(y);
            if i < last {
                y = self.activation.forward(y);
            }
        }
        let initial = y;
        let refined = self.refine(initial.clone());
        KeypointOutput { initial, refined }
    }

    /// The bottleneck (ReLU between layers, none after the last): heatmaps in, heatmaps out
    /// (or, residual, the initial heatmaps plus its output).
    fn refine(&self, heatmaps: Tensor<4>) -> Tensor<4> {
        if self.refinement.is_empty() {
            return heatmaps;
        }
        let [b, k, h, w] = heatmaps.dims();
        let mut x: Tensor<2> = heatmaps.clone().flatten(1, 3);
        let last = self.refinement.len() - 1;
        for (i, layer) in self.refinement.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = self.activation.forward(x);
            }
        }
        let refined = x.reshape([b, k, h, w]);
        if self.residual { heatmaps + refined } else { refined }
    }
}

/// Weight of the target's value in the stage-1 loss: a cell at a peak counts `1 + PEAK_WEIGHT` times.
pub const PEAK_WEIGHT: f32 = 20.0;

/// Stage-1 loss (paper: L2 regression of heatmaps) on both the initial and the refined heatmaps
/// against the targets `[B, K, h, w]`, so the multi-scale CNN is supervised directly and the
/// bottleneck learns to clean its output. Each cell is weighted by `1 + PEAK_WEIGHT · target`:
/// with plain L2 the ~3 peak cells of 1,200 barely move the loss, and a small net trained on a
/// CPU sits for thousands of steps at the all-zero answer (seen here: PCK@0.1 7 % after 750 steps).
pub fn heatmap_loss(output: &KeypointOutput, target: Tensor<4>) -> Tensor<1> {
    weighted_heatmap_l2(output.initial.clone(), target.clone()) + weighted_heatmap_l2(output.refined.clone(), target)
}

/// Mean of `(x − target)² · (1 + PEAK_WEIGHT · target)` over every cell (see [`heatmap_loss`]).
pub fn weighted_heatmap_l2(x: Tensor<4>, target: Tensor<4>) -> Tensor<1> {
    let weight = target.clone() * PEAK_WEIGHT + 1.0;
    ((x - target).powi_scalar(2) * weight).mean()
}
