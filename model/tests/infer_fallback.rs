//! Without a usable ONNX Runtime library, `Backend::Ort` is a clear error and `Backend::Auto`
//! falls back to tract. (Its own test binary: ort's environment is process-wide.)

use inn3d_model::contract::INTERPRETER_FILE;
use inn3d_model::export::ModelExport;
use inn3d_model::infer::{self, Backend};
use inn3d_model::nn::{Interpreter, NetworkConfig, ParamCodec, cpu_device};
use inn3d_model::skeleton::Skeleton;

#[test]
fn a_broken_onnxruntime_library_falls_back_to_tract() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("libonnxruntime.so.0");
    std::fs::write(&fake, b"not a shared library").unwrap();
    // SAFETY: set before any thread of this test binary reads the environment.
    unsafe { std::env::set_var("ORT_DYLIB_PATH", &fake) };

    let skeleton = Skeleton::builtin("table").unwrap();
    let mut config = NetworkConfig::builtin("table").unwrap();
    config.interpreter.hidden = vec![16];
    let codec = ParamCodec::new(&skeleton);
    let [w, h] = config.keypoints.heatmap_size();
    let model = Interpreter::new(&config.interpreter, skeleton.num_keypoints(), w * h, codec.len(), &cpu_device());
    let export = ModelExport {
        skeleton: &skeleton,
        network: &config,
        interpreter: &model,
        keypoint_net: None,
        heatmap_sigma: 1.0,
        training: serde_json::Value::Null,
        metrics: serde_json::Value::Null,
    };
    export.write(dir.path()).unwrap();
    let path = dir.path().join(INTERPRETER_FILE);

    let err = infer::load(&path, Backend::Ort, 1).err().expect("a fake library cannot load");
    assert!(err.to_string().contains("onnxruntime"), "{err}");
    let graph = infer::load(&path, Backend::Auto, 1).unwrap();
    assert_eq!(graph.backend(), "tract");
}
