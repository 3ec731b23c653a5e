//! EfficientNet-Lite0 (Tan & Le 2019, the "Lite" variant for mobile CPUs: no squeeze-excitation,
//! ReLU6, fixed stem and head) as ONNX nodes, with batch norm folded into the convolutions.
//!
//! Conventions of the TensorFlow original that the checkpoint was trained with, checked against
//! an independent numpy forward pass (`scripts/backbone/efficientnet_numpy.py`) and on real
//! photos (`model/tests/backbone.rs`): "SAME" padding (a stride-2 layer on an even size pads
//! one pixel at the end only), batch-norm epsilon 1e-3, input `(255 x − 127) / 128`.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::{Dtype, SafeTensors};

use crate::error::{ModelError, Result, io_error};
use crate::export::graph::{Attr, Dim, GraphBuilder};

/// Per stage: repeats, kernel, stride of the first block, expansion, output channels.
const STAGES: [(usize, usize, usize, usize, usize); 7] = [
    (1, 3, 1, 1, 16),
    (2, 3, 2, 6, 24),
    (2, 5, 2, 6, 40),
    (3, 3, 2, 6, 80),
    (3, 5, 1, 6, 112),
    (4, 5, 2, 6, 192),
    (1, 3, 1, 6, 320),
];
const STEM_CHANNELS: usize = 32;
const BN_EPSILON: f32 = 1e-3;
/// The feature pyramid a head reads: (the block that ends the level, its stride).
const LEVEL_ENDS: [(usize, usize); 4] = [(2, 4), (4, 8), (10, 16), (15, 32)];
/// Graph output names of the levels in `features_onnx`.
pub const LEVEL_NAMES: [&str; 4] = ["features_s4", "features_s8", "features_s16", "features_s32"];

/// Output name of the value entering the first fine-tuned block in `frozen_features_onnx`.
pub const TAIL_INPUT: &str = "tail_input";

/// One MBConv block of the trunk: `_blocks.{index}.` in the checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockSpec {
    pub index: usize,
    pub in_channels: usize,
    pub out_channels: usize,
    /// 1 for the first block (no expansion convolution), else 6.
    pub expansion: usize,
    pub kernel: usize,
    pub stride: usize,
}

impl BlockSpec {
    /// The skip connection: only where the block keeps the grid and the channels.
    pub fn residual(&self) -> bool {
        self.stride == 1 && self.in_channels == self.out_channels
    }

    /// The block's convolutions in order: expansion (when there is one), depthwise (which
    /// carries the block's stride), projection.
    pub fn convs(&self) -> Vec<BlockConv> {
        let p = format!("_blocks.{}.", self.index);
        let conv = |name: &str, bn: &str, stride: usize| BlockConv {
            conv: format!("{p}_{name}_conv"),
            bn: format!("{p}_{bn}"),
            stride,
        };
        let mut convs = Vec::new();
        if self.expansion != 1 {
            convs.push(conv("expand", "bn0", 1));
        }
        convs.push(conv("depthwise", "bn1", self.stride));
        convs.push(conv("project", "bn2", 1));
        convs
    }

    /// The pyramid stride of the level this block ends, if it ends one.
    pub fn ends_level(&self) -> Option<usize> {
        LEVEL_ENDS.iter().find(|(end, _)| *end == self.index).map(|&(_, stride)| stride)
    }
}

/// One convolution of a block: the checkpoint's names of it and of its batch norm, its stride.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockConv {
    pub conv: String,
    pub bn: String,
    pub stride: usize,
}

/// The trunk's 16 blocks, in order.
pub fn blocks() -> Vec<BlockSpec> {
    let mut blocks = Vec::new();
    let mut in_channels = STEM_CHANNELS;
    for (repeats, kernel, stride, expansion, out_channels) in STAGES {
        for r in 0..repeats {
            let stride = if r == 0 { stride } else { 1 };
            blocks.push(BlockSpec { index: blocks.len(), in_channels, out_channels, expansion, kernel, stride });
            in_channels = out_channels;
        }
    }
    blocks
}

/// A convolution with its batch norm folded in: `weight` `[out, in / groups, k, k]`, `bias` `[out]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FoldedConv {
    pub shape: Vec<usize>,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl FoldedConv {
    /// Depthwise when each output channel reads one input channel.
    pub fn groups(&self) -> usize {
        if self.shape[1] == 1 && self.shape[0] > 1 { self.shape[0] } else { 1 }
    }
}

/// One level of the feature pyramid in a graph: its value name and shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FeatureLevel {
    pub value: String,
    pub channels: usize,
    pub height: usize,
    pub width: usize,
    pub stride: usize,
}

