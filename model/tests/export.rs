//! ONNX export round trips: the hand-built graphs pass `onnx.checker` (Python, from the `.venv`
//! that scripts/test-all makes) and their outputs match the burn forward pass through ONNX
//! Runtime and through tract; the two backends agree with each other at batch 1, 4 and 16.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use inn3d_model::contract::{INTERPRETER_FILE, KEYPOINTS_FILE, MODEL_JSON, ModelJson};
use inn3d_model::export::ModelExport;
use inn3d_model::infer::{self, Backend, Graph};
use inn3d_model::nn::{
    Interpreter, KeypointNet, NetworkConfig, ParamCodec, ParamDecoder, cpu_device, cpu_training_device, tensor_from,
    tensor_values,
};
use inn3d_model::skeleton::Skeleton;

fn python() -> PathBuf {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python3");
    assert!(
        py.exists(),
        "{} is missing: scripts/test-all creates it (python3 -m venv .venv; pip install -r requirements-dev.txt)",
        py.display()
    );
    py
}

fn onnx_check(path: &Path) {
    let out = std::process::Command::new(python())
        .args([
            "-c",
            "import onnx, sys; m = onnx.load(sys.argv[1]); onnx.checker.check_model(m, full_check=True); print('ok')",
        ])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "onnx.checker rejected {}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
}

fn small_config() -> NetworkConfig {
    let mut c = NetworkConfig::builtin("chair").unwrap();
    c.keypoints.input_size = [64, 48];
    c.keypoints.conv_channels = vec![4, 6, 8];
    c.keypoints.wide_channels = 8;
    c.keypoints.head_channels = [8, 6];
    c.keypoints.refinement = vec![32, 16, 32];
    c.interpreter.hidden = vec![64, 32, 16];
    c.interpreter.keypoint_features = 8;
    c
}

/// Deterministic pseudo-random values in [0, 1).
fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(40_503)) >> 8) as f32
                / (1u32 << 24) as f32
        })
        .collect()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// A keypoint net whose batch-norm running statistics are not the identity (a few training
/// forward passes), moved to the inference device.
fn trained_looking_keypoint_net(config: &NetworkConfig, k: usize) -> KeypointNet {
    let device = cpu_training_device();
    device.seed(5);
    let net = KeypointNet::new(&config.keypoints, k, &device);
    let [w, h] = config.keypoints.input_size;
    for seed in 0..3 {
        let _ = net.forward(tensor_from(values(2 * 3 * h * w, seed), [2, 3, h, w], &device));
    }
    net.valid()
}

/// Exports into a fresh temporary directory.
fn export(
    skeleton: &Skeleton,
    network: &NetworkConfig,
    interpreter: &Interpreter,
    keypoint_net: Option<&KeypointNet>,
) -> tempfile::TempDir {
    let dir = tempfile::Builder::new().prefix("inn3d-export").tempdir().unwrap();
    let export = ModelExport {
        skeleton,
        network,
        interpreter,
        keypoint_net,
        heatmap_sigma: 1.0,
        training: serde_json::Value::Null,
        metrics: serde_json::Value::Null,
    };
    export.write(dir.path()).unwrap();
    dir
}

fn run(graph: &mut dyn Graph, input: &[f32], batch: usize) -> Vec<Vec<f32>> {
    let mut out = vec![Vec::new(); graph.output_names().len()];
    graph.run(input, batch, &mut out).unwrap();
    out
}

