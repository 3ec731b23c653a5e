//! `interpreter.onnx`: heatmaps `[batch, K, H, W]` → `params` `[batch, P]` (physical, the layout
//! of `SkeletonParams::to_vector`) and `params_normalized` (what the network regresses).

use super::graph::{Attr, Dim, GraphBuilder};
use super::layers::{linear, relu, slice_columns};
use crate::nn::{Interpreter, ParamCodec};

/// Graph input and output names.
pub const INPUT: &str = "heatmaps";
pub const OUTPUT: &str = "params";
pub const OUTPUT_NORMALIZED: &str = "params_normalized";

/// Serializes `model` for heatmaps of `num_keypoints × height × width`.
pub fn interpreter_onnx(
    model: &Interpreter,
    codec: &ParamCodec,
    num_keypoints: usize,
    heatmap_size: [usize; 2],
) -> Vec<u8> {
    let [w, h] = heatmap_size;
    let p = codec.len();
    let k = codec.num_bases;
    let mut g = GraphBuilder::new("inn3d_interpreter");
    let batch = Dim::Symbolic("batch");
    let input = g.input(INPUT, &[batch.clone(), Dim::Fixed(num_keypoints), Dim::Fixed(h), Dim::Fixed(w)]);
    let mut x = match &model.keypoint_encoder {
        // Shared per-keypoint layer: [B, K, H, W] -> [B·K, H·W] -> Gemm, ReLU -> [B, K·F].
        Some(encoder) => {
            let f = encoder.weight.dims()[1];
            let cells = g.constant_i64("per_keypoint_shape", vec![-1, (h * w) as i64]);
            let rows = g.node("Reshape", &[&input, &cells], "per_keypoint", &[]);
            let y = linear(&mut g, &rows, encoder, "keypoint_encoder");
            let y = relu(&mut g, &y);
            let flat = g.constant_i64("features_shape", vec![-1, (num_keypoints * f) as i64]);
            g.node("Reshape", &[&y, &flat], "features", &[])
        }
        None => g.node("Flatten", &[&input], "flat", &[("axis", Attr::Int(1))]),
    };
    for (i, layer) in model.hidden.iter().enumerate() {
        let y = linear(&mut g, &x, layer, &format!("hidden{i}"));
        x = relu(&mut g, &y);
    }
    let out = linear(&mut g, &x, &model.output, "output");
    g.node_into("Identity", &[&out], OUTPUT_NORMALIZED, &[]);

    // Decode (codec.rs): v = o·scale + offset; alpha_k = alpha_0 · a_k for k ≥ 1.
    let scale = g.constant_f32("codec.scale", &[1, p], codec.scale.clone());
    let offset = g.constant_f32("codec.offset", &[1, p], codec.offset.clone());
    let scaled = g.node("Mul", &[&out, &scale], "scaled", &[]);
    let v = g.node("Add", &[&scaled, &offset], "physical", &[]);
    let alpha_0 = slice_columns(&mut g, &v, 0, 1, "alpha_0");
    let a = slice_columns(&mut g, &v, 1, k, "shape_coefficients");
    let alpha_rest = g.node("Mul", &[&a, &alpha_0], "alpha_rest", &[]);
    let rest = slice_columns(&mut g, &v, k, p, "pose");
    g.node_into("Concat", &[&alpha_0, &alpha_rest, &rest], OUTPUT, &[("axis", Attr::Int(1))]);
    g.output(OUTPUT, &[batch.clone(), Dim::Fixed(p)]);
    g.output(OUTPUT_NORMALIZED, &[batch, Dim::Fixed(p)]);
    g.finish("3D-INN interpreter (Wu et al.): heatmaps -> {alpha, sin/cos(elevation, azimuth, roll), T, 1/f}")
}