/// The converted checkpoint: raw tensors by their original names, and the provenance metadata.
#[derive(Debug, Clone)]
pub struct EfficientNetLite0 {
    path: PathBuf,
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
    /// Fine-tuned convolutions (already folded) that replace the checkpoint's, by conv name.
    tuned: HashMap<String, FoldedConv>,
    pub provenance: BTreeMap<String, String>,
}

/// TensorFlow "SAME": output `ceil(n / s)`, padding split with the extra pixel at the end.
pub fn same_padding(n: usize, kernel: usize, stride: usize) -> (usize, usize, usize) {
    let out = n.div_ceil(stride);
    let total = ((out - 1) * stride + kernel).saturating_sub(n);
    (total / 2, total - total / 2, out)
}

impl EfficientNetLite0 {
    /// Reads the safetensors file `scripts/fetch-backbone` writes.
    pub fn load(path: &Path) -> Result<EfficientNetLite0> {
        let bad = |reason: String| ModelError::Tensor { path: path.to_path_buf(), reason };
        let bytes = std::fs::read(path).map_err(|source| match source.kind() {
            std::io::ErrorKind::NotFound => {
                bad("not found: run scripts/fetch-backbone to fetch and convert the pretrained backbone".into())
            }
            _ => io_error(path)(source),
        })?;
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
        let provenance = header.metadata().clone().unwrap_or_default().into_iter().collect();
        let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
        let mut tensors = HashMap::new();
        for (name, view) in st.tensors() {
            if view.dtype() != Dtype::F32 {
                return Err(bad(format!("{name} is {:?}, expected F32", view.dtype())));
            }
            let values = view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            tensors.insert(name, (view.shape().to_vec(), values));
        }
        let backbone = EfficientNetLite0 { path: path.to_path_buf(), tensors, tuned: HashMap::new(), provenance };
        backbone.tensor("_conv_stem.weight", Some(&[STEM_CHANNELS, 3, 3, 3]))?;
        backbone.tensor("_fc.weight", Some(&[1000, 1280]))?;
        Ok(backbone)
    }

    fn tensor(&self, name: &str, shape: Option<&[usize]>) -> Result<&(Vec<usize>, Vec<f32>)> {
        let bad = |reason: String| ModelError::Tensor { path: self.path.clone(), reason };
        let t = self.tensors.get(name).ok_or_else(|| bad(format!("no tensor {name:?}: not EfficientNet-Lite0")))?;
        match shape {
            Some(s) if t.0 != s => Err(bad(format!("{name} has shape {:?}, expected {s:?}", t.0))),
            _ => Ok(t),
        }
    }

    /// Convolution `conv` with batch norm `bn` folded into its weights and bias (the fine-tuned
    /// values where `with_tuned` gave them).
    pub fn folded(&self, conv: &str, bn: &str) -> Result<FoldedConv> {
        if let Some(tuned) = self.tuned.get(conv) {
            return Ok(tuned.clone());
        }
        let (shape, weight) = self.tensor(&format!("{conv}.weight"), None)?;
        let out_c = shape[0];
        let per_channel = |part: &str| self.tensor(&format!("{bn}.{part}"), Some(&[out_c])).map(|t| &t.1);
        let (gamma, beta, mean, var) =
            (per_channel("weight")?, per_channel("bias")?, per_channel("running_mean")?, per_channel("running_var")?);
        let per_out = weight.len() / out_c;
        let mut folded = weight.clone();
        let mut bias = vec![0.0; out_c];
        for o in 0..out_c {
            let scale = gamma[o] / (var[o] + BN_EPSILON).sqrt();
            folded[o * per_out..(o + 1) * per_out].iter_mut().for_each(|w| *w *= scale);
            bias[o] = beta[o] - mean[o] * scale;
        }
        Ok(FoldedConv { shape: shape.clone(), weight: folded, bias })
    }

    /// The backbone with fine-tuned convolutions (by conv name, as `BlockSpec::convs` names
    /// them) in place of the checkpoint's; each must have its original's shape.
    pub fn with_tuned(mut self, tuned: Vec<(String, FoldedConv)>) -> Result<EfficientNetLite0> {
        for (name, conv) in tuned {
            let (shape, _) = self.tensor(&format!("{name}.weight"), None)?;
            let expected = shape.iter().product::<usize>();
            if conv.shape != *shape || conv.weight.len() != expected || conv.bias.len() != shape[0] {
                return Err(ModelError::Tensor {
                    path: self.path.clone(),
                    reason: format!("fine-tuned {name} has shape {:?}, the checkpoint's is {shape:?}", conv.shape),
                });
            }
            self.tuned.insert(name, conv);
        }
        Ok(self)
    }