#[test]
fn interpreter_export_passes_the_checker_and_matches_burn_through_ort_and_tract() {
    let skeleton = Skeleton::builtin("chair").unwrap();
    let config = small_config();
    let device = cpu_device();
    device.seed(1);
    let codec = ParamCodec::new(&skeleton);
    let [w, h] = config.keypoints.heatmap_size();
    let k = skeleton.num_keypoints();
    let model = Interpreter::new(&config.interpreter, k, w * h, codec.len(), &device);
    let dir = export(&skeleton, &config, &model, None);
    onnx_check(&dir.path().join(INTERPRETER_FILE));
    let contract = ModelJson::read(&dir.path().join(MODEL_JSON)).unwrap();
    assert_eq!(contract.keypoint_names, skeleton.keypoint_names);
    assert_eq!(contract.parameters.layout.len(), codec.len());
    assert!(contract.graphs.keypoints.is_none());

    let batch = 3;
    let input = values(batch * k * h * w, 9);
    let normalised = model.forward(tensor_from(input.clone(), [batch, k, h, w], &device));
    let physical = tensor_values(ParamDecoder::new(&codec, &device).forward(normalised.clone()));
    let normalised = tensor_values(normalised);
    for backend in [Backend::Ort, Backend::Tract] {
        let mut graph = infer::load(&dir.path().join(INTERPRETER_FILE), backend, 1).unwrap();
        assert_eq!(graph.output_names(), ["params", "params_normalized"]);
        let out = run(graph.as_mut(), &input, batch);
        let scale = physical.iter().fold(1f32, |m, v| m.max(v.abs()));
        assert!(
            max_abs_diff(&out[1], &normalised) < 1e-4,
            "{}: normalised {}",
            graph.backend(),
            max_abs_diff(&out[1], &normalised)
        );
        assert!(
            max_abs_diff(&out[0], &physical) < 1e-4 * scale,
            "{}: physical {}",
            graph.backend(),
            max_abs_diff(&out[0], &physical)
        );
    }
}

#[test]
fn keypoint_net_export_passes_the_checker_and_matches_burn_through_ort_and_tract() {
    for residual in [false, true] {
        let mut config = small_config();
        config.keypoints.refinement_residual = residual;
        keypoint_net_export_matches_burn(config);
    }
}

fn keypoint_net_export_matches_burn(config: NetworkConfig) {
    let skeleton = Skeleton::builtin("chair").unwrap();
    let k = skeleton.num_keypoints();
    let mut net = trained_looking_keypoint_net(&config, k);
    let device = cpu_device();
    if config.keypoints.refinement_residual {
        // A correction that is not zero, so the graph's Add is checked against burn's.
        let last = net.refinement.last_mut().unwrap();
        let [rows, cols] = last.weight.dims();
        let w: Vec<f32> = values(rows * cols, 8).iter().map(|v| 0.1 * (v - 0.5)).collect();
        last.weight = burn::module::Param::from_tensor(tensor_from(w, [rows, cols], &device));
    }
    let codec = ParamCodec::new(&skeleton);
    let [hw, hh] = config.keypoints.heatmap_size();
    let interpreter = Interpreter::new(&config.interpreter, k, hw * hh, codec.len(), &device);
    let dir = export(&skeleton, &config, &interpreter, Some(&net));
    let path = dir.path().join(KEYPOINTS_FILE);
    onnx_check(&path);
    let [w, h] = config.keypoints.input_size;
    let batch = 2;
    let image = values(batch * 3 * h * w, 4);
    let out = net.forward(tensor_from(image.clone(), [batch, 3, h, w], &device));
    let (refined, initial) = (tensor_values(out.refined), tensor_values(out.initial));
    for backend in [Backend::Ort, Backend::Tract] {
        let mut graph = infer::load(&path, backend, 1).unwrap();
        assert_eq!(graph.output_names(), ["heatmaps", "heatmaps_initial"]);
        let got = run(graph.as_mut(), &image, batch);
        assert!(
            max_abs_diff(&got[0], &refined) < 1e-4,
            "{} refined: {}",
            graph.backend(),
            max_abs_diff(&got[0], &refined)
        );
        assert!(
            max_abs_diff(&got[1], &initial) < 1e-4,
            "{} initial: {}",
            graph.backend(),
            max_abs_diff(&got[1], &initial)
        );
    }
}

