//! rosbag2 replay evaluation on bags written by an independent writer (`write_bag.py`, PyPI
//! `rosbags`): an MCAP bag (Jazzy typestore, PNG CompressedImage) and a sqlite3 bag (Humble
//! typestore, raw Image) of the same rendered frames give identical reports, equal to what the
//! live node answers over DDS for those frames; a bag with bad messages and truncated bags are
//! evaluated as far as they go, with what was skipped in the report; `inn3d_bag play --clock`
//! feeds a live node on `use_sim_time`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::*;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::ros;
use inn3d_node::scene::{Scene, SceneMaker, camera_info};
use serde_json::Value;

const FRAMES: usize = 6;

fn write_frames(dir: &Path) -> Vec<(Scene, CameraInfo)> {
    std::fs::create_dir_all(dir).unwrap();
    let model = ModelJson::read(&bundled_model().join(MODEL_JSON)).unwrap();
    let mut maker = SceneMaker::new(model, 640, 480, 2, 6000).unwrap();
    let mut frames = Vec::new();
    let mut json = Vec::new();
    for i in 0..FRAMES {
        let header = Header { stamp: Time { sec: 100 + i as i32, nanosec: 5 }, frame_id: "bag_camera".into() };
        let scene = maker.next(&header).unwrap();
        let info = camera_info(header.clone(), 640, 480, 525.0);
        let (data_file, png_file) = (format!("frame_{i}.rgb"), format!("frame_{i}.png"));
        let img = &scene.image;
        std::fs::write(dir.join(&data_file), &img.data).unwrap();
        image::save_buffer(dir.join(&png_file), &img.data, img.width, img.height, image::ColorType::Rgb8).unwrap();
        let meta = Image { data: Vec::new(), ..img.clone() };
        json.push(serde_json::json!({
            "image": meta, "data_file": data_file, "png_file": png_file, "detections": scene.detections,
            "camera_info": info, "truth_keypoints": scene.keypoints, "truth_skeletons": scene.skeletons,
        }));
        frames.push((scene, info));
    }
    std::fs::write(dir.join("frames.json"), serde_json::to_string(&json).unwrap()).unwrap();
    frames
}

fn write_bag(frames: &Path, out: &Path, args: &[&str]) {
    let status = Command::new(repo().join(".venv/bin/python3"))
        .arg(repo().join("tests/peers/write_bag.py"))
        .arg(frames)
        .arg(out)
        .args(args)
        .status()
        .expect("running write_bag.py (scripts/test-all makes .venv)");
    assert!(status.success(), "write_bag.py {args:?}");
}

/// Runs `inn3d_bag eval` and returns (success, stdout + stderr, the JSON report when written).
/// The model comes as `--model-dir <models> --category chair` (the directory of all models).
fn eval(bag: &Path, report: &Path) -> (bool, String, Option<Value>) {
    let model = bundled_model();
    let (models, category) = (model.parent().unwrap(), model.file_name().unwrap().to_str().unwrap());
    let out = Command::new(env!("CARGO_BIN_EXE_inn3d_bag"))
        .arg("eval")
        .arg(bag)
        .args(["--model-dir", &models.display().to_string(), "--category", category, "--json"])
        .arg(report)
        .arg("--plots")
        .arg(report.with_extension("plots"))
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!text.contains("panicked"), "inn3d_bag panicked: {text}");
    let json = std::fs::read_to_string(report).ok().map(|t| serde_json::from_str(&t).unwrap());
    (out.status.success(), text, json)
}

fn file_with_ext(dir: &Path, ext: &str) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == ext))
        .unwrap_or_else(|| panic!("no .{ext} in {}", dir.display()))
}