    /// `conv` then batch norm `bn`, folded into one Conv with bias, "SAME" padded.
    fn conv_bn(
        &self,
        g: &mut GraphBuilder,
        x: &str,
        hw: [usize; 2],
        conv: &str,
        bn: &str,
        stride: usize,
    ) -> Result<(String, [usize; 2])> {
        let folded = self.folded(conv, bn)?;
        let k = folded.shape[2];
        let (top, bottom, oh) = same_padding(hw[0], k, stride);
        let (left, right, ow) = same_padding(hw[1], k, stride);
        let group = folded.groups();
        let w = g.constant_f32(&format!("{conv}.weight"), &folded.shape, folded.weight);
        let b = g.constant_f32(&format!("{conv}.bias"), &[folded.shape[0]], folded.bias);
        let y = g.node(
            "Conv",
            &[x, &w, &b],
            conv,
            &[
                ("kernel_shape", Attr::Ints(vec![k as i64, k as i64])),
                ("pads", Attr::Ints([top, left, bottom, right].map(|p| p as i64).to_vec())),
                ("strides", Attr::Ints(vec![stride as i64, stride as i64])),
                ("group", Attr::Int(group as i64)),
            ],
        );
        Ok((y, [oh, ow]))
    }

    fn relu6(g: &mut GraphBuilder, x: &str) -> String {
        let lo = g.constant_f32("relu6_min", &[], vec![0.0]);
        let hi = g.constant_f32("relu6_max", &[], vec![6.0]);
        g.node("Clip", &[x, &lo, &hi], "relu6", &[])
    }

    /// `(255 x − 127) / 128` of an RGB input in `[0, 1]`.
    pub fn normalise_input(g: &mut GraphBuilder, x: &str) -> String {
        let scale = g.constant_f32("input_scale", &[], vec![255.0 / 128.0]);
        let shift = g.constant_f32("input_shift", &[], vec![-127.0 / 128.0]);
        let scaled = g.node("Mul", &[x, &scale], "input_scaled", &[]);
        g.node("Add", &[&scaled, &shift], "input_normalised", &[])
    }

    /// The network from a normalised input `[B, 3, h, w]` through its last block, returning the
    /// feature pyramid (strides 4, 8, 16, 32).
    pub fn trunk(&self, g: &mut GraphBuilder, x: &str, hw: [usize; 2]) -> Result<Vec<FeatureLevel>> {
        Ok(self.trunk_before(g, x, hw, blocks().len())?.0)
    }

    /// The stem and the blocks before block `end`: the pyramid levels they end, and the value
    /// (with its `[C, H, W]`) that enters block `end`.
    pub fn trunk_before(
        &self,
        g: &mut GraphBuilder,
        x: &str,
        hw: [usize; 2],
        end: usize,
    ) -> Result<(Vec<FeatureLevel>, FeatureLevel)> {
        let (mut x, mut hw) = self.conv_bn(g, x, hw, "_conv_stem", "_bn0", 2)?;
        x = Self::relu6(g, &x);
        let mut channels = STEM_CHANNELS;
        let mut levels = Vec::new();
        for block in blocks().into_iter().take(end) {
            let convs = block.convs();
            let mut y = x.clone();
            let mut out_hw = hw;
            for (i, c) in convs.iter().enumerate() {
                let last = i + 1 == convs.len();
                (y, out_hw) = self.conv_bn(g, &y, out_hw, &c.conv, &c.bn, c.stride)?;
                if !last {
                    y = Self::relu6(g, &y);
                }
            }
            if block.residual() {
                y = g.node("Add", &[&x, &y], "residual", &[]);
            }
            (x, hw, channels) = (y, out_hw, block.out_channels);
            if let Some(stride) = block.ends_level() {
                levels.push(FeatureLevel { value: x.clone(), channels, height: hw[0], width: hw[1], stride });
            }
        }
        let entering = FeatureLevel { value: x, channels, height: hw[0], width: hw[1], stride: 0 };
        Ok((levels, entering))
    }

