//! `mock_camera -p image_dir:=DIR` plays a folder of PNG files: with `detections.json` the node
//! lifts each listed box; without it, and `use_detections:=false`, each whole image is the object
//! (the paper's setting of a centred object). Keypoints are checked against the ground truth
//! the test kept when it wrote the files.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use common::*;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::metrics;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray};
use inn3d_msgs::std_msgs::Header;
use inn3d_node::scene::SceneMaker;
use nalgebra::Matrix2xX;

const FILES: usize = 6;

/// Writes FILES rendered scenes of `width`×`height` as PNG (and `detections.json` when `boxes`);
/// returns the ground truth of each file, keyed by file name.
fn write_folder(dir: &Path, width: usize, height: usize, boxes: bool) -> BTreeMap<String, ObjectKeypoints> {
    std::fs::create_dir_all(dir).unwrap();
    let model = ModelJson::read(&bundled_model().join(MODEL_JSON)).unwrap();
    let mut maker = SceneMaker::new(model, width, height, 1, 4000).unwrap();
    let (mut truth, mut detections) = (BTreeMap::new(), serde_json::Map::new());
    for i in 0..FILES {
        let header = Header { stamp: Time { sec: i as i32, nanosec: 0 }, frame_id: String::new() };
        let scene = maker.next(&header).unwrap();
        let name = format!("frame_{i:02}.png");
        let img = &scene.image;
        image::save_buffer(dir.join(&name), &img.data, img.width, img.height, image::ColorType::Rgb8).unwrap();
        let b = &scene.detections.detections[0].bbox;
        let xywh = [b.center.position.x - b.size_x / 2.0, b.center.position.y - b.size_y / 2.0, b.size_x, b.size_y];
        detections.insert(name.clone(), serde_json::json!([xywh]));
        truth.insert(name, scene.keypoints.objects.into_iter().next().unwrap());
    }
    if boxes {
        std::fs::write(dir.join("detections.json"), serde_json::Value::Object(detections).to_string()).unwrap();
    }
    truth
}

/// Plays `dir` through mock_camera → inn3d_node on `domain` and returns the answers in order.
fn play(dir: &Path, domain: u16, node_params: &[(&str, String)]) -> Vec<ObjectKeypointsArray> {
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_folder");
    let sub = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/keypoints");
    spin(&mut listener);
    let model = ("model_dir", bundled_model().display().to_string());
    let mut params = vec![model.clone()];
    params.extend_from_slice(node_params);
    let _node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &params);
    let camera_params = [
        model,
        ("image_dir", dir.display().to_string()),
        ("frames", FILES.to_string()),
        ("rate", "4.0".into()),
        ("start_delay", "3.0".into()),
    ];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);
    let mut answers = Vec::new();
    poll_until(Duration::from_secs(30), || {
        drain(&sub, &mut answers);
        answers.len() >= FILES
    });
    answers
}

fn pck(answer: &ObjectKeypoints, truth: &ObjectKeypoints, offset: [f64; 2]) -> f64 {
    let pred = Matrix2xX::from_fn(answer.points.len(), |r, c| [answer.points[c].x, answer.points[c].y][r]);
    let gt = Matrix2xX::from_fn(truth.points.len(), |r, c| {
        [truth.points[c].x - offset[0], truth.points[c].y - offset[1]][r]
    });
    let extent = |r: usize| gt.row(r).max() - gt.row(r).min();
    metrics::pck(&pred, &gt, &vec![true; gt.ncols()], [extent(0), extent(1)], 0.1)
}

#[test]
fn a_folder_with_boxes_and_a_folder_of_centred_objects_are_lifted() {
    let root = std::env::temp_dir().join(format!("inn3d-folder-{}", std::process::id()));
    let model = ModelJson::read(&bundled_model().join(MODEL_JSON)).unwrap();
    let [pw, ph] = model.plane_size();

    // Scenes with a box per object.
    let scenes = root.join("scenes");
    let truth = write_folder(&scenes, 640, 480, true);
    let answers = play(&scenes, 66, &[]);
    let mut scores = Vec::new();
    for a in &answers {
        assert_eq!(a.objects.len(), 1);
        let o = &a.objects[0];
        let file = o.detection_id.strip_suffix("-0").expect("ids <file>-<k>");
        scores.push(pck(o, &truth[file], [0.0, 0.0]));
    }
    // Whole images of exactly one input plane each (a centred object), no detections.
    let crops = root.join("crops");
    let crop_truth = write_folder(&crops, pw, ph, false);
    let answers_whole = play(&crops, 67, &[("use_detections", "false".into())]);
    let mut scores_whole = Vec::new();
    // Without boxes nothing names the file: frames come in file order, once each.
    let order: Vec<&ObjectKeypoints> = crop_truth.values().collect();
    for (a, gt) in answers_whole.iter().zip(&order) {
        assert_eq!(a.objects.len(), 1, "the whole image is one object");
        // The renderer's labels are in scene pixels; the scene of a crop-sized frame starts at its origin.
        let offset = [gt.bbox.center.position.x - pw as f64 / 2.0, gt.bbox.center.position.y - ph as f64 / 2.0];
        scores_whole.push(pck(&a.objects[0], gt, offset));
    }
    std::fs::remove_dir_all(&root).ok();

    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let (boxes, whole) = (mean(&scores), mean(&scores_whole));
    eprintln!(
        "folder playback: {} of {FILES} frames with boxes, PCK@0.1 {boxes:.3}; {} whole images, PCK@0.1 {whole:.3}",
        answers.len(),
        answers_whole.len()
    );
    assert!(answers.len() + 1 >= FILES, "{} of {FILES} frames with boxes answered", answers.len());
    assert!(answers_whole.len() + 1 >= FILES, "{} of {FILES} whole images answered", answers_whole.len());
    // The same six objects both ways, and the box crop of a scene equals the whole crop-sized
    // image: the two paths must agree. The shipped chair model measures 0.333 on both (0.48 on
    // the larger sample of mock_camera_to_node); an untrained estimator gives about 0.04.
    assert!((boxes - whole).abs() <= 0.05, "PCK@0.1 with boxes {boxes:.3}, whole images {whole:.3}");
    assert!(boxes >= 0.15, "PCK@0.1 {boxes:.3} against the ground truth");
}
