//! The pretrained backbone's import (issue 18): the EfficientNet-Lite0 weights that
//! `scripts/fetch-backbone` fetched and converted, written into ONNX by `backbone::efficientnet`,
//! classify scikit-image's CC0 coffee photo as espresso, with the ImageNet logits of an
//! independent numpy forward pass (`scripts/backbone/efficientnet_numpy.py`, recorded once in
//! `tests/data/backbone/coffee_224_logits.json`), through both ONNX Runtime and tract.

use std::path::PathBuf;

use inn3d_model::backbone::{DEFAULT_WEIGHTS, EfficientNetLite0, efficientnet::LEVEL_NAMES};
use inn3d_model::infer::{Graph, OrtGraph, TractGraph};

/// ImageNet-1k index of "espresso".
const ESPRESSO: usize = 967;

fn weights() -> EfficientNetLite0 {
    let path = std::env::var_os("INN3D_BACKBONE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(DEFAULT_WEIGHTS));
    EfficientNetLite0::load(&path).unwrap_or_else(|e| panic!("{e} (scripts/test-all fetches it)"))
}

fn fixture() -> (Vec<f32>, Vec<f32>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/backbone");
    let image = image::open(dir.join("coffee_224.png")).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (224, 224));
    let mut chw = vec![0.0f32; 3 * 224 * 224];
    for (x, y, p) in image.enumerate_pixels() {
        for c in 0..3 {
            chw[c * 224 * 224 + y as usize * 224 + x as usize] = p[c] as f32 / 255.0;
        }
    }
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("coffee_224_logits.json")).unwrap()).unwrap();
    let logits = reference["logits"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
    (chw, logits)
}

fn argmax(v: &[f32]) -> usize {
    v.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0
}

#[test]
fn imported_classifier_calls_the_coffee_photo_espresso_with_the_reference_logits() {
    let onnx = weights().classifier_onnx(224).unwrap();
    let (image, reference) = fixture();
    assert_eq!(argmax(&reference), ESPRESSO);
    let graphs: Vec<Box<dyn Graph>> = vec![
        Box::new(OrtGraph::from_bytes(&onnx, 1.into(), "classifier").unwrap()),
        Box::new(TractGraph::from_bytes(onnx.clone()).unwrap()),
    ];
    for mut graph in graphs {
        let mut out = vec![Vec::new()];
        graph.run(&image, 1, &mut out).unwrap();
        let logits = &out[0];
        assert_eq!(argmax(logits), ESPRESSO, "{}", graph.backend());
        let worst = logits.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 2e-3, "{}: logits differ from the numpy reference by up to {worst}", graph.backend());
    }
}

#[test]
fn feature_pyramid_has_strides_4_to_32_and_agrees_between_backends() {
    let (onnx, levels) = weights().features_onnx([160, 120]).unwrap();
    let shapes: Vec<_> = levels.iter().map(|l| (l.channels, l.height, l.width, l.stride)).collect();
    assert_eq!(shapes, [(24, 40, 30, 4), (40, 20, 15, 8), (112, 10, 8, 16), (320, 5, 4, 32)]);
    assert_eq!(levels.iter().map(|l| l.value.as_str()).collect::<Vec<_>>(), LEVEL_NAMES);
    let input: Vec<f32> = (0..2 * 3 * 160 * 120).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
    let mut ort_out = vec![Vec::new(); 4];
    let mut tract_out = vec![Vec::new(); 4];
    OrtGraph::from_bytes(&onnx, 1.into(), "features").unwrap().run(&input, 2, &mut ort_out).unwrap();
    TractGraph::from_bytes(onnx).unwrap().run(&input, 2, &mut tract_out).unwrap();
    for (level, (a, b)) in levels.iter().zip(ort_out.iter().zip(&tract_out)) {
        assert_eq!(a.len(), 2 * level.channels * level.height * level.width);
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "{}: ort and tract differ by {worst}", level.value);
    }
}

