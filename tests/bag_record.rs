//! `inn3d_bag record` while mock_camera and inn3d_node run: the MCAP bag opens in an independent
//! reader (PyPI `rosbags`) from the schemas stored in it alone, and `inn3d_bag eval` on it scores
//! the recorded frames against the recorded ground truth.

mod common;

use std::process::Command;
use std::time::Duration;

use common::*;
use serde_json::Value;

#[test]
fn a_recorded_bag_reads_independently_and_evaluates() {
    let domain = 73;
    let root = std::env::temp_dir().join(format!("inn3d-record-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let bag = root.join("session");
    let model = ("model_dir", bundled_model().display().to_string());
    let mut recorder = Proc(
        Command::new(env!("CARGO_BIN_EXE_inn3d_bag"))
            .arg("record")
            .arg(&bag)
            .args(["--duration", "11"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .spawn()
            .unwrap(),
        "inn3d_bag",
    );
    let _node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, std::slice::from_ref(&model));
    let camera_params = [model, ("frames", "6".into()), ("rate", "3.0".into()), ("start_delay", "3.0".into())];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);
    let done = poll_until(Duration::from_secs(40), || recorder.0.try_wait().unwrap().is_some());
    assert!(done, "inn3d_bag record did not stop after --duration");
    assert!(bag.join("metadata.yaml").exists());

    let out = Command::new(repo().join(".venv/bin/python3"))
        .arg(repo().join("tests/peers/read_bag.py"))
        .arg(&bag)
        .output()
        .unwrap();
    assert!(out.status.success(), "rosbags could not read the bag: {}", String::from_utf8_lossy(&out.stderr));
    let topics: Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("rosbags read: {topics}");
    for (topic, ty) in [
        ("/image", "sensor_msgs/msg/Image"),
        ("/ground_truth/keypoints", "inn3d_msgs/msg/ObjectKeypointsArray"),
        ("/keypoints", "inn3d_msgs/msg/ObjectKeypointsArray"),
        ("/skeletons", "inn3d_msgs/msg/Skeleton3DArray"),
        ("/markers", "visualization_msgs/msg/MarkerArray"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    ] {
        assert_eq!(topics[topic]["type"], ty, "{topic}: {topics}");
        assert!(topics[topic]["count"].as_u64().unwrap() >= 1, "{topic}: {topics}");
    }
    assert!(topics["/image"]["count"].as_u64().unwrap() >= 5, "{topics}");

    let report = eval(&bag, &root.join("report.json"));
    let images = topics["/image"]["count"].as_u64().unwrap();
    assert_eq!(report["frames"].as_u64().unwrap(), images, "every recorded image evaluated: {}", report["skipped"]);
    assert_eq!(
        report["metrics"]["objects_with_truth"].as_u64().unwrap(),
        images,
        "ground truth recorded with each frame"
    );
    assert!(report["skipped"]["unused_topic:/keypoints"].as_u64().unwrap() >= 1, "the node's own answers are not read");
    let pck = report["metrics"]["pck_0_1"].as_f64().unwrap();
    assert!(pck >= 0.15, "PCK@0.1 {pck}");
    eprintln!("recorded {images} frames; eval PCK@0.1 {pck:.3}");
    std::fs::remove_dir_all(&root).ok();
}

/// `mock_camera -p bag:=DIR` writes what it sends, ground truth included, as a bag that
/// `inn3d_bag eval` scores without any DDS in between.
#[test]
fn mock_camera_writes_a_bag_with_ground_truth() {
    let root = std::env::temp_dir().join(format!("inn3d-camera-bag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let bag = root.join("camera");
    let camera = Command::new(env!("CARGO_BIN_EXE_mock_camera"))
        .args(["--ros-args", "-p", "frames:=5", "-p", "rate:=20.0", "-p", "objects:=2"])
        .args(["-p", &format!("bag:={}", bag.display()), "-p", &format!("model_dir:={}", bundled_model().display())])
        .env("ROS_DOMAIN_ID", "78")
        .output()
        .unwrap();
    assert!(camera.status.success(), "{}", String::from_utf8_lossy(&camera.stderr));
    let report = eval(&bag, &root.join("report.json"));
    assert_eq!(report["frames"], 5, "{report:#}");
    assert_eq!(report["metrics"]["objects_with_truth"], 10, "{}", report["metrics"]);
    assert_eq!(report["skipped"], serde_json::json!({}), "a bag of the camera's own topics skips nothing");
    eprintln!("mock_camera bag: 5 frames, PCK@0.1 {}", report["metrics"]["pck_0_1"]);
    std::fs::remove_dir_all(&root).ok();
}

/// `inn3d_bag eval BAG --model-dir <the bundled model> --json REPORT`, which must succeed.
fn eval(bag: &std::path::Path, report: &std::path::Path) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_inn3d_bag"))
        .arg("eval")
        .arg(bag)
        .args(["--model-dir", &bundled_model().display().to_string(), "--json"])
        .arg(report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap()
}
