//! `keypoints.onnx`: RGB image `[batch, 3, H, W]` in `[0, 1]` → `heatmaps` `[batch, K, h, w]`
//! (after refinement) and `heatmaps_initial` (before it).

use super::graph::{Attr, Dim, GraphBuilder};
use super::layers::{batch_norm, conv, linear, relu, upsample_nearest};
use crate::nn::keypoint_net::INPUT_EPSILON;
use crate::nn::{KeypointNet, KeypointNetConfig};

pub const INPUT: &str = "image";
pub const OUTPUT: &str = "heatmaps";
pub const OUTPUT_INITIAL: &str = "heatmaps_initial";
pub use crate::contract::model_json::CNN_NORMALIZATION;

/// Serializes `model` (on an inference device: batch norm from its running statistics).
pub fn keypoint_net_onnx(model: &KeypointNet, config: &KeypointNetConfig) -> Vec<u8> {
    let [iw, ih] = config.input_size;
    let [w, h] = config.heatmap_size();
    let k = model.num_keypoints();
    let mut g = GraphBuilder::new("inn3d_keypoints");
    let batch = Dim::Symbolic("batch");
    let input = g.input(INPUT, &[batch.clone(), Dim::Fixed(3), Dim::Fixed(ih), Dim::Fixed(iw)]);

    // Per image and channel: (x - mean) / sqrt(var + eps), as KeypointNet::normalise_input.
    let axes = ("axes", Attr::Ints(vec![2, 3]));
    let mean = g.node("ReduceMean", &[&input], "mean", &[axes.clone(), ("keepdims", Attr::Int(1))]);
    let centred = g.node("Sub", &[&input, &mean], "centred", &[]);
    let sq = g.node("Mul", &[&centred, &centred], "sq", &[]);
    let var = g.node("ReduceMean", &[&sq], "var", &[axes, ("keepdims", Attr::Int(1))]);
    let eps = g.constant_f32("eps", &[1], vec![INPUT_EPSILON]);
    let var_eps = g.node("Add", &[&var, &eps], "var_eps", &[]);
    let std = g.node("Sqrt", &[&var_eps], "std", &[]);
    let mut x = g.node("Div", &[&centred, &std], "normalised", &[]);

    let pool = |g: &mut GraphBuilder, x: &str, op: &str| {
        g.node(op, &[x], op, &[("kernel_shape", Attr::Ints(vec![2, 2])), ("strides", Attr::Ints(vec![2, 2]))])
    };
    let mut sum: Option<String> = None;
    for (s, branch) in model.branches.iter().enumerate() {
        if s > 0 {
            x = pool(&mut g, &x, "AveragePool");
        }
        let mut y = x.clone();
        for (c, layer) in branch.convs.iter().enumerate() {
            let z = conv(&mut g, &y, layer, 2, &format!("scale{s}.conv{c}"));
            let z = relu(&mut g, &z);
            y = pool(&mut g, &z, "MaxPool");
        }
        let z = conv(&mut g, &y, &branch.wide, 4, &format!("scale{s}.wide"));
        let mut y = relu(&mut g, &z);
        if s > 0 {
            y = upsample_nearest(&mut g, &y, 1 << s);
        }
        sum = Some(match sum {
            Some(acc) => g.node("Add", &[&acc, &y], "sum", &[]),
            None => y,
        });
    }
    let mut y = batch_norm(&mut g, &sum.expect("at least one scale"), &model.norm, "norm");
    let last = model.head.len() - 1;
    for (i, layer) in model.head.iter().enumerate() {
        y = conv(&mut g, &y, layer, 0, &format!("head{i}"));
        if i < last {
            y = relu(&mut g, &y);
        }
    }
    g.node_into("Identity", &[&y], OUTPUT_INITIAL, &[]);
    if model.refinement.is_empty() {
        g.node_into("Identity", &[&y], OUTPUT, &[]);
    } else {
        let mut r = g.node("Flatten", &[&y], "flat", &[("axis", Attr::Int(1))]);
        let last = model.refinement.len() - 1;
        for (i, layer) in model.refinement.iter().enumerate() {
            r = linear(&mut g, &r, layer, &format!("refine{i}"));
            if i < last {
                r = relu(&mut g, &r);
            }
        }
        let shape = g.constant_i64("heatmap_shape", vec![-1, k as i64, h as i64, w as i64]);
        if config.refinement_residual {
            let correction = g.node("Reshape", &[&r, &shape], "correction", &[]);
            g.node_into("Add", &[&y, &correction], OUTPUT, &[]);
        } else {
            g.node_into("Reshape", &[&r, &shape], OUTPUT, &[]);
        }
    }
    let dims = [batch, Dim::Fixed(k), Dim::Fixed(h), Dim::Fixed(w)];
    g.output(OUTPUT, &dims);
    g.output(OUTPUT_INITIAL, &dims);
    g.finish("3D-INN keypoint estimator (Wu et al.): multi-scale CNN + bottleneck refinement")
}
