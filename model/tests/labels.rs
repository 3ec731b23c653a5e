//! Real-label lifting (issue 19): the box rule that makes crops of given boxes, and stage 3 of
//! the interpreter for labels on a small COCO fixture of labelled chairs.

use std::path::{Path, PathBuf};

use inn3d_model::coco::CocoFile;
use inn3d_model::contract::model_json::KeypointNaming;
use inn3d_model::contract::{LABELS_INTERPRETER_FILE, ModelJson};
use inn3d_model::infer::Backend;
use inn3d_model::lift::{self, BoxRule, LOOSE_BOX_MARGIN, LiftOptions};
use inn3d_model::predict::Interpreter;
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::{Generator, SynthConfig};
use inn3d_model::train::{self, Overrides, Preset};
use serde_json::json;

fn chair_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair")
}

/// `count` synthetic chairs as COCO annotations, each box the keypoints' box grown `box_scale`
/// times about its centre (a hand-drawn box is looser than the keypoints').
fn labelled_chairs(count: u64, seed: u64, box_scale: f64) -> CocoFile {
    let chair = Skeleton::builtin("chair").unwrap();
    let generator = Generator::new(chair.clone(), SynthConfig::default(), seed).unwrap();
    let annotations: Vec<_> = (0..count)
        .map(|i| {
            let x = generator.sample(i).unwrap().keypoints_2d;
            let keypoints: Vec<f64> = x.column_iter().flat_map(|c| [c[0] + 100.0, c[1] + 50.0, 2.0]).collect();
            let (lo, hi) = x.column_iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), c| {
                ([lo[0].min(c[0]), lo[1].min(c[1])], [hi[0].max(c[0]), hi[1].max(c[1])])
            });
            let (w, h) = ((hi[0] - lo[0]) * box_scale, (hi[1] - lo[1]) * box_scale);
            let (cx, cy) = ((lo[0] + hi[0]) / 2.0 + 100.0, (lo[1] + hi[1]) / 2.0 + 50.0);
            json!({ "id": i, "image_id": i, "category_id": 2, "keypoints": keypoints,
                    "bbox": [cx - w / 2.0, cy - h / 2.0, w, h], "num_keypoints": 10 })
        })
        .collect();
    let file = json!({
        "info": { "description": "synthetic chairs of the labels test" },
        "annotations": annotations,
        "categories": [{ "id": 2, "name": "chair", "keypoints": KeypointNaming::for_skeleton(&chair).coco_names }],
    });
    CocoFile::parse(&file.to_string(), "fixture").unwrap()
}

#[test]
fn the_box_rule_decides_the_crop() {
    let model = ModelJson::read(&chair_model().join("model.json")).unwrap();
    let skeleton = model.skeleton();
    let coco = labelled_chairs(5, 3, 1.6);
    let window = |rule: BoxRule| {
        let options = LiftOptions { box_rule: rule, ..LiftOptions::default() };
        let placement = lift::place(&model, &skeleton, &coco, &options).unwrap();
        assert_eq!(placement.placed.len(), 5);
        (placement.margin, placement.placed.iter().map(|p| p.window.region).collect::<Vec<_>>())
    };
    let (tight_margin, tight) = window(BoxRule::Tight);
    let (loose_margin, loose) = window(BoxRule::Loose);
    let (keypoints_margin, keypoints) = window(BoxRule::Keypoints);
    assert_eq!(loose_margin, LOOSE_BOX_MARGIN);
    assert!((tight_margin - 1.48).abs() < 0.05, "the chair's tight-box margin {tight_margin}");
    assert_eq!(keypoints_margin, tight_margin);
    for i in 0..5 {
        // Same centre, sizes in the ratio of the margins (tight and loose grow the given box),
        // and the keypoints rule's window is the tight one of a box 1.6 times smaller.
        assert!((tight[i].cx - loose[i].cx).abs() < 1e-9 && (tight[i].cy - keypoints[i].cy).abs() < 1e-9);
        assert!((tight[i].width / loose[i].width - tight_margin / loose_margin).abs() < 1e-9);
        assert!((tight[i].width / keypoints[i].width - 1.6).abs() < 1e-6, "{:?} {:?}", tight[i], keypoints[i]);
    }
}

#[test]
fn lifting_rows_and_the_refinement_on_exact_labels() {
    let mut interpreter = Interpreter::load_for_labels(&chair_model(), Backend::Tract, 1).unwrap();
    let coco = labelled_chairs(30, 8, 1.0);
    let report = lift::lift_coco(&mut interpreter, &coco, &LiftOptions::default()).unwrap();
    let rows = &report.summary.methods;
    let names: Vec<&str> = rows.iter().map(|r| r.method.as_str()).collect();
    assert_eq!(names, ["interpreter", "interpreter + refinement", "Zhou-perp"]);
    assert!(rows.iter().all(|r| r.answered == 30), "{rows:?}");
    assert!(
        rows[1].mean_reprojection_error_px < rows[0].mean_reprojection_error_px,
        "refinement must fit exact labels better: {rows:?}"
    );
    assert!(report.summary.refined && (report.summary.pck - rows[1].pck).abs() < 1e-12);
    let plain = LiftOptions { refinement: None, ..LiftOptions::default() };
    let unrefined = lift::lift_coco(&mut interpreter, &coco, &plain).unwrap();
    assert!((unrefined.summary.pck - rows[0].pck).abs() < 1e-12);
}

#[test]
fn stage_3_on_labels_trains_the_interpreter_that_lift_uses() {
    let dir = tempfile::tempdir().unwrap();
    let (train_file, val_file) = (dir.path().join("train.json"), dir.path().join("val.json"));
    for (path, seed) in [(&train_file, 21), (&val_file, 22)] {
        std::fs::write(path, serde_json::to_string(&labelled_chairs(24, seed, 1.2)).unwrap()).unwrap();
    }
    let spec = || {
        let files = [train_file.as_path(), val_file.as_path()];
        train::labels_spec("chair", &chair_model(), files, BoxRule::Loose, Preset::Smoke, &Overrides::default())
            .unwrap()
    };
    let run = dir.path().join("run");
    let (report, json) = train::train_labels_and_export(spec(), &run, "test", false).unwrap();
    assert_eq!((report.train_annotations, report.validation_annotations), (24, 24));
    assert!(report.best_validation_pck >= report.initial_validation_pck);
    assert_eq!(report.labels_source, "synthetic chairs of the labels test");
    let model = run.join("model");
    assert!(model.join(LABELS_INTERPRETER_FILE).exists() && model.join("keypoints.onnx").exists());
    assert_eq!(json.graphs.labels_interpreter.as_ref().unwrap().file, LABELS_INTERPRETER_FILE);
    assert_eq!(json.training["labels"]["box_rule"], "loose");
    assert_eq!(json.training["labels"]["train_annotations"], 24);
    // `inn3d lift` loads it, and it lifts.
    let mut lifter = Interpreter::load_for_labels(&model, Backend::Tract, 1).unwrap();
    let lifted = lift::lift_coco(&mut lifter, &labelled_chairs(6, 23, 1.2), &LiftOptions::default()).unwrap();
    assert_eq!(lifted.summary.lifted, 6);
    // A resumed run with the same spec finds its checkpoint and does nothing more.
    let (resumed, _) = train::train_labels_and_export(spec(), &run, "test", false).unwrap();
    assert_eq!(resumed.resumed_from, Some(6));
}