    /// The ImageNet classifier: RGB `image [B, 3, size, size]` in `[0, 1]` → `logits [B, 1000]`.
    pub fn classifier_onnx(&self, size: usize) -> Result<Vec<u8>> {
        let mut g = GraphBuilder::new("efficientnet_lite0_imagenet");
        let batch = Dim::Symbolic("batch");
        let input = g.input("image", &[batch.clone(), Dim::Fixed(3), Dim::Fixed(size), Dim::Fixed(size)]);
        let x = Self::normalise_input(&mut g, &input);
        let levels = self.trunk(&mut g, &x, [size, size])?;
        let last = levels.last().expect("four levels");
        let (y, _) = self.conv_bn(&mut g, &last.value, [last.height, last.width], "_conv_head", "_bn1", 1)?;
        let y = Self::relu6(&mut g, &y);
        let pooled = g.node("GlobalAveragePool", &[&y], "pooled", &[]);
        let flat = g.node("Flatten", &[&pooled], "flat", &[("axis", Attr::Int(1))]);
        let (_, fc) = self.tensor("_fc.weight", Some(&[1000, 1280]))?;
        let (_, fc_bias) = self.tensor("_fc.bias", Some(&[1000]))?;
        let w = g.constant_f32("fc.weight", &[1000, 1280], fc.clone());
        let b = g.constant_f32("fc.bias", &[1000], fc_bias.clone());
        g.node_into("Gemm", &[&flat, &w, &b], "logits", &[("transB", Attr::Int(1))]);
        g.output("logits", &[batch, Dim::Fixed(1000)]);
        Ok(g.finish("EfficientNet-Lite0 ImageNet classifier (inn3d's import check)"))
    }

    /// The feature pyramid of RGB `image [B, 3, h, w]` in `[0, 1]`: outputs [`LEVEL_NAMES`].
    pub fn features_onnx(&self, hw: [usize; 2]) -> Result<(Vec<u8>, Vec<FeatureLevel>)> {
        self.outputs_onnx(hw, blocks().len(), "EfficientNet-Lite0 feature pyramid (strides 4, 8, 16, 32)")
    }

    /// The frozen part of a fine-tuned trunk for RGB `image [B, 3, h, w]`: the pyramid levels
    /// that end before block `tuned_from` (outputs [`LEVEL_NAMES`]'s first ones), and the
    /// value entering block `tuned_from` (output [`TAIL_INPUT`]), last; with `tuned_from` the
    /// number of blocks, the whole pyramid of [`Self::features_onnx`].
    pub fn frozen_features_onnx(&self, hw: [usize; 2], tuned_from: usize) -> Result<(Vec<u8>, Vec<FeatureLevel>)> {
        self.outputs_onnx(hw, tuned_from, "EfficientNet-Lite0, the frozen blocks of a fine-tuned trunk")
    }

    /// The trunk before block `end` as a graph whose outputs are the levels it ends and, when
    /// it stops early, the value entering block `end`.
    fn outputs_onnx(&self, hw: [usize; 2], end: usize, doc: &str) -> Result<(Vec<u8>, Vec<FeatureLevel>)> {
        let mut g = GraphBuilder::new("efficientnet_lite0_features");
        let batch = Dim::Symbolic("batch");
        let input = g.input("image", &[batch.clone(), Dim::Fixed(3), Dim::Fixed(hw[0]), Dim::Fixed(hw[1])]);
        let x = Self::normalise_input(&mut g, &input);
        let (mut levels, entering) = self.trunk_before(&mut g, &x, hw, end)?;
        let mut names: Vec<&str> = LEVEL_NAMES[..levels.len()].to_vec();
        if end < blocks().len() {
            levels.push(entering);
            names.push(TAIL_INPUT);
        }
        for (level, name) in levels.iter_mut().zip(names) {
            g.node_into("Identity", &[&level.value], name, &[]);
            let dims = [level.channels, level.height, level.width].map(Dim::Fixed);
            g.output(name, &[batch.clone(), dims[0].clone(), dims[1].clone(), dims[2].clone()]);
            level.value = name.to_string();
        }
        Ok((g.finish(doc), levels))
    }
}

#[cfg(test)]
mod tests {
    use super::{blocks, same_padding};

    #[test]
    fn same_padding_puts_the_odd_pixel_at_the_end() {
        assert_eq!(same_padding(224, 3, 2), (0, 1, 112));
        assert_eq!(same_padding(15, 5, 2), (2, 2, 8));
        assert_eq!(same_padding(30, 3, 1), (1, 1, 30));
        assert_eq!(same_padding(7, 5, 1), (2, 2, 7));
    }

    #[test]
    fn trunk_has_sixteen_blocks_ending_four_levels() {
        let all = blocks();
        assert_eq!(all.len(), 16);
        let ends: Vec<_> = all.iter().filter_map(|b| b.ends_level().map(|s| (b.index, b.out_channels, s))).collect();
        assert_eq!(ends, [(2, 24, 4), (4, 40, 8), (10, 112, 16), (15, 320, 32)]);
        assert_eq!(all[0].convs().len(), 2, "the first block has no expansion");
        assert!(all[9].residual() && !all[11].residual() && !all[8].residual());
    }
}
