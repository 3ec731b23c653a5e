//! The fully convolutional heatmap head on the pretrained backbone's feature pyramid
//! (`backbone::efficientnet`): each level through a 1×1 convolution to `channels`; the coarser
//! levels upsampled (nearest) to the stride-8 grid and summed, batch-normalised, then `blocks`
//! residual depthwise-separable 3×3 blocks there; upsampled to the finest (stride-4) grid,
//! added to its level, and a 1×1 convolution to the K heatmaps. The finest level is at stride 4, so a
//! 120×160 input gives the 30×40 heatmaps the interpreters read: the same contract as the
//! paper's multi-scale CNN (`keypoint_net.rs`), at a fraction of its cost per crop.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d, Relu};
use burn::prelude::*;

pub use crate::contract::network::HeatmapHeadConfig;

#[derive(Module, Debug)]
pub struct HeatmapHead {
    /// One 1×1 convolution per pyramid level, finest first.
    pub laterals: Vec<Conv2d>,
    /// Normalises the summed coarse levels (the backbone's levels differ in scale).
    pub norm: BatchNorm,
    pub depthwise: Vec<Conv2d>,
    pub pointwise: Vec<Conv2d>,
    pub out: Conv2d,
    activation: Relu,
    /// Each level's upsampling factor to the finest grid.
    factors: Vec<usize>,
    /// The heatmaps' (height, width): the finest level's grid.
    output_hw: [usize; 2],
}

impl HeatmapHead {
    /// A head over levels of `channels` at `strides` (finest first) for a finest grid of `output_hw`.
    pub fn new(
        config: &HeatmapHeadConfig,
        levels: &[(usize, usize)],
        output_hw: [usize; 2],
        num_keypoints: usize,
        device: &Device,
    ) -> HeatmapHead {
        let c = config.channels;
        let finest = levels[0].1;
        let pointwise = |i: usize, o: usize| Conv2dConfig::new([i, o], [1, 1]).init(device);
        let depthwise = || {
            Conv2dConfig::new([c, c], [3, 3])
                .with_groups(c)
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
        };
        // The output layer starts at zero: the first heatmaps are the all-zero answer, whose loss
        // (0.04) a random layer over the pyramid starts ~30 times above.
        // (Through the initializer: a parameter replaced after init by `Param::map` lost its
        // gradient here, and the head learned only its biases.)
        let out = Conv2dConfig::new([c, num_keypoints], [1, 1]).with_initializer(Initializer::Zeros).init(device);
        HeatmapHead {
            laterals: levels.iter().map(|&(channels, _)| pointwise(channels, c)).collect(),
            norm: BatchNormConfig::new(c).init(device),
            depthwise: (0..config.blocks).map(|_| depthwise()).collect(),
            pointwise: (0..config.blocks).map(|_| pointwise(c, c)).collect(),
            out,
            activation: Relu::new(),
            factors: levels.iter().map(|&(_, stride)| stride / finest).collect(),
            output_hw,
        }
    }

    pub fn factors(&self) -> &[usize] {
        &self.factors
    }

    pub fn output_hw(&self) -> [usize; 2] {
        self.output_hw
    }

    /// The pyramid `[B, C_l, H_l, W_l]` (finest first) → heatmaps `[B, K, h, w]`: the coarser
    /// levels summed on the second level's grid (stride 8), the blocks there (a quarter of the
    /// cells of the finest grid: most of the training time went to depthwise convolutions at
    /// stride 4), upsampled and added to the finest level's lateral.
    pub fn forward(&self, levels: Vec<Tensor<4>>) -> Tensor<4> {
        let [h, w] = self.output_hw;
        let mut levels = levels.into_iter();
        let finest = self.laterals[0].forward(levels.next().expect("at least two levels"));
        let mut coarse: Option<Tensor<4>> = None;
        let mut coarse_hw = [0, 0];
        for ((lateral, &factor), x) in self.laterals[1..].iter().zip(&self.factors[1..]).zip(levels) {
            let y = lateral.forward(x);
            coarse = Some(match coarse {
                None => {
                    let [_, _, ch, cw] = y.dims();
                    coarse_hw = [ch, cw];
                    y
                }
                Some(acc) => acc + crop(upsample_nearest(y, factor / self.factors[1]), coarse_hw),
            });
        }
        let mut x = self.activation.forward(self.norm.forward(coarse.expect("at least two levels")));
        for (dw, pw) in self.depthwise.iter().zip(&self.pointwise) {
            x = x.clone() + self.activation.forward(pw.forward(dw.forward(x)));
        }
        let fine = crop(upsample_nearest(x, self.factors[1]), [h, w]) + finest;
        self.out.forward(self.activation.forward(fine))
    }
}

/// The top-left `hw` of a `[B, C, H, W]` tensor (an upsampled level whose grid had a last,
/// padded cell: "SAME" padding rounds sizes up).
fn crop(x: Tensor<4>, [h, w]: [usize; 2]) -> Tensor<4> {
    let [b, c, xh, xw] = x.dims();
    if [xh, xw] == [h, w] {
        return x;
    }
    x.slice([0..b, 0..c, 0..h, 0..w])
}

/// Nearest-neighbour upsampling by an integer factor (each cell repeated `factor`² times): the
/// ONNX `Resize` with `nearest`, `asymmetric`, `floor` that the export writes.
fn upsample_nearest(x: Tensor<4>, factor: usize) -> Tensor<4> {
    if factor == 1 {
        return x;
    }
    let [b, c, h, w] = x.dims();
    let x: Tensor<6> = x.reshape([b, c, h, 1, w, 1]);
    x.repeat_dim(3, factor).repeat_dim(5, factor).reshape([b, c, h * factor, w * factor])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{cpu_device, tensor_from, tensor_values};

    #[test]
    fn upsampling_repeats_each_cell() {
        let d = cpu_device();
        let x = tensor_from(vec![1.0, 2.0, 3.0, 4.0], [1, 1, 2, 2], &d);
        let y = tensor_values(upsample_nearest(x, 2));
        assert_eq!(y, [1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 3.0, 3.0, 4.0, 4.0]);
    }

    #[test]
    fn head_maps_the_pyramid_to_the_finest_grid() {
        let d = cpu_device();
        let levels = [(24, 4), (40, 8), (112, 16), (320, 32)];
        assert_eq!(crop(tensor_from(vec![0.0; 12], [1, 1, 3, 4], &d), [2, 3]).dims(), [1, 1, 2, 3]);
        let head = HeatmapHead::new(&HeatmapHeadConfig { channels: 8, blocks: 1 }, &levels, [40, 30], 10, &d);
        let inputs = [(24, 40, 30), (40, 20, 15), (112, 10, 8), (320, 5, 4)]
            .map(|(c, h, w)| tensor_from(vec![0.5; 2 * c * h * w], [2, c, h, w], &d))
            .to_vec();
        assert_eq!(head.forward(inputs).dims(), [2, 10, 40, 30]);
    }
}