#[test]
fn ort_and_tract_agree_at_batch_1_4_and_16_and_reject_bad_input() {
    let skeleton = Skeleton::builtin("car").unwrap();
    let mut config = small_config();
    config.category = "car".into();
    // The paper's plain fully connected first layer (no shared per-keypoint encoder).
    config.interpreter.keypoint_features = 0;
    let device = cpu_device();
    device.seed(2);
    let codec = ParamCodec::new(&skeleton);
    let [w, h] = config.keypoints.heatmap_size();
    let k = skeleton.num_keypoints();
    let model = Interpreter::new(&config.interpreter, k, w * h, codec.len(), &device);
    let dir = export(&skeleton, &config, &model, None);
    let path = dir.path().join(INTERPRETER_FILE);
    let mut ort = infer::load(&path, Backend::Ort, 1).unwrap();
    let mut tract = infer::load(&path, Backend::Tract, 1).unwrap();
    assert_eq!((ort.backend(), tract.backend()), ("ort", "tract"));
    for batch in [1, 4, 16] {
        let input = values(batch * k * h * w, batch as u32);
        let (a, b) = (run(ort.as_mut(), &input, batch), run(tract.as_mut(), &input, batch));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.len(), batch * codec.len());
            let scale = x.iter().fold(1f32, |m, v| m.max(v.abs()));
            assert!(max_abs_diff(x, y) < 1e-5 * scale, "batch {batch}: {}", max_abs_diff(x, y));
        }
    }
    let mut out = vec![Vec::new(); 2];
    for graph in [&mut ort, &mut tract] {
        let err = graph.run(&[0.0; 5], 1, &mut out).unwrap_err();
        assert!(err.to_string().contains("expected batch 1"), "{err}");
    }
    let missing = infer::load(&dir.path().join("missing.onnx"), Backend::Tract, 1);
    assert!(missing.is_err());
}

