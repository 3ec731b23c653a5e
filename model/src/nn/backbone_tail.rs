//! The last blocks of the pretrained EfficientNet-Lite0 (`backbone::efficientnet`) in burn, so
//! that stage 1 can fine-tune them with the heatmap head (issue 18: "first train with a frozen
//! backbone, then fine-tune the last blocks"). Each MBConv block as the checkpoint has it, batch
//! norm folded into the convolutions (frozen statistics, as is usual when fine-tuning with small
//! batches): 1×1 expansion, ReLU6, depthwise k×k with TensorFlow's "SAME" padding, ReLU6, 1×1
//! projection, and the skip connection where the block keeps its grid and channels. The
//! blocks start from the ImageNet weights; `folded` gives them back for the ONNX export.

use burn::module::Param;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::prelude::*;

use super::{tensor_from, tensor_values};
use crate::backbone::EfficientNetLite0;
use crate::backbone::efficientnet::{BlockSpec, FoldedConv, blocks, same_padding};
use crate::error::{ModelError, Result};

#[derive(Module, Debug)]
pub struct MbConv {
    /// The expansion (absent in the first block), depthwise and projection convolutions.
    pub convs: Vec<Conv2d>,
    /// The block's index in the trunk (the checkpoint's `_blocks.{index}.`).
    index: usize,
    residual: bool,
}

#[derive(Module, Debug)]
pub struct BackboneTail {
    pub blocks: Vec<MbConv>,
    /// Per block, the pyramid stride of the level it ends (0: none).
    level_strides: Vec<usize>,
}

/// A burn convolution holding `folded`'s weights, "SAME" padded for an input of `hw`.
fn conv_from(folded: &FoldedConv, hw: [usize; 2], stride: usize, device: &Device) -> (Conv2d, [usize; 2]) {
    let [out_c, in_per_group, k, _] = [folded.shape[0], folded.shape[1], folded.shape[2], folded.shape[3]];
    let groups = folded.groups();
    let (top, bottom, oh) = same_padding(hw[0], k, stride);
    let (left, right, ow) = same_padding(hw[1], k, stride);
    let mut conv = Conv2dConfig::new([in_per_group * groups, out_c], [k, k])
        .with_stride([stride, stride])
        .with_groups(groups)
        .with_padding(PaddingConfig2d::Explicit(top, left, bottom, right))
        .init(device);
    let weight = [out_c, in_per_group, k, k];
    conv.weight = Param::from_tensor(tensor_from(folded.weight.clone(), weight, device));
    conv.bias = Some(Param::from_tensor(tensor_from(folded.bias.clone(), [out_c], device)));
    (conv, [oh, ow])
}

impl BackboneTail {
    /// Blocks `from..` of `backbone` for a trunk input of `input_hw` (the crop's height, width),
    /// starting from its (folded) weights.
    pub fn new(backbone: &EfficientNetLite0, from: usize, input_hw: [usize; 2], device: &Device) -> Result<Self> {
        let all = blocks();
        if from == 0 || from >= all.len() {
            return Err(ModelError::InvalidConfig(format!(
                "the fine-tuned blocks start at 1..{} (the trunk has {} blocks), not {from}",
                all.len() - 1,
                all.len()
            )));
        }
        // The grid entering block `from`: the stem and every block before it halve it per stride 2.
        let mut hw = [input_hw[0].div_ceil(2), input_hw[1].div_ceil(2)];
        for b in &all[..from] {
            hw = [hw[0].div_ceil(b.stride), hw[1].div_ceil(b.stride)];
        }
        let mut tail = Vec::new();
        for block in &all[from..] {
            let mut convs = Vec::new();
            let mut block_hw = hw;
            for c in block.convs() {
                let (layer, out_hw) = conv_from(&backbone.folded(&c.conv, &c.bn)?, block_hw, c.stride, device);
                convs.push(layer);
                block_hw = out_hw;
            }
            hw = block_hw;
            tail.push(MbConv { convs, index: block.index, residual: block.residual() });
        }
        let level_strides = all[from..].iter().map(|b| b.ends_level().unwrap_or(0)).collect();
        Ok(BackboneTail { blocks: tail, level_strides })
    }

    /// The index of the first fine-tuned block.
    pub fn first_block(&self) -> usize {
        self.blocks[0].index
    }

    /// The value entering the first block → the pyramid levels the blocks end, finest first.
    pub fn forward(&self, mut x: Tensor<4>) -> Vec<Tensor<4>> {
        let mut levels = Vec::new();
        for (block, &stride) in self.blocks.iter().zip(&self.level_strides) {
            let mut y = x.clone();
            let last = block.convs.len() - 1;
            for (i, conv) in block.convs.iter().enumerate() {
                y = conv.forward(y);
                if i < last {
                    y = y.clamp(0.0, 6.0);
                }
            }
            x = if block.residual { x + y } else { y };
            if stride != 0 {
                levels.push(x.clone());
            }
        }
        levels
    }

    /// The blocks' current weights by the checkpoint's conv names, for
    /// `EfficientNetLite0::with_tuned` (and so the ONNX export).
    pub fn folded(&self) -> Vec<(String, FoldedConv)> {
        let all = blocks();
        self.blocks
            .iter()
            .flat_map(|block| {
                let spec: &BlockSpec = &all[block.index];
                spec.convs().into_iter().zip(&block.convs).map(|(c, conv)| {
                    let shape = conv.weight.dims().to_vec();
                    let weight = tensor_values(conv.weight.val());
                    let bias =
                        conv.bias.as_ref().map(|b| tensor_values(b.val())).unwrap_or_else(|| vec![0.0; shape[0]]);
                    (c.conv, FoldedConv { shape, weight, bias })
                })
            })
            .collect()
    }
}