/// The exported estimator (backbone + head in one graph) gives the heatmaps of the burn head
/// run on the backbone's feature pyramid, through ONNX Runtime and tract alike.
#[test]
fn exported_estimator_matches_the_burn_head_in_both_backends() {
    use inn3d_model::export::heatmap_head::backbone_keypoints_onnx;
    use inn3d_model::nn::{HeatmapHead, HeatmapHeadConfig, cpu_device, tensor_from, tensor_values};
    let backbone = weights();
    let (features, levels) = backbone.features_onnx([160, 120]).unwrap();
    let device = cpu_device();
    device.seed(9);
    let pyramid: Vec<(usize, usize)> = levels.iter().map(|l| (l.channels, l.stride)).collect();
    let mut head = HeatmapHead::new(&HeatmapHeadConfig { channels: 16, blocks: 2 }, &pyramid, [40, 30], 10, &device);
    // A freshly made head outputs zeros (its output layer starts there): give it weights.
    head.out.weight = burn::module::Param::from_tensor(burn::tensor::Tensor::random(
        head.out.weight.dims(),
        burn::tensor::Distribution::Normal(0.0, 0.5),
        &device,
    ));
    let onnx = backbone_keypoints_onnx(&backbone, &head, [120, 160], 10).unwrap();
    let input: Vec<f32> = (0..2 * 3 * 160 * 120).map(|i| ((i * 104_729) % 1000) as f32 / 1000.0).collect();

    let mut pyramid_values = vec![Vec::new(); 4];
    OrtGraph::from_bytes(&features, 1.into(), "features").unwrap().run(&input, 2, &mut pyramid_values).unwrap();
    let tensors = levels
        .iter()
        .zip(pyramid_values)
        .map(|(l, v)| tensor_from(v, [2, l.channels, l.height, l.width], &device))
        .collect();
    let expected = tensor_values(head.forward(tensors));
    assert!(expected.iter().any(|v| v.abs() > 1e-3));

    let graphs: Vec<Box<dyn Graph>> = vec![
        Box::new(OrtGraph::from_bytes(&onnx, 1.into(), "estimator").unwrap()),
        Box::new(TractGraph::from_bytes(onnx.clone()).unwrap()),
    ];
    for mut graph in graphs {
        assert_eq!(graph.output_names(), ["heatmaps", "heatmaps_initial"]);
        let mut out = vec![Vec::new(); 2];
        graph.run(&input, 2, &mut out).unwrap();
        assert_eq!(out[0], out[1]);
        let worst = out[0].iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "{}: heatmaps differ from burn's by {worst}", graph.backend());
    }
}

/// The backbone's last blocks in burn (what stage 1 fine-tunes) compute what the ONNX trunk
/// computes: the frozen graph's `tail_input` through `BackboneTail` gives the full pyramid's
/// stride-16 and stride-32 levels, from the stride-2 block 11 ("SAME" padding at the end) on; and
/// the tail's weights, put back with `with_tuned`, leave the graph unchanged until they change.
#[test]
fn fine_tunable_tail_in_burn_matches_the_onnx_trunk() {
    use inn3d_model::backbone::efficientnet::TAIL_INPUT;
    use inn3d_model::nn::backbone_tail::BackboneTail;
    use inn3d_model::nn::{cpu_device, tensor_from, tensor_values};
    let backbone = weights();
    let (full, levels) = backbone.features_onnx([160, 120]).unwrap();
    let (frozen, outputs) = backbone.frozen_features_onnx([160, 120], 8).unwrap();
    let names: Vec<_> = outputs.iter().map(|l| (l.value.as_str(), l.channels, l.height, l.width)).collect();
    assert_eq!(names, [(LEVEL_NAMES[0], 24, 40, 30), (LEVEL_NAMES[1], 40, 20, 15), (TAIL_INPUT, 80, 10, 8)]);
    let input: Vec<f32> = (0..2 * 3 * 160 * 120).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
    let mut pyramid = vec![Vec::new(); 4];
    OrtGraph::from_bytes(&full, 1.into(), "features").unwrap().run(&input, 2, &mut pyramid).unwrap();
    let mut frozen_out = vec![Vec::new(); 3];
    OrtGraph::from_bytes(&frozen, 1.into(), "frozen").unwrap().run(&input, 2, &mut frozen_out).unwrap();
    assert_eq!(frozen_out[..2], pyramid[..2]);

    let device = cpu_device();
    let tail = BackboneTail::new(&backbone, 8, [160, 120], &device).unwrap();
    assert_eq!(tail.first_block(), 8);
    let tail_levels = tail.forward(tensor_from(frozen_out[2].clone(), [2, 80, 10, 8], &device));
    assert_eq!(tail_levels.len(), 2);
    for (level, (got, want)) in levels[2..].iter().zip(tail_levels.into_iter().zip(&pyramid[2..])) {
        assert_eq!(got.dims(), [2, level.channels, level.height, level.width]);
        let got = tensor_values(got);
        let worst = got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(worst < 1e-4 * scale.max(1.0), "{}: burn's tail differs from ONNX by {worst}", level.value);
    }

    let mut tuned = tail.folded();
    assert_eq!(tuned.len(), 8 * 3);
    let same = backbone.clone().with_tuned(tuned.clone()).unwrap().features_onnx([160, 120]).unwrap().0;
    assert_eq!(same, full, "the tail's own weights put back change nothing");
    tuned[0].1.bias[0] += 1.0;
    let changed = backbone.clone().with_tuned(tuned.clone()).unwrap().features_onnx([160, 120]).unwrap().0;
    assert_ne!(changed, full);
    tuned[0].1.shape[0] += 1;
    assert!(backbone.clone().with_tuned(tuned).is_err(), "a fine-tuned conv of another shape is refused");
}
