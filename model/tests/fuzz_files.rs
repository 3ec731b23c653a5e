//! Files from outside on arbitrary input (issue 22, fuzzing): COCO keypoint files for `inn3d
//! lift`, and ONNX graphs for the inference backends. The invariants: no panic; a file is read
//! and used, or refused with a typed error. `PROPTEST_CASES` sets the cases (`scripts/fuzz`
//! runs 100,000 per target; CI proptest's default 256). The lift and graph targets say how many
//! inputs were accepted, and fail when none was.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use fuzz_runner::fuzz;
use inn3d_model::coco::CocoFile;
use inn3d_model::contract::model_json::KeypointNaming;
use inn3d_model::export::graph::{Attr, Dim, GraphBuilder};
use inn3d_model::infer::{Backend, Graph, OrtGraph, TractGraph};
use inn3d_model::lift::{self, BoxRule, LiftOptions};
use inn3d_model::predict::Interpreter;
use inn3d_model::skeleton::Skeleton;
use proptest::prelude::*;
use serde_json::{Value, json};

#[path = "../../tests/common/fuzz_runner.rs"]
mod fuzz_runner;

fn chair_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair")
}

/// The shipped chair's interpreter for labels, loaded once for every case.
fn lifter() -> &'static Mutex<Interpreter> {
    static LIFTER: OnceLock<Mutex<Interpreter>> = OnceLock::new();
    LIFTER.get_or_init(|| Mutex::new(Interpreter::load_for_labels(&chair_model(), Backend::Tract, 1).unwrap()))
}

/// A valid COCO file of two labelled chairs that the chair model lifts.
fn coco_fixture() -> Value {
    let chair = Skeleton::builtin("chair").unwrap();
    let names = KeypointNaming::for_skeleton(&chair).coco_names;
    let keypoints = |dx: f64| -> Vec<f64> {
        (0..names.len()).flat_map(|i| [100.0 + dx + 9.0 * i as f64, 80.0 + 13.0 * (i % 4) as f64, 2.0]).collect()
    };
    json!({
        "images": [{ "id": 1, "file_name": "a.jpg", "width": 640, "height": 480 }],
        "annotations": [
            { "id": 1, "image_id": 1, "category_id": 2, "keypoints": keypoints(0.0), "bbox": [90.0, 70.0, 120.0, 80.0], "num_keypoints": 10 },
            { "id": 2, "image_id": 1, "category_id": 2, "keypoints": keypoints(200.0), "bbox": [290.0, 70.0, 120.0, 80.0], "num_keypoints": 10 },
        ],
        "categories": [{ "id": 2, "name": "chair", "keypoints": names }],
    })
}

/// Values a malformed file may hold anywhere.
fn hostile_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        prop_oneof![any::<f64>(), Just(1e308), Just(-1e308), Just(1e-308), -1e4f64..1e4].prop_map(|v| json!(v)),
        ".{0,12}".prop_map(Value::from),
        proptest::collection::vec(prop_oneof![-1e4f64..1e4, Just(1e300)], 0..40).prop_map(|v| json!(v)),
        Just(json!({})),
    ]
}

/// The leaves and arrays of `v`, as JSON pointers.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, c)| pointers(c, format!("{at}/{k}"), out)),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, c)| pointers(c, format!("{at}/{i}"), out)),
        _ => {}
    }
    out.push(at);
}

/// A tiny graph (3×3 convolution, ReLU) of the kind the backends load.
fn small_graph() -> Vec<u8> {
    let mut g = GraphBuilder::new("fuzz");
    let x = g.input("x", &[Dim::Symbolic("batch"), Dim::Fixed(2), Dim::Fixed(6), Dim::Fixed(5)]);
    let w = g.constant_f32("w", &[3, 2, 3, 3], (0..54).map(|i| i as f32 / 54.0).collect());
    let b = g.constant_f32("b", &[3], vec![0.1, -0.2, 0.3]);
    let attrs = [("kernel_shape", Attr::Ints(vec![3, 3])), ("pads", Attr::Ints(vec![1, 1, 1, 1]))];
    let y = g.node("Conv", &[&x, &w, &b], "conv", &attrs);
    g.node_into("Relu", &[&y], "y", &[]);
    g.output("y", &[Dim::Symbolic("batch"), Dim::Fixed(3), Dim::Fixed(6), Dim::Fixed(5)]);
    g.finish("fuzz target")
}

