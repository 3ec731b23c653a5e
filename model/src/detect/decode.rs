//! One output level of a GFL-head detector (NanoDet) as candidate boxes: per cell, a sigmoid
//! score per class, and per box side a distribution over distances 0..bins-1 (in strides) whose
//! expectation after a softmax is the distance from the cell centre (Li et al., "Generalized
//! Focal Loss", 2020). Written by hand: no crate decodes this head.

use super::spec::{DetectorSpec, Level};

/// A box before suppression, in input pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub class: usize,
    pub score: f32,
    /// x0, y0, x1, y1.
    pub corners: [f32; 4],
}

/// One level's outputs of one image.
pub struct LevelOutputs<'a> {
    /// cells × classes.
    pub scores: &'a [f32],
    /// cells × 4 sides × bins.
    pub boxes: &'a [f32],
}

/// Appends the level's candidates of a wanted class scoring at least `threshold`.
pub fn decode_level(
    spec: &DetectorSpec,
    level: &Level,
    outputs: LevelOutputs<'_>,
    threshold: f64,
    wanted: &[bool],
    out: &mut Vec<Candidate>,
) {
    let (cols, _) = spec.grid(level);
    let classes = spec.classes.len();
    let bins = spec.box_bins;
    let stride = level.stride as f32;
    for (cell, scores) in outputs.scores.chunks_exact(classes).enumerate() {
        let mut sides = None;
        for (class, &score) in scores.iter().enumerate() {
            if !(score as f64 >= threshold && wanted[class]) {
                continue;
            }
            let [l, t, r, b] = *sides.get_or_insert_with(|| {
                let logits = &outputs.boxes[cell * 4 * bins..(cell + 1) * 4 * bins];
                let mut d = [0.0f32; 4];
                for (side, logits) in logits.chunks_exact(bins).enumerate() {
                    d[side] = expected_bin(logits) * stride;
                }
                d
            });
            let cx = ((cell % cols) as f32 + spec.centre_offset as f32) * stride;
            let cy = ((cell / cols) as f32 + spec.centre_offset as f32) * stride;
            out.push(Candidate { class, score, corners: [cx - l, cy - t, cx + r, cy + b] });
        }
    }
}

/// The expectation of the bin index under the softmax of `logits`.
fn expected_bin(logits: &[f32]) -> f32 {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let (mut sum, mut weighted) = (0.0f32, 0.0f32);
    for (i, &v) in logits.iter().enumerate() {
        let e = (v - max).exp();
        sum += e;
        weighted += e * i as f32;
    }
    weighted / sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::spec::InputSpec;

    fn spec() -> DetectorSpec {
        DetectorSpec {
            format: "inn3d-detector".into(),
            format_version: 1,
            network: "test".into(),
            file: "x.onnx".into(),
            input: InputSpec {
                name: "x".into(),
                size: [32, 16],
                channels: "BGR".into(),
                mean: [0.0; 3],
                std: [1.0; 3],
            },
            levels: vec![Level { stride: 8, scores: "s".into(), boxes: "b".into() }],
            box_bins: 3,
            centre_offset: 0.5,
            classes: vec!["chair".into(), "couch".into()],
            provenance: serde_json::Value::Null,
        }
    }

    #[test]
    fn a_confident_cell_gives_its_box_about_the_cell_centre() {
        let spec = spec();
        // 4 x 2 cells; cell 5 (column 1, row 1) is a chair at 0.9.
        let mut scores = vec![0.0f32; 8 * 2];
        scores[5 * 2] = 0.9;
        let mut boxes = vec![0.0f32; 8 * 4 * 3];
        // Side distributions peaked hard on bins 1 (left), 0 (top), 2 (right), 1 (bottom).
        for (side, bin) in [1usize, 0, 2, 1].iter().enumerate() {
            boxes[5 * 12 + side * 3 + bin] = 50.0;
        }
        let mut out = Vec::new();
        let level = &spec.levels[0];
        decode_level(&spec, level, LevelOutputs { scores: &scores, boxes: &boxes }, 0.5, &[true, true], &mut out);
        assert_eq!(out.len(), 1);
        let c = out[0];
        assert_eq!((c.class, c.score), (0, 0.9));
        // Centre (1.5, 1.5) strides = (12, 12) px; distances 8, 0, 16, 8 px.
        let expected = [4.0, 12.0, 28.0, 20.0];
        for (got, want) in c.corners.iter().zip(expected) {
            assert!((got - want).abs() < 1e-3, "{:?}", c.corners);
        }
        let mut none = Vec::new();
        decode_level(&spec, level, LevelOutputs { scores: &scores, boxes: &boxes }, 0.5, &[false, true], &mut none);
        assert!(none.is_empty(), "a class not wanted is not decoded");
    }

    #[test]
    fn the_expected_bin_of_equal_logits_is_the_middle() {
        assert!((expected_bin(&[0.0, 0.0, 0.0]) - 1.0).abs() < 1e-6);
    }
}
