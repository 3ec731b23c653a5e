//! The 3D interpreter (paper Fig. 2c): fully connected layers with ReLU over the K keypoint
//! heatmaps, predicting the normalised parameters `S = {alpha, R, T, 1/f}` (see [`super::codec`]).

use burn::nn::{Linear, LinearConfig, Relu};
use burn::prelude::*;

use super::config::InterpreterConfig;

#[derive(Module, Debug)]
pub struct Interpreter {
    /// Optional first layer shared by every keypoint's heatmap (`H·W → F`, ReLU); see
    /// [`InterpreterConfig::keypoint_features`].
    pub keypoint_encoder: Option<Linear>,
    pub hidden: Vec<Linear>,
    pub output: Linear,
    activation: Relu,
}

impl Interpreter {
    /// An interpreter over `num_keypoints` heatmaps of `cells` values each, predicting
    /// `num_params` outputs.
    pub fn new(
        config: &InterpreterConfig,
        num_keypoints: usize,
        cells: usize,
        num_params: usize,
        device: &Device,
    ) -> Interpreter {
        let (keypoint_encoder, mut width) = match config.keypoint_features {
            0 => (None, num_keypoints * cells),
            f => (Some(LinearConfig::new(cells, f).init(device)), num_keypoints * f),
        };
        let mut hidden = Vec::new();
        for &w in &config.hidden {
            hidden.push(LinearConfig::new(width, w).init(device));
            width = w;
        }
        Interpreter {
            keypoint_encoder,
            hidden,
            output: LinearConfig::new(width, num_params).init(device),
            activation: Relu::new(),
        }
    }

    /// `[B, K, H, W]` heatmaps → `[B, P]` normalised parameters.
    pub fn forward(&self, heatmaps: Tensor<4>) -> Tensor<2> {
        let [b, k, h, w] = heatmaps.dims();
        let mut x: Tensor<2> = match &self.keypoint_encoder {
            Some(encoder) => {
                let per_keypoint = heatmaps.reshape([b * k, h * w]);
                self.activation.forward(encoder.forward(per_keypoint)).reshape([b, k * encoder.weight.dims()[1]])
            }
            None => heatmaps.flatten(1, 3),
        };
        for layer in &self.hidden {
            x = self.activation.forward(layer.forward(x));
        }
        self.output.forward(x)
    }
}
