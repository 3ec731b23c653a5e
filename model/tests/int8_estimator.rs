//! The keypoint estimator's int8 graph (`scripts/quantize-estimator`): ONNX Runtime runs it in
//! place of the float graph and finds the same keypoints; tract, a stale int8 graph or
//! `int8 = false` run the float graph.

use std::path::{Path, PathBuf};

use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::infer::Backend;
use inn3d_model::predict::Predictor;
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::synth::{SynthConfig, heatmap};

/// The bundled chair, which ships an int8 estimator.
fn chair_photo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair_photo")
}

/// Decoded keypoints (input pixels) of the estimator on some renders, and the heatmaps.
fn keypoints_on_renders(predictor: &mut Predictor) -> (Vec<[f64; 2]>, Vec<f32>) {
    let skeleton = predictor.skeleton().clone();
    let renderer = Renderer::new(skeleton, SynthConfig::default(), RenderConfig::default(), 77).unwrap();
    let [width, _] = predictor.input_size();
    let crops: Vec<f32> = (0..4).flat_map(|i| renderer.render(i).unwrap().network_input(width)).collect();
    let maps = predictor.estimate(&crops, 4).unwrap().heatmaps.to_vec();
    let geometry = predictor.interpreter.geometry();
    let k = predictor.skeleton().num_keypoints();
    let sigma = predictor.model().heatmap.sigma;
    let points = maps
        .chunks(k * geometry.cells())
        .flat_map(|one| {
            let (x, _) = heatmap::decode(one, k, &geometry, sigma);
            x.column_iter().map(|c| [c[0], c[1]]).collect::<Vec<_>>()
        })
        .collect();
    (points, maps)
}

#[test]
fn onnx_runtime_runs_the_int8_graph_and_finds_the_same_keypoints() {
    let json = ModelJson::read(&chair_photo().join(MODEL_JSON)).unwrap();
    assert!(json.graphs.keypoints.as_ref().unwrap().int8.is_some(), "models/chair_photo ships an int8 estimator");
    let mut int8 = Predictor::load_with(&chair_photo(), Backend::Ort, 1, true).unwrap();
    let mut float = Predictor::load_with(&chair_photo(), Backend::Ort, 1, false).unwrap();
    assert!(int8.estimator_int8() && !float.estimator_int8());
    let ((a, maps_a), (b, maps_b)) = (keypoints_on_renders(&mut int8), keypoints_on_renders(&mut float));
    assert_ne!(maps_a, maps_b, "two different graphs ran");
    // PCK@0.1 of the chair's 160-pixel input is 16 px; the two agree far closer on most points.
    let close = a.iter().zip(&b).filter(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]) <= 4.0).count();
    assert!(close * 10 >= a.len() * 9, "{close} of {} keypoints within 4 px", a.len());
}

#[test]
fn tract_and_a_stale_int8_graph_run_the_float_graph() {
    assert!(!Predictor::load_with(&chair_photo(), Backend::Tract, 1, true).unwrap().estimator_int8());
    // A model whose float graph changed after quantization (here: model.json says another).
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(chair_photo()).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dir.path().join(path.file_name().unwrap())).unwrap();
    }
    let mut json = ModelJson::read(&dir.path().join(MODEL_JSON)).unwrap();
    json.graphs.keypoints.as_mut().unwrap().int8.as_mut().unwrap().source_sha256 = "0".repeat(64);
    json.write(&dir.path().join(MODEL_JSON)).unwrap();
    assert!(!Predictor::load_with(dir.path(), Backend::Ort, 1, true).unwrap().estimator_int8());
}
