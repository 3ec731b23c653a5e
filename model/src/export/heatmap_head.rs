//! `keypoints.onnx` of the estimator on the pretrained backbone: RGB image `[batch, 3, H, W]`
//! in `[0, 1]` → the backbone's nodes (`backbone::efficientnet`) → the heatmap head's
//! (`nn::heatmap_head`) → `heatmaps` `[batch, K, h, w]`, also given as `heatmaps_initial`
//! (there is no separate refinement), so the graph keeps the contract of `keypoint_net.rs`.

use super::graph::{Dim, GraphBuilder};
use super::keypoint_net::{INPUT, OUTPUT, OUTPUT_INITIAL};
use super::layers::{batch_norm, conv, relu, upsample_nearest};
use crate::backbone::EfficientNetLite0;
use crate::error::Result;
use crate::nn::HeatmapHead;

/// model.json's `input.normalization` for this graph.
pub const BACKBONE_NORMALIZATION: &str = "inside the graph: (255 x - 127) / 128, EfficientNet-Lite's";

/// Serializes the backbone followed by `head` for inputs of `input_size` (width, height).
pub fn backbone_keypoints_onnx(
    backbone: &EfficientNetLite0,
    head: &HeatmapHead,
    input_size: [usize; 2],
    num_keypoints: usize,
) -> Result<Vec<u8>> {
    let [iw, ih] = input_size;
    let [h, w] = head.output_hw();
    let mut g = GraphBuilder::new("inn3d_keypoints_backbone");
    let batch = Dim::Symbolic("batch");
    let input = g.input(INPUT, &[batch.clone(), Dim::Fixed(3), Dim::Fixed(ih), Dim::Fixed(iw)]);
    let x = EfficientNetLite0::normalise_input(&mut g, &input);
    let levels = backbone.trunk(&mut g, &x, [ih, iw])?;
    let lateral =
        |g: &mut GraphBuilder, i: usize| conv(g, &levels[i].value, &head.laterals[i], 0, &format!("head.lateral{i}"));
    // As HeatmapHead::forward: the coarser levels on the second level's grid, the blocks there,
    // then up to the finest grid and its level added.
    let coarse_hw = [levels[1].height, levels[1].width];
    let mut coarse = lateral(&mut g, 1);
    for (i, level) in levels.iter().enumerate().skip(2) {
        let y = lateral(&mut g, i);
        let y = upsample_and_crop(
            &mut g,
            &y,
            head.factors()[i] / head.factors()[1],
            [level.height, level.width],
            coarse_hw,
        );
        coarse = g.node("Add", &[&coarse, &y], "coarse", &[]);
    }
    let normed = batch_norm(&mut g, &coarse, &head.norm, "head.norm");
    let mut x = relu(&mut g, &normed);
    for (b, (dw, pw)) in head.depthwise.iter().zip(&head.pointwise).enumerate() {
        let y = conv(&mut g, &x, dw, 1, &format!("head.block{b}.depthwise"));
        let y = conv(&mut g, &y, pw, 0, &format!("head.block{b}.pointwise"));
        let y = relu(&mut g, &y);
        x = g.node("Add", &[&x, &y], "block", &[]);
    }
    let up = upsample_and_crop(&mut g, &x, head.factors()[1], coarse_hw, [h, w]);
    let finest = lateral(&mut g, 0);
    let fine = g.node("Add", &[&up, &finest], "fine", &[]);
    let fine = relu(&mut g, &fine);
    let y = conv(&mut g, &fine, &head.out, 0, "head.out");
    g.node_into("Identity", &[&y], OUTPUT, &[]);
    g.node_into("Identity", &[&y], OUTPUT_INITIAL, &[]);
    let dims = [batch, Dim::Fixed(num_keypoints), Dim::Fixed(h), Dim::Fixed(w)];
    g.output(OUTPUT, &dims);
    g.output(OUTPUT_INITIAL, &dims);
    Ok(g.finish("inn3d keypoint estimator: EfficientNet-Lite0 (ImageNet, frozen) + fully convolutional heatmap head"))
}

/// Nearest upsampling of `x` (grid `from`) by `factor`, cropped to the top-left `to`.
fn upsample_and_crop(g: &mut GraphBuilder, x: &str, factor: usize, from: [usize; 2], to: [usize; 2]) -> String {
    let mut y = x.to_string();
    if factor > 1 {
        y = upsample_nearest(g, &y, factor);
    }
    if [from[0] * factor, from[1] * factor] != to {
        let starts = g.constant_i64("crop_start", vec![0, 0]);
        let ends = g.constant_i64("crop_end", vec![to[0] as i64, to[1] as i64]);
        let axes = g.constant_i64("crop_axes", vec![2, 3]);
        y = g.node("Slice", &[&y, &starts, &ends, &axes], "cropped", &[]);
    }
    y
}
