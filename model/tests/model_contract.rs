//! model.json is validated as a whole on load: a malformed file is a typed error that names the
//! field, never a panic later (issue 22, finding 4: a huge `heatmap.sigma` panicked in the
//! matched filter, `base_shapes` rows of unequal length indexed out of bounds).

use std::path::Path;

use inn3d_model::ModelError;
use inn3d_model::contract::ModelJson;
use inn3d_model::infer::Backend;
use inn3d_model::predict::Predictor;
use serde_json::Value;

fn shipped_chair() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair/model.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The error of loading the chair's model.json after `mutate`.
fn load_error(mutate: impl Fn(&mut Value)) -> String {
    let mut json = shipped_chair();
    mutate(&mut json);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    std::fs::write(&path, json.to_string()).unwrap();
    match ModelJson::read(&path) {
        Err(ModelError::MalformedAsset { reason, .. }) => reason,
        other => panic!("expected a malformed-asset error, got {other:?}"),
    }
}

#[test]
fn the_shipped_models_pass() {
    for entry in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")).unwrap() {
        let path = entry.unwrap().path().join("model.json");
        if path.exists() {
            ModelJson::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
}

/// A change to model.json's JSON.
type Mutation = Box<dyn Fn(&mut Value)>;

#[test]
fn each_malformation_names_its_field() {
    let cases: Vec<(&str, Mutation)> = vec![
        ("heatmap.sigma", Box::new(|j| j["heatmap"]["sigma"] = 1e300.into())),
        ("heatmap.sigma", Box::new(|j| j["heatmap"]["sigma"] = (-1.0).into())),
        ("base_shapes[1][2]", Box::new(|j| drop(j["base_shapes"][1][2].as_array_mut().unwrap().pop()))),
        ("edges[0]", Box::new(|j| j["edges"][0][1] = 99.into())),
        (
            "parameters.ranges.focal",
            Box::new(|j| j["parameters"]["ranges"]["focal"] = serde_json::json!([450.0, 120.0])),
        ),
        (
            "parameters.ranges.shape",
            Box::new(|j| drop(j["parameters"]["ranges"]["shape"].as_array_mut().unwrap().pop())),
        ),
        ("parameters.normalization.scale", Box::new(|j| j["parameters"]["normalization"]["scale"][0] = 0.0.into())),
        ("input", Box::new(|j| j["input"]["width"] = 0.into())),
        (
            "keypoint_naming.coco_names",
            Box::new(|j| drop(j["keypoint_naming"]["coco_names"].as_array_mut().unwrap().pop())),
        ),
    ];
    for (field, mutate) in cases {
        let reason = load_error(mutate);
        assert!(reason.starts_with(field), "expected {field}: {reason}");
    }
}

#[test]
fn a_predictor_on_a_malformed_model_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let chair = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair");
    for f in ["keypoints.onnx", "interpreter.onnx"] {
        std::fs::copy(chair.join(f), dir.path().join(f)).unwrap();
    }
    let mut json = shipped_chair();
    json["heatmap"]["sigma"] = 1e300.into();
    std::fs::write(dir.path().join("model.json"), json.to_string()).unwrap();
    let err = Predictor::load(dir.path(), Backend::Tract, 1).err().expect("refused");
    assert!(err.to_string().contains("heatmap.sigma"), "{err}");
}

/// Random changes of the shipped model.json (issue 22, fuzzing): loading is an error or a
/// contract whose skeleton builds, never a panic. `PROPTEST_CASES` sets the cases.
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    const PATHS: [&str; 12] = [
        "/heatmap/sigma",
        "/heatmap/width",
        "/input/width",
        "/base_shapes/1/2",
        "/base_shapes/0",
        "/edges/3",
        "/parameters/ranges/focal",
        "/parameters/ranges/shape/1",
        "/parameters/normalization/scale",
        "/parameters/normalization/num_bases",
        "/keypoint_names",
        "/crop/principal_point",
    ];

    fn value() -> impl Strategy<Value = Value> {
        prop_oneof![
            any::<f64>().prop_map(|v| serde_json::json!(v)),
            any::<i64>().prop_map(|v| serde_json::json!(v)),
            Just(serde_json::json!([])),
            Just(serde_json::json!([1.0, 2.0])),
            Just(serde_json::json!([-1e300, 1e300])),
            Just(serde_json::json!("x")),
            Just(Value::Null),
        ]
    }

    proptest! {
        #[test]
        fn a_changed_model_json_loads_or_is_refused(changes in proptest::collection::vec((0usize..PATHS.len(), value()), 1..4)) {
            let mut json = shipped_chair();
            for (path, v) in changes {
                if let Some(slot) = json.pointer_mut(PATHS[path]) {
                    *slot = v;
                }
            }
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("model.json");
            std::fs::write(&path, json.to_string()).unwrap();
            if let Ok(model) = ModelJson::read(&path) {
                let skeleton = model.skeleton();
                prop_assert_eq!(skeleton.num_keypoints(), model.keypoint_names.len());
            }
        }
    }
}