/// Loads `bytes` in both backends and, where a graph loads, runs it on an input of the size it
/// declares: an error either way is fine, a panic is not. Whether either backend loaded it.
fn load_and_run(bytes: &[u8]) -> bool {
    let graphs: Vec<Box<dyn Graph>> = [
        OrtGraph::from_bytes(bytes, 1.into(), "fuzzed").map(|g| Box::new(g) as Box<dyn Graph>),
        TractGraph::from_bytes(bytes.to_vec()).map(|g| Box::new(g) as Box<dyn Graph>),
    ]
    .into_iter()
    .flatten()
    .collect();
    let loaded = !graphs.is_empty();
    for mut graph in graphs {
        let n = graph.input_values();
        if n == 0 || n > 1 << 16 {
            continue;
        }
        let mut outputs = vec![Vec::new(); graph.output_names().len()];
        // A run that succeeds fills every output with a whole sample of its declared size.
        if graph.run(&vec![0.5; n], 1, &mut outputs).is_ok() {
            for (out, &values) in outputs.iter().zip(graph.output_values()) {
                assert_eq!(out.len(), values, "{} output", graph.backend());
            }
        }
    }
    loaded
}

#[test]
fn the_fixtures_are_valid() {
    let coco = CocoFile::parse(&coco_fixture().to_string(), "fixture").unwrap();
    let mut interpreter = lifter().lock().unwrap_or_else(|e| e.into_inner());
    let options = LiftOptions { box_rule: BoxRule::Loose, ..LiftOptions::default() };
    let report = lift::lift_coco(&mut interpreter, &coco, &options).unwrap();
    assert_eq!(report.annotations.len(), 2);
    let mut out = vec![Vec::new()];
    TractGraph::from_bytes(small_graph()).unwrap().run(&vec![0.5; 60], 1, &mut out).unwrap();
    assert_eq!(out[0].len(), 90);
}

#[test]
fn a_changed_coco_file_lifts_or_is_refused() {
    let changes = proptest::collection::vec((any::<prop::sample::Index>(), hostile_value()), 1..5);
    fuzz(("changed COCO file", file!()), (changes, 0usize..3), |(changes, rule)| {
        let mut file = coco_fixture();
        for (index, value) in changes {
            let mut at = Vec::new();
            pointers(&file, String::new(), &mut at);
            if let Some(slot) = file.pointer_mut(&at[index.index(at.len())]) {
                *slot = value;
            }
        }
        let Ok(coco) = CocoFile::parse(&file.to_string(), "fuzzed") else { return Ok(false) };
        let box_rule = [BoxRule::Tight, BoxRule::Loose, BoxRule::Keypoints][rule];
        let options = LiftOptions { box_rule, ..LiftOptions::default() };
        let mut interpreter = lifter().lock().unwrap_or_else(|e| e.into_inner());
        let Ok(report) = lift::lift_coco(&mut interpreter, &coco, &options) else { return Ok(false) };
        for a in &report.annotations {
            prop_assert!(a.skeleton.keypoints_3d.iter().all(|q| q.x.is_finite() && q.y.is_finite() && q.z.is_finite()));
        }
        Ok(true)
    });
}

#[test]
fn a_damaged_onnx_graph_loads_or_is_refused() {
    let flips = proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6);
    let damage = (flips, proptest::option::weighted(0.2, any::<prop::sample::Index>()));
    fuzz(("damaged ONNX graph", file!()), damage, |(flips, truncate)| {
        let mut bytes = small_graph();
        for (at, value) in flips {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        if let Some(at) = truncate {
            bytes.truncate(at.index(bytes.len()));
        }
        Ok(load_and_run(&bytes))
    });
}

proptest! {
    #[test]
    fn coco_text_of_any_bytes_is_refused_or_read(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut text = coco_fixture().to_string();
        let cut = bytes.first().map_or(0, |&b| b as usize * text.len() / 256);
        text.truncate(cut);
        text.push_str(&String::from_utf8_lossy(&bytes));
        match CocoFile::parse(&text, "fuzzed") {
            // What was read writes and reads back the same.
            Ok(coco) => {
                let written = serde_json::to_string(&coco).unwrap();
                let again = CocoFile::parse(&written, "written").unwrap();
                prop_assert_eq!(serde_json::to_string(&again).unwrap(), written);
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzzed: not a COCO keypoint file"), "{}", e),
        }
    }
}