/// The shipped chair model run from Python with only onnxruntime and model.json
/// (`examples/python/interpreter_onnxruntime.py`) gives the skeletons the Rust side computes.
#[test]
fn the_model_contract_is_enough_to_run_a_shipped_model_from_python() {
    use inn3d_model::camera::{self, SkeletonParams};
    use inn3d_model::synth::{Generator, SynthConfig, SynthTensors, write_safetensors};

    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model_dir = root.join("models/chair");
    let skeleton = Skeleton::builtin("chair").unwrap();
    let generator = Generator::new(skeleton.clone(), SynthConfig::default(), 11).unwrap();
    let samples: Vec<_> = (0..8).map(|i| generator.sample(i).unwrap()).collect();
    let dir = tempfile::tempdir().unwrap();
    let g = generator.geometry();
    let tensors = SynthTensors::from_samples("chair", 11, &generator.config, [g.width, g.height], &samples);
    write_safetensors(&tensors, &dir.path().join("h.safetensors")).unwrap();
    let out = std::process::Command::new(python())
        .arg(root.join("examples/python/interpreter_onnxruntime.py"))
        .arg(&model_dir)
        .arg(dir.path().join("h.safetensors"))
        .arg(dir.path().join("out.json"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let py: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out.json")).unwrap()).unwrap();

    let mut graph = infer::load(&model_dir.join(INTERPRETER_FILE), Backend::Tract, 1).unwrap();
    let input: Vec<f32> = samples.iter().flat_map(|s| s.heatmaps.clone()).collect();
    let outputs = run(graph.as_mut(), &input, samples.len());
    let p = graph.output_values()[0];
    let [w, h] = skeleton.image_size;
    for (i, params) in outputs[0].chunks(p).enumerate() {
        let v: Vec<f64> = params.iter().map(|&x| x as f64).collect();
        let sp = SkeletonParams::from_vector(skeleton.num_bases(), &v).unwrap();
        let y = skeleton.shape(sp.alpha.as_slice()).unwrap();
        let x = camera::project(&skeleton, &sp).unwrap();
        let sample = &py["samples"][i];
        for kp in 0..skeleton.num_keypoints() {
            for axis in 0..3 {
                let got = sample["keypoints_3d"][axis][kp].as_f64().unwrap();
                assert!((got - y[(axis, kp)]).abs() < 1e-3 * y.abs().max(), "3D kp {kp}: {got} vs {}", y[(axis, kp)]);
            }
            let centre = [w as f64 / 2.0, h as f64 / 2.0];
            for axis in 0..2 {
                let got = sample["keypoints_2d"][axis][kp].as_f64().unwrap();
                assert!((got - (x[(axis, kp)] + centre[axis])).abs() < 1e-2, "2D kp {kp}: {got}");
            }
        }
        // And it is a trained model: close to the ground truth on clean heatmaps.
        let rmse = inn3d_model::metrics::keypoint_rmse(&y, &samples[i].keypoints_3d);
        assert!(rmse < 0.15, "sample {i}: 3D RMSE {rmse}");
    }
}

/// The limits on what the repository ships (issues 18, 19: raised from issue 4's 15 and 60 MB):
/// each model directory at most 25 MB, all of them at most 100 MB; a model.json that says
/// `float16` has float16 weights in its graphs.
#[test]
fn shipped_models_fit_the_size_limits_and_say_how_their_weights_are_stored() {
    use inn3d_model::export::onnx::{ModelProto, tensor_proto::DataType};
    use prost::Message;

    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut total = 0u64;
    for entry in std::fs::read_dir(&models).unwrap() {
        let dir = entry.unwrap().path();
        let Ok(json) = ModelJson::read(&dir.join(MODEL_JSON)) else { continue };
        let size: u64 = std::fs::read_dir(&dir).unwrap().map(|f| f.unwrap().metadata().unwrap().len()).sum();
        assert!(size <= 25_000_000, "{}: {size} bytes", dir.display());
        total += size;
        let graphs = std::iter::once(&json.graphs.interpreter)
            .chain(&json.graphs.keypoints)
            .chain(&json.graphs.labels_interpreter);
        for g in graphs {
            let model = ModelProto::decode(std::fs::read(dir.join(&g.file)).unwrap().as_slice()).unwrap();
            let half = model.graph.unwrap().initializer.iter().any(|t| t.data_type == Some(DataType::Float16 as i32));
            assert_eq!(half, json.weights == "float16", "{}/{}: weights {:?}", dir.display(), g.file, json.weights);
        }
    }
    assert!(total <= 100_000_000, "all models: {total} bytes");
}

#[test]
fn an_exported_interpreter_imports_back_into_burn_in_float32_and_float16() {
    let skeleton = Skeleton::builtin("chair").unwrap();
    let config = small_config();
    let device = cpu_device();
    device.seed(3);
    let codec = ParamCodec::new(&skeleton);
    let [w, h] = config.keypoints.heatmap_size();
    let k = skeleton.num_keypoints();
    let model = Interpreter::new(&config.interpreter, k, w * h, codec.len(), &device);
    let bytes = inn3d_model::export::interpreter_onnx(&model, &codec, k, [w, h]);
    let input = values(2 * k * h * w, 4);
    let forward = |m: &Interpreter| tensor_values(m.forward(tensor_from(input.clone(), [2, k, h, w], &device)));
    let expected = forward(&model);
    let import = |b: &[u8]| {
        inn3d_model::export::import::interpreter_from_onnx(b, &config.interpreter, k, w * h, codec.len(), &device)
    };
    assert_eq!(forward(&import(&bytes).unwrap()), expected, "float32 weights come back exactly");
    let (half, report) = inn3d_model::export::fp16::weights_to_fp16(&bytes).unwrap();
    assert!(report.converted > 0);
    let d = max_abs_diff(&forward(&import(&half).unwrap()), &expected);
    assert!(d > 0.0 && d < 1e-2, "float16 weights are rounded, not lost: {d}");
    // Another shape is refused by name.
    let mut wider = config.interpreter.clone();
    wider.hidden[0] += 1;
    let err = inn3d_model::export::import::interpreter_from_onnx(&bytes, &wider, k, w * h, codec.len(), &device)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("hidden0.weight"), "{err}");
}

#[test]
fn a_keypoint_estimator_warm_starts_from_another_estimators_onnx() {
    use inn3d_model::export::import::keypoint_net_warm_start;
    let config = small_config();
    let device = cpu_device();
    let source = trained_looking_keypoint_net(&config, 10);
    let bytes = inn3d_model::export::keypoint_net_onnx(&source, &config.keypoints);
    let [w, h] = config.keypoints.input_size;
    let image = values(2 * 3 * h * w, 9);
    let forward = |m: &KeypointNet| {
        let out = m.forward(tensor_from(image.clone(), [2, 3, h, w], &device));
        (tensor_values(out.initial), tensor_values(out.refined))
    };

    // Same category and shapes: the trunk, the head and the refinement come over, batch-norm
    // statistics included, so both outputs are the source's (one estimator continued).
    device.seed(77);
    let mut same = KeypointNet::new(&config.keypoints, 10, &device);
    assert_ne!(forward(&same).0, forward(&source).0);
    let copied = keypoint_net_warm_start(&bytes, &mut same, &device).unwrap();
    let refinement = config.keypoints.refinement.len() + 1;
    assert_eq!(copied.len(), 2 * 4 + 1 + 3 + refinement, "{copied:?}");
    assert_eq!(forward(&same), forward(&source));

    // The same shapes with a residual refinement: a replacing one is not copied into it.
    let mut residual_config = config.keypoints.clone();
    residual_config.refinement_residual = true;
    let mut residual = KeypointNet::new(&residual_config, 10, &device);
    let copied = keypoint_net_warm_start(&bytes, &mut residual, &device).unwrap();
    assert_eq!(copied.len(), 2 * 4 + 1 + 3, "{copied:?}");
    assert_eq!(forward(&residual).0, forward(&source).0);
    assert_ne!(forward(&residual).1, forward(&source).1);

    // Another category (K = 14): the trunk and the first two head layers, not the K-sized ones.
    let mut sofa = KeypointNet::new(&config.keypoints, 14, &device);
    let fresh_last = tensor_values(sofa.head[2].weight.val());
    let copied = keypoint_net_warm_start(&bytes, &mut sofa, &device).unwrap();
    let names: Vec<&str> = copied.iter().map(String::as_str).collect();
    assert_eq!(names.last(), Some(&"head1"), "{names:?}");
    assert!(names.contains(&"scale1.wide") && names.contains(&"norm"), "{names:?}");
    assert_eq!(
        tensor_values(sofa.branches[1].convs[2].weight.val()),
        tensor_values(source.branches[1].convs[2].weight.val())
    );
    assert_eq!(
        tensor_values(sofa.head[1].bias.as_ref().unwrap().val()),
        tensor_values(source.head[1].bias.as_ref().unwrap().val())
    );
    assert_eq!(tensor_values(sofa.head[2].weight.val()), fresh_last, "the K-sized layer keeps its initialisation");

    // A different trunk is refused by the layer that differs.
    let mut other = config.keypoints.clone();
    other.conv_channels[2] += 1;
    let mut wrong = KeypointNet::new(&other, 10, &device);
    let err = keypoint_net_warm_start(&bytes, &mut wrong, &device).unwrap_err().to_string();
    assert!(err.contains("scale0.conv2.weight"), "{err}");
}

#[test]
fn a_residual_refinement_starts_as_the_identity() {
    let mut config = small_config();
    config.keypoints.refinement_residual = true;
    let device = cpu_device();
    let net = KeypointNet::new(&config.keypoints, 10, &device);
    let [w, h] = config.keypoints.input_size;
    let out = net.forward(tensor_from(values(2 * 3 * h * w, 3), [2, 3, h, w], &device));
    let (initial, refined) = (tensor_values(out.initial), tensor_values(out.refined));
    assert!(initial.iter().any(|&v| v != 0.0));
    assert_eq!(refined, initial);
}