#[test]
fn mcap_and_sqlite_bags_evaluate_alike_and_like_the_live_node() {
    let root = std::env::temp_dir().join(format!("inn3d-bags-{}", std::process::id()));
    let frames_dir = root.join("frames");
    let frames = write_frames(&frames_dir);
    let (mcap_bag, db3_bag) = (root.join("bag_mcap"), root.join("bag_db3"));
    write_bag(&frames_dir, &mcap_bag, &["--storage", "mcap", "--distro", "jazzy", "--compressed"]);
    write_bag(&frames_dir, &db3_bag, &["--storage", "sqlite3", "--distro", "humble"]);

    let (ok, text, mcap) = eval(&mcap_bag, &root.join("mcap.json"));
    assert!(ok, "{text}");
    eprintln!("{text}");
    let (ok, text, db3) = eval(&db3_bag, &root.join("db3.json"));
    assert!(ok, "{text}");
    let (mcap, db3) = (mcap.unwrap(), db3.unwrap());
    assert_eq!((mcap["storage"].as_str(), db3["storage"].as_str()), (Some("mcap"), Some("sqlite3")));
    assert_eq!(mcap["frames"], FRAMES, "{mcap:#}");
    assert_eq!(mcap["objects"], 2 * FRAMES);
    assert_eq!(mcap["skipped"], serde_json::json!({}), "a clean bag skips nothing");
    assert_eq!(mcap["frame_reports"], db3["frame_reports"], "MCAP (PNG) and sqlite3 (raw) bags answer differently");
    assert_eq!(mcap["metrics"], db3["metrics"]);
    let pck = mcap["metrics"]["pck_0_1"].as_f64().unwrap();
    assert_eq!(mcap["metrics"]["objects_with_truth"], 2 * FRAMES);
    assert!(pck >= 0.15, "PCK@0.1 {pck} against the bag's ground truth");
    let m = &mcap["metrics"];
    for key in ["rmse_average_recall", "azimuth_within_30deg", "azimuth_median_deg"] {
        assert!(m[key].as_f64().is_some_and(f64::is_finite), "{key}: {m:#}");
    }
    assert!((0.0..=180.0).contains(&m["azimuth_median_deg"].as_f64().unwrap()), "{m:#}");
    let latency = &mcap["latency"];
    assert_eq!(latency["per_frame_ms"].as_array().unwrap().len(), FRAMES, "{latency:#}");
    assert!(latency["p50_ms"].as_f64().unwrap() > 0.0);
    for plot in ["errors_over_time.png", "angles_over_time.png", "rmse_recall.png"] {
        let bytes = std::fs::read(root.join("mcap.plots").join(plot)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{plot} is a PNG");
    }

    // The live path: the same frames over DDS to inn3d_node.
    let live = live_answers(&frames);
    let reports = mcap["frame_reports"].as_array().unwrap();
    let mut compared = 0;
    for answer in &live {
        let Some(report) = reports.iter().find(|r| r["stamp_ns"] == answer.header.stamp.as_nanos()) else { continue };
        for (o, r) in answer.objects.iter().zip(report["objects"].as_array().unwrap()) {
            assert_eq!(r["detection_id"], o.detection_id.as_str());
            let points: Vec<[f64; 2]> = serde_json::from_value(r["keypoints"].clone()).unwrap();
            for (p, q) in o.points.iter().zip(&points) {
                assert!((p.x - q[0]).abs() < 1e-6 && (p.y - q[1]).abs() < 1e-6, "live {p:?} vs bag {q:?}");
            }
        }
        compared += 1;
    }
    assert!(compared + 1 >= FRAMES, "only {compared} live answers to compare");
    eprintln!("bag eval: MCAP = sqlite3 = live for {compared} frames, PCK@0.1 {pck:.3}");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn bad_messages_and_truncated_bags_are_counted_not_fatal() {
    let root = std::env::temp_dir().join(format!("inn3d-bad-bags-{}", std::process::id()));
    let frames_dir = root.join("frames");
    write_frames(&frames_dir);
    let bad = root.join("bad_mcap");
    write_bag(&frames_dir, &bad, &["--storage", "mcap", "--bad"]);
    let (ok, text, report) = eval(&bad, &root.join("bad.json"));
    assert!(ok, "{text}");
    let report = report.unwrap();
    let skipped = &report["skipped"];
    assert_eq!(skipped["unused_topic:/chatter"], FRAMES, "{skipped:#}");
    assert_eq!(skipped["unsupported_type:/camera_info:std_msgs/msg/String"], FRAMES, "{skipped:#}");
    assert_eq!(skipped["corrupt_cdr:detections"], 1, "{skipped:#}");
    assert_eq!(skipped["out_of_order_image"], 1, "{skipped:#}");
    assert_eq!(report["frames"], FRAMES, "every frame still evaluated: {text}");

    // Truncated: the MCAP file cut at 60 %, the sqlite3 file cut at 60 %.
    for (storage, ext) in [("mcap", "mcap"), ("sqlite3", "db3")] {
        let bag = root.join(format!("cut_{storage}"));
        write_bag(&frames_dir, &bag, &["--storage", storage]);
        let file = file_with_ext(&bag, ext);
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() * 6 / 10]).unwrap();
        let (ok, text, report) = eval(&bag, &root.join(format!("cut_{storage}.json")));
        match report {
            // Read up to the cut: fewer frames, and the report says where reading stopped.
            Some(r) if ok => {
                assert!(r["read"]["stopped"].as_str().is_some_and(|s| s.contains(ext)), "{storage}: {r:#}");
                assert!(r["frames"].as_u64().unwrap() < FRAMES as u64, "{storage}: {text}");
            }
            // Or nothing readable: a clear error naming the file.
            _ => assert!(!ok && text.contains(&file.display().to_string()), "{storage}: {text}"),
        }
        eprintln!(
            "truncated {storage}: {}",
            text.lines().filter(|l| l.contains("stopped") || l.contains("Error")).collect::<Vec<_>>().join(" / ")
        );
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_played_bag_is_answered_by_a_live_node_on_sim_time() {
    let domain = 74;
    let root = std::env::temp_dir().join(format!("inn3d-play-{}", std::process::id()));
    let frames_dir = root.join("frames");
    write_frames(&frames_dir);
    let bag = root.join("bag");
    write_bag(&frames_dir, &bag, &["--storage", "sqlite3"]);

    let (_ctx, mut listener) = test_node(domain, "inn3d_test_play");
    let answers_sub = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/keypoints");
    let diag_sub = reliable_sub::<inn3d_msgs::diagnostic_msgs::DiagnosticArray>(&mut listener, "/diagnostics");
    spin(&mut listener);
    let params = [
        ("model_dir", bundled_model().display().to_string()),
        ("use_sim_time", "true".into()),
        ("input_reliability", "reliable".into()),
        ("diagnostics_period", "0.2".into()),
    ];
    let _node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &params);
    let play = Command::new(env!("CARGO_BIN_EXE_inn3d_bag"))
        .arg("play")
        .arg(&bag)
        .args(["--clock", "--rate", "2.0", "--start-delay", "3.0"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&play.stdout);
    assert!(play.status.success(), "{text}{}", String::from_utf8_lossy(&play.stderr));
    let (mut answers, mut diags) = (Vec::new(), Vec::new());
    poll_until(Duration::from_secs(5), || {
        drain(&answers_sub, &mut answers);
        drain(&diag_sub, &mut diags);
        answers.len() >= FRAMES
    });
    std::fs::remove_dir_all(&root).ok();
    eprintln!("{text}");
    let stamps: Vec<i64> = answers.iter().map(|a| a.header.stamp.as_nanos()).collect();
    let expected: Vec<i64> = (0..FRAMES as i64).map(|i| (100 + i) * 1_000_000_000 + 5).collect();
    assert_eq!(stamps, expected, "every played frame answered, in order, with its recorded stamp");
    // On sim time the node's own clock is the bag's: write_bag.py logs from t = 1 s on.
    let sim = diags.iter().map(|d| d.header.stamp.as_nanos()).filter(|&s| s > 0).collect::<Vec<_>>();
    assert!(!sim.is_empty(), "diagnostics stamped with /clock time");
    assert!(sim.iter().all(|&s| s < 10_000_000_000), "diagnostics stamps {sim:?} are not the bag's clock");
}

/// Publishes `frames` over DDS to a live inn3d_node and returns its keypoint answers.
fn live_answers(frames: &[(Scene, CameraInfo)]) -> Vec<ObjectKeypointsArray> {
    let domain = 72;
    let (_ctx, mut node) = test_node(domain, "inn3d_test_bag_live");
    let image_pub = ros::publisher::<Image>(&mut node, "/image", ros::output_qos(10)).unwrap();
    let det_pub = ros::publisher::<Detection2DArray>(&mut node, "/detections", ros::output_qos(10)).unwrap();
    let info_pub = ros::publisher::<CameraInfo>(&mut node, "/camera_info", ros::output_qos(10)).unwrap();
    let answers_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/keypoints");
    spin(&mut node);
    let model = ("model_dir", bundled_model().display().to_string());
    let _node = spawn_with(
        "inn3d_node",
        env!("CARGO_BIN_EXE_inn3d_node"),
        domain,
        &[model, ("input_reliability", "reliable".into())],
    );
    std::thread::sleep(Duration::from_secs(3));
    let mut answers = Vec::new();
    for (scene, info) in frames {
        info_pub.publish(info.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        det_pub.publish(scene.detections.clone()).unwrap();
        image_pub.publish(scene.image.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        drain(&answers_sub, &mut answers);
    }
    poll_until(Duration::from_secs(5), || {
        drain(&answers_sub, &mut answers);
        answers.len() >= frames.len()
    });
    answers
}
