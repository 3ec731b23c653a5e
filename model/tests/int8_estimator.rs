//! The keypoint estimator's int8 graph (`scripts/quantize-estimator`): where this CPU's int8 path
//! is exact (VNNI, or weights that cannot saturate) ONNX Runtime runs it and finds the same
//! keypoints as the float graph; where `int8_estimator: auto` chooses float it runs exactly the
//! float graph. Each test says which path it tested. `int8_without_vnni.rs` runs the same choice
//! as on an AVX2-only CPU.

use std::path::{Path, PathBuf};

use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::heatmap;
use inn3d_model::infer::Backend;
use inn3d_model::infer::cpu::{CpuInt8, Int8Dot};
use inn3d_model::infer::int8::{Int8Mode, Int8Reason};
use inn3d_model::predict::Predictor;
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::synth::SynthConfig;

/// A bundled model that ships an int8 estimator: the table (the bundled chair ships none since
/// the cantilever model, whose int8 graph drifted from its float one: 69 of 80 keypoints within
/// 4 px, 45 of 71 IKEA chairs against 49).
fn int8_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/table")
}

/// Renders the agreement is measured on (64 keypoints of the table).
const RENDERS: usize = 8;

/// Decoded keypoints (input pixels) of the estimator on some renders, and the heatmaps.
fn keypoints_on_renders(predictor: &mut Predictor) -> (Vec<[f64; 2]>, Vec<f32>) {
    let skeleton = predictor.skeleton().clone();
    let renderer = Renderer::new(skeleton, SynthConfig::default(), RenderConfig::default(), 77).unwrap();
    let [width, _] = predictor.input_size();
    let crops: Vec<f32> = (0..RENDERS as u64).flat_map(|i| renderer.render(i).unwrap().network_input(width)).collect();
    let maps = predictor.estimate(&crops, RENDERS).unwrap().heatmaps.to_vec();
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

fn within_4px(a: &[[f64; 2]], b: &[[f64; 2]]) -> usize {
    a.iter().zip(b).filter(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]) <= 4.0).count()
}

#[test]
fn the_int8_graph_finds_the_float_graphs_keypoints_where_this_cpu_keeps_it_exact() {
    let json = ModelJson::read(&int8_model().join(MODEL_JSON)).unwrap();
    let quantized = json.graphs.keypoints.as_ref().unwrap().int8.clone().expect("models/table ships an int8 estimator");
    let cpu = CpuInt8::detect();
    let exact_here = cpu.dot != Int8Dot::Saturating || quantized.scheme.survives_saturation();
    let mut int8 = Predictor::load_with(&int8_model(), Backend::Ort, 1, Int8Mode::On).unwrap();
    let mut float = Predictor::load_with(&int8_model(), Backend::Ort, 1, Int8Mode::Off).unwrap();
    assert!(int8.estimator_int8() && !float.estimator_int8());
    let ((a, maps_a), (b, maps_b)) = (keypoints_on_renders(&mut int8), keypoints_on_renders(&mut float));
    assert_ne!(maps_a, maps_b, "two different graphs ran");
    let close = within_4px(&a, &b);
    if exact_here {
        // PCK@0.1 of the 160-pixel input is 16 px; an int8 path without saturation agrees
        // far closer on most points.
        println!(
            "tested: the int8 path ({:?} weights on {}): {close} of {} keypoints within 4 px",
            quantized.scheme,
            cpu.dot,
            a.len()
        );
        assert!(close * 10 >= a.len() * 9, "{close} of {} keypoints within 4 px on {}", a.len(), cpu.summary());
    } else {
        // 8-bit weights on x86 without VNNI saturate: `auto` must not run them.
        println!("tested: the float fallback ({:?} weights saturate on {})", quantized.scheme, cpu.summary());
        let auto = Predictor::load_with(&int8_model(), Backend::Ort, 1, Int8Mode::Auto).unwrap();
        assert_eq!(auto.estimator_choice().reason, Int8Reason::Saturates);
    }
}

#[test]
fn auto_runs_int8_only_where_it_is_safe_and_faster_and_else_exactly_the_float_graph() {
    let mut auto = Predictor::load_with(&int8_model(), Backend::Ort, 1, Int8Mode::Auto).unwrap();
    let choice = auto.estimator_choice();
    println!("tested: auto chose {} on {}: {}", choice.graph_name(), CpuInt8::detect().summary(), choice.reason);
    if choice.int8 {
        assert!(matches!(choice.reason, Int8Reason::Faster { int8_ms, float_ms } if int8_ms < float_ms));
    } else {
        let mut float = Predictor::load_with(&int8_model(), Backend::Ort, 1, Int8Mode::Off).unwrap();
        assert_eq!(
            keypoints_on_renders(&mut auto).1,
            keypoints_on_renders(&mut float).1,
            "auto's fallback is the float graph"
        );
    }
}

#[test]
fn tract_and_a_stale_int8_graph_run_the_float_graph() {
    let on_tract = Predictor::load_with(&int8_model(), Backend::Tract, 1, Int8Mode::On).unwrap();
    assert!(!on_tract.estimator_int8());
    assert_eq!(on_tract.estimator_choice().reason, Int8Reason::NotOnOnnxRuntime);
    // A model whose float graph changed after quantization (here: model.json says another).
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(int8_model()).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dir.path().join(path.file_name().unwrap())).unwrap();
    }
    let mut json = ModelJson::read(&dir.path().join(MODEL_JSON)).unwrap();
    json.graphs.keypoints.as_mut().unwrap().int8.as_mut().unwrap().source_sha256 = "0".repeat(64);
    json.write(&dir.path().join(MODEL_JSON)).unwrap();
    let stale = Predictor::load_with(dir.path(), Backend::Ort, 1, Int8Mode::On).unwrap();
    assert!(!stale.estimator_int8());
    assert_eq!(stale.estimator_choice().reason, Int8Reason::Stale);
}
