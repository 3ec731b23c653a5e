//! burn layers written as ONNX nodes, from their trained weights.

use burn::nn::conv::Conv2d;
use burn::nn::{BatchNorm, Linear};
use burn::prelude::*;

use super::graph::{Attr, GraphBuilder};
use crate::nn::tensor_values;

fn values<const D: usize>(t: Tensor<D>) -> (Vec<usize>, Vec<f32>) {
    let dims = t.dims().to_vec();
    (dims, tensor_values(t))
}

/// `[x, weight, bias?]` as node inputs, the parameters written as constants.
fn weighted_inputs<const D: usize>(
    g: &mut GraphBuilder,
    x: &str,
    weight: Tensor<D>,
    bias: Option<Tensor<1>>,
    name: &str,
) -> Vec<String> {
    let (wd, w) = values(weight);
    let mut inputs = vec![x.to_string(), g.constant_f32(&format!("{name}.weight"), &wd, w)];
    if let Some(bias) = bias {
        let (bd, b) = values(bias);
        inputs.push(g.constant_f32(&format!("{name}.bias"), &bd, b));
    }
    inputs
}

/// `Gemm(x, W, b)`: burn stores `W` as `[in, out]`, which is Gemm's `B` without transposition.
pub fn linear(g: &mut GraphBuilder, x: &str, layer: &Linear, name: &str) -> String {
    let inputs = weighted_inputs(g, x, layer.weight.val(), layer.bias.as_ref().map(|b| b.val()), name);
    let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
    g.node("Gemm", &refs, name, &[])
}

/// `Conv` with symmetric zero padding `pad` (burn's `Same` for odd kernels), stride 1 and the
/// layer's groups (depthwise when there are as many as channels).
pub fn conv(g: &mut GraphBuilder, x: &str, layer: &Conv2d, pad: usize, name: &str) -> String {
    let [_, _, kh, kw] = layer.weight.dims();
    let kernel = [kh as i64, kw as i64];
    let inputs = weighted_inputs(g, x, layer.weight.val(), layer.bias.as_ref().map(|b| b.val()), name);
    let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
    let p = pad as i64;
    g.node(
        "Conv",
        &refs,
        name,
        &[
            ("kernel_shape", Attr::Ints(kernel.to_vec())),
            ("pads", Attr::Ints(vec![p, p, p, p])),
            ("strides", Attr::Ints(vec![1, 1])),
            ("group", Attr::Int(layer.groups as i64)),
        ],
    )
}

/// Inference-mode batch norm from the running statistics.
pub fn batch_norm(g: &mut GraphBuilder, x: &str, layer: &BatchNorm, name: &str) -> String {
    let mut inputs = vec![x.to_string()];
    for (part, t) in [
        ("gamma", layer.gamma.val()),
        ("beta", layer.beta.val()),
        ("mean", layer.running_mean.value()),
        ("var", layer.running_var.value()),
    ] {
        let (d, v) = values(t);
        inputs.push(g.constant_f32(&format!("{name}.{part}"), &d, v));
    }
    let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
    g.node("BatchNormalization", &refs, name, &[("epsilon", Attr::Float(layer.epsilon as f32))])
}

pub fn relu(g: &mut GraphBuilder, x: &str) -> String {
    g.node("Relu", &[x], "relu", &[])
}

/// `Slice(x, [start], [end], axes = [1])`.
pub fn slice_columns(g: &mut GraphBuilder, x: &str, start: usize, end: usize, name: &str) -> String {
    let s = g.constant_i64("start", vec![start as i64]);
    let e = g.constant_i64("end", vec![end as i64]);
    let a = g.constant_i64("axes", vec![1]);
    g.node("Slice", &[x, &s, &e, &a], name, &[])
}

/// Nearest-neighbour upsampling by an integer `factor` (`Resize`, `nearest`, `asymmetric`,
/// `floor`: each cell repeated `factor`², as burn's nearest interpolation and
/// `nn::heatmap_head`'s upsampling do).
pub fn upsample_nearest(g: &mut GraphBuilder, x: &str, factor: usize) -> String {
    let f = factor as f32;
    let scales = g.constant_f32("upsample_scales", &[4], vec![1.0, 1.0, f, f]);
    g.node(
        "Resize",
        &[x, "", &scales],
        "upsampled",
        &[
            ("mode", Attr::Str("nearest")),
            ("coordinate_transformation_mode", Attr::Str("asymmetric")),
            ("nearest_mode", Attr::Str("floor")),
        ],
    )
}
