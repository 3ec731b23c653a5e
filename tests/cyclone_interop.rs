//! Interop with an independent DDS implementation: a Cyclone DDS peer (`cyclone_peer.py`, PyPI
//! `cyclonedds`, types generated from the `.msg` files) publishes Image + Detection2DArray under
//! the ROS 2 type names; `inn3d_node` answers; the peer decodes our Skeleton3DArray and
//! MarkerArray. What Cyclone decoded must equal what ros2-client decodes from the same samples,
//! and the skeletons must match the rendered ground truth. Runs for the distribution this build
//! speaks (`--no-default-features --features humble` gives the Humble run). And a node started
//! while a Cyclone camera is already streaming answers at once (the patched rustdds,
//! `vendor/rustdds/PATCHED.md`).

mod common;

use std::collections::BTreeMap;
use std::io::BufRead;
use std::process::{Command, Stdio};

use common::*;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::metrics;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::geometry_msgs::Point;
use inn3d_msgs::inn3d_msgs::Skeleton3DArray;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::visualization_msgs::{Marker, MarkerArray};
use inn3d_node::scene::SceneMaker;
use nalgebra::Matrix3xX;

const FRAMES: usize = 8;
const FRAME_ID: &str = "cyclone_camera";
/// Cyclone on the loopback-only namespace of the tests: discovery on `lo` (without it, Cyclone
/// looks for a multicast interface and matches only after seconds).
const CYCLONEDDS_URI: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces></General></Domain></CycloneDDS>";

