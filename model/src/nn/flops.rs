//! Multiply–add counts of the two networks (reported as FLOPs = 2 · MACs), so benchmarks can say
//! how close inference comes to the machine's arithmetic limit.

use super::config::{InterpreterConfig, KeypointNetConfig};

/// FLOPs of one interpreter forward pass over `num_keypoints` heatmaps of `cells` values.
pub fn interpreter_flops(config: &InterpreterConfig, num_keypoints: usize, cells: usize, num_params: usize) -> u64 {
    let mut macs = 0u64;
    let mut width = num_keypoints * cells;
    if config.keypoint_features > 0 {
        macs += (num_keypoints * cells * config.keypoint_features) as u64;
        width = num_keypoints * config.keypoint_features;
    }
    for &w in config.hidden.iter().chain(std::iter::once(&num_params)) {
        macs += (width * w) as u64;
        width = w;
    }
    2 * macs
}

/// FLOPs of one keypoint-estimator forward pass (convolutions, head and refinement).
pub fn keypoint_net_flops(config: &KeypointNetConfig, num_keypoints: usize) -> u64 {
    let [w, h] = config.input_size;
    let mut macs = 0u64;
    for s in 0..config.scales {
        let (mut sw, mut sh) = (w >> s, h >> s);
        let mut channels = 3;
        for &c in &config.conv_channels {
            macs += (sw * sh * 25 * channels * c) as u64;
            channels = c;
            sw /= 2;
            sh /= 2;
        }
        macs += (sw * sh * 81 * channels * config.wide_channels) as u64;
    }
    let [hw, hh] = config.heatmap_size();
    let cells = hw * hh;
    let [h0, h1] = config.head_channels;
    macs += (cells * (config.wide_channels * h0 + h0 * h1 + h1 * num_keypoints)) as u64;
    let values = num_keypoints * cells;
    let mut width = values;
    if !config.refinement.is_empty() {
        for &r in config.refinement.iter().chain(std::iter::once(&values)) {
            macs += (width * r) as u64;
            width = r;
        }
    }
    2 * macs
}