#[test]
fn cyclone_dds_peer_and_node_understand_each_other() {
    let domain = 63;
    let model_dir = bundled_model();
    let model = ModelJson::read(&model_dir.join(MODEL_JSON)).unwrap();
    let frames_dir = std::env::temp_dir().join(format!("inn3d-cyclone-{}", std::process::id()));
    std::fs::create_dir_all(&frames_dir).unwrap();
    let truth = write_frames(&frames_dir, model);

    let (_ctx, mut listener) = test_node(domain, "inn3d_cyclone_listener");
    let skeletons_sub = reliable_sub::<Skeleton3DArray>(&mut listener, "/skeletons");
    let markers_sub = reliable_sub::<MarkerArray>(&mut listener, "/markers");
    spin(&mut listener);
    let model_arg = format!("model_dir:={}", model_dir.display());
    let _node = spawn("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &["-p", &model_arg]);

    let python = repo().join(".venv/bin/python3");
    assert!(python.exists(), "{} is missing: scripts/test-all creates it", python.display());
    let peer = Command::new(python)
        .arg(repo().join("tests/peers/cyclone_peer.py"))
        .args(["--domain", &domain.to_string(), "--distro", inn3d_node::ROS_DISTRO, "--frames"])
        .arg(&frames_dir)
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .output()
        .expect("running cyclone_peer.py");
    std::fs::remove_dir_all(&frames_dir).ok();
    assert!(peer.status.success(), "cyclone_peer.py failed: {:?}", peer.status);

    // What Cyclone decoded, keyed by stamp.
    let (mut cyclone_skeletons, mut cyclone_markers) = (BTreeMap::new(), BTreeMap::new());
    for line in peer.stdout.lines() {
        let line = line.unwrap();
        let reply: serde_json::Value = serde_json::from_str(&line).expect("a JSON line from the peer");
        let msg = reply["msg"].clone();
        match reply["topic"].as_str() {
            Some("skeletons") => {
                let s: Skeleton3DArray = serde_json::from_value(msg).expect("Skeleton3DArray fields as in the .msg");
                cyclone_skeletons.insert(s.header.stamp.as_nanos(), s);
            }
            Some("markers") => {
                let m: MarkerArray = serde_json::from_value(msg).expect("MarkerArray fields as in the .msg");
                let stamp = m.markers.first().map(|m| m.header.stamp.as_nanos()).unwrap_or_default();
                cyclone_markers.insert(stamp, m);
            }
            other => panic!("unexpected topic {other:?}"),
        }
    }
    // What ros2-client decoded from the node's same samples.
    let (mut skeletons, mut markers) = (Vec::new(), Vec::new());
    poll_until(std::time::Duration::from_secs(5), || {
        drain(&skeletons_sub, &mut skeletons);
        drain(&markers_sub, &mut markers);
        skeletons.len() >= cyclone_skeletons.len() && markers.len() >= cyclone_markers.len()
    });

    // The image topic is best effort: allow one frame lost on the way in.
    assert!(
        cyclone_skeletons.len() + 1 >= FRAMES && cyclone_markers.len() + 1 >= FRAMES,
        "Cyclone received {} skeleton and {} marker arrays for {FRAMES} frames",
        cyclone_skeletons.len(),
        cyclone_markers.len()
    );
    for s in &skeletons {
        if let Some(c) = cyclone_skeletons.get(&s.header.stamp.as_nanos()) {
            assert_eq!(c, s, "Cyclone and ros2-client decode the same Skeleton3DArray differently");
        }
    }
    for m in &markers {
        let stamp = m.markers.first().map(|m| m.header.stamp.as_nanos()).unwrap_or_default();
        if let Some(c) = cyclone_markers.get(&stamp) {
            assert_eq!(c, m, "Cyclone and ros2-client decode the same MarkerArray differently");
        }
    }
    let compared = skeletons.iter().filter(|s| cyclone_skeletons.contains_key(&s.header.stamp.as_nanos())).count();
    assert!(compared + 1 >= FRAMES, "only {compared} skeleton arrays seen by both peers");

    let mut rmse = Vec::new();
    for (stamp, answer) in &cyclone_skeletons {
        let gt = truth.get(stamp).unwrap_or_else(|| panic!("answer stamp {stamp} is no input stamp"));
        assert_eq!(answer.header.frame_id, FRAME_ID);
        assert_eq!(answer.skeletons.len(), gt.skeletons.len(), "one skeleton per detection");
        for (s, g) in answer.skeletons.iter().zip(&gt.skeletons) {
            assert_eq!((&s.detection_id, &s.names, &s.edges), (&g.detection_id, &g.names, &g.edges));
            rmse.push(metrics::keypoint_rmse_aligned(&matrix(&s.points), &matrix(&g.points)));
        }
    }
    for m in cyclone_markers.values() {
        assert_eq!(m.markers.len(), 2, "a wireframe and a keypoint marker per object");
        assert_eq!((m.markers[0].r#type, m.markers[1].r#type), (Marker::LINE_LIST, Marker::SPHERE_LIST));
        assert!(m.markers.iter().all(|k| k.header.frame_id == FRAME_ID && !k.points.is_empty()));
    }
    let rmse = rmse.iter().sum::<f64>() / rmse.len() as f64;
    eprintln!(
        "cyclone ({}) → node → cyclone: {} frames, mean aligned 3D RMSE {rmse:.4}",
        inn3d_node::ROS_DISTRO,
        cyclone_skeletons.len()
    );
    // The bound of mock_camera_to_node (the shipped chair model measures 0.098 there).
    assert!(rmse <= 0.15, "mean similarity-aligned 3D RMSE {rmse:.4} against the ground truth");
}

#[test]
fn a_node_started_beside_a_streaming_cyclone_camera_answers_within_seconds() {
    let domain = 64;
    let model_dir = bundled_model();
    let frames_dir = std::env::temp_dir().join(format!("inn3d-cyclone-stream-{}", std::process::id()));
    std::fs::create_dir_all(&frames_dir).unwrap();
    write_frames(&frames_dir, ModelJson::read(&model_dir.join(MODEL_JSON)).unwrap());
    let mut peer = Command::new(repo().join(".venv/bin/python3"))
        .arg(repo().join("tests/peers/cyclone_peer.py"))
        .args(["--domain", &domain.to_string(), "--distro", inn3d_node::ROS_DISTRO, "--stream", "--rate", "10"])
        .args(["--timeout", "30", "--frames"])
        .arg(&frames_dir)
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("running cyclone_peer.py --stream");
    let mut lines = std::io::BufReader::new(peer.stdout.take().unwrap()).lines();
    let mut time_of =
        |key: &str| lines.find_map(|l| serde_json::from_str::<serde_json::Value>(&l.ok()?).ok()?.get(key)?.as_f64());
    time_of("streaming").expect("the peer streams");
    // Cyclone announces itself at its start and then every 8 s: a node started a second later
    // that could only hear those announcements would wait about 7 s (rustdds from crates.io did).
    std::thread::sleep(std::time::Duration::from_secs(1));
    let started = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
    let model_arg = format!("model_dir:={}", model_dir.display());
    let node = spawn("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &["-p", &model_arg]);
    let first = time_of("first_answer").expect("an answer before the peer's deadline");
    drop(node);
    let _ = peer.wait();
    std::fs::remove_dir_all(&frames_dir).ok();
    let seconds = first - started;
    eprintln!("first answer {seconds:.2} s after the node's start");
    assert!(
        seconds < 3.0,
        "the first answer came {seconds:.2} s after the node started (Cyclone camera already running)"
    );
}

/// Renders the frames, writes `frames.json` (serde JSON of our messages: the peer builds its
/// samples from it) and the raw pixels, and returns the ground truth by stamp.
fn write_frames(dir: &std::path::Path, model: ModelJson) -> BTreeMap<i64, Skeleton3DArray> {
    let mut maker = SceneMaker::new(model, 480, 360, 1, 3000).unwrap();
    let mut frames = Vec::new();
    let mut truth = BTreeMap::new();
    for i in 0..FRAMES {
        let header =
            Header { stamp: Time { sec: 1_700_000_000 + i as i32, nanosec: 250_000_000 }, frame_id: FRAME_ID.into() };
        let mut scene = maker.next(&header).unwrap();
        let data_file = format!("frame_{i}.rgb");
        std::fs::write(dir.join(&data_file), std::mem::take(&mut scene.image.data)).unwrap();
        frames.push(serde_json::json!({"image": scene.image, "data_file": data_file, "detections": scene.detections}));
        truth.insert(header.stamp.as_nanos(), scene.skeletons);
    }
    std::fs::write(dir.join("frames.json"), serde_json::to_string(&frames).unwrap()).unwrap();
    truth
}

fn matrix(points: &[Point]) -> Matrix3xX<f64> {
    Matrix3xX::from_fn(points.len(), |r, c| [points[c].x, points[c].y, points[c].z][r])
}
