//! Frames over iceoryx2 shared memory: mock_camera sends its images over iceoryx2 (detections,
//! camera_info and ground truth over DDS), inn3d_node takes them from there and republishes each
//! processed frame with its results on another iceoryx2 service, read at once by this test (the
//! Rust `ResultsSubscriber`) and by an independent peer, the PyPI `iceoryx2` binding
//! (`iceoryx2_peer.py`, which knows only the documented layout). Checked: the peer reads the
//! same records as Rust and as the node's DDS `keypoints`, the pixels are the camera's (re-rendered
//! here from the same seed), the keypoints are close to the ground truth. Also: a publisher that
//! was killed leaves nothing that stops the next one, and a /dev/shm too small is a clear error.

mod common;

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::bag_eval::pck;
use inn3d_node::scene::SceneMaker;
use inn3d_node::shm::dead_processes;
use inn3d_node::shm::frames::FrameSubscriber;
use inn3d_node::shm::layout::ObjectRecord;
use inn3d_node::shm::results::ResultsSubscriber;
use serde::Deserialize;

const FRAMES: usize = 12;

#[derive(Debug, Deserialize)]
struct PeerFrame {
    stamp: [i64; 2],
    sequence: u64,
    width: u32,
    height: u32,
    encoding: String,
    frame_id: String,
    category: String,
    pixel_sum: u64,
    objects: Vec<PeerObject>,
}

#[derive(Debug, Deserialize)]
struct PeerObject {
    track_id: u32,
    detection_id: String,
    keypoints_2d: Vec<[f64; 2]>,
    points_3d: Vec<[f64; 3]>,
    position: [f64; 3],
}

fn stamp_key(sec: i64, nanosec: i64) -> i64 {
    sec * 1_000_000_000 + nanosec
}

/// Services of this test run only.
fn service(name: &str) -> String {
    format!("inn3d/test{}/{name}", std::process::id())
}

#[test]
fn frames_in_over_iceoryx2_results_out_to_rust_and_python_peers() {
    let domain = 75;
    let model = bundled_model();
    let (image_service, results_service) = (service("image"), service("results"));
    let (_ctx, mut node) = test_node(domain, "inn3d_iceoryx2_test");
    let keypoints_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/keypoints");
    let gt_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/ground_truth/keypoints");
    let diag_sub = reliable_sub::<DiagnosticArray>(&mut node, "/diagnostics");
    spin(&mut node);

    let _node = spawn_with(
        "inn3d_node",
        env!("CARGO_BIN_EXE_inn3d_node"),
        domain,
        &[
            ("model_dir", model.display().to_string()),
            ("image_transport", "iceoryx2".into()),
            ("iceoryx2_image_service", image_service.clone()),
            ("iceoryx2_results_service", results_service.clone()),
        ],
    );
    let results = ResultsSubscriber::new("inn3d_test_consumer", &results_service).expect("results subscriber");
    let out = tempfile::tempdir().unwrap();
    let peer_json = out.path().join("peer.json");
    let python = repo().join(".venv/bin/python3");
    assert!(python.exists(), "{} is missing: scripts/test-all creates it", python.display());
    let mut peer = Proc(
        Command::new(python)
            .arg(repo().join("tests/peers/iceoryx2_peer.py"))
            .args([&results_service, &FRAMES.to_string(), &peer_json.display().to_string(), "90"])
            .stdout(Stdio::inherit())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python iceoryx2 peer"),
        "iceoryx2_peer.py",
    );
    // Enough frames that the peer sees FRAMES of them after it subscribed and DDS matched.
    let _camera = spawn_with(
        "mock_camera",
        env!("CARGO_BIN_EXE_mock_camera"),
        domain,
        &[
            ("model_dir", model.display().to_string()),
            ("transport", "iceoryx2".into()),
            ("iceoryx2_service", image_service.clone()),
            ("rate", "3.0".into()),
            ("frames", (FRAMES + 8).to_string()),
            ("start_delay", "3.0".into()),
        ],
    );

    let (mut answers, mut truth, mut diags) = (Vec::new(), Vec::new(), Vec::new());
    let mut rust_seen: BTreeMap<i64, Vec<ObjectRecord>> = BTreeMap::new();
    let peer_done = poll_until(Duration::from_secs(90), || {
        drain(&keypoints_sub, &mut answers);
        drain(&gt_sub, &mut truth);
        drain(&diag_sub, &mut diags);
        while let Some(sample) = results.receive().expect("receive results") {
            let f = &sample.header().frame;
            let objects = sample.objects().expect("our record layout").to_vec();
            rust_seen.insert(stamp_key(f.stamp_sec as i64, f.stamp_nanosec as i64), objects);
        }
        matches!(peer.0.try_wait(), Ok(Some(_)))
    });
    assert!(peer_done, "the Python peer did not finish");
    assert!(peer.0.wait().unwrap().success(), "the Python peer failed");
    std::thread::sleep(Duration::from_millis(500));
    drain(&keypoints_sub, &mut answers);
    drain(&gt_sub, &mut truth);
    drain(&diag_sub, &mut diags);

    let peer: Vec<PeerFrame> = serde_json::from_slice(&std::fs::read(&peer_json).unwrap()).unwrap();
    assert_eq!(peer.len(), FRAMES, "the peer read {} frames", peer.len());
    let answers: BTreeMap<i64, &ObjectKeypointsArray> =
        answers.iter().map(|a| (a.header.stamp.as_nanos(), a)).collect();
    let truth: BTreeMap<i64, &ObjectKeypointsArray> = truth.iter().map(|t| (t.header.stamp.as_nanos(), t)).collect();

    // The camera's frames, re-rendered from its seed (mock_camera's defaults).
    let model_json = ModelJson::read(&model.join(MODEL_JSON)).unwrap();
    let mut scenes = SceneMaker::new(model_json, 640, 480, 1, 1000).unwrap();
    let max_sequence = peer.iter().map(|f| f.sequence).max().unwrap();
    let pixel_sums: Vec<u64> = (0..=max_sequence)
        .map(|_| scenes.next(&Header::default()).unwrap().image.data.iter().map(|&b| b as u64).sum())
        .collect();

    let mut pcks = Vec::new();
    for f in &peer {
        let key = stamp_key(f.stamp[0], f.stamp[1]);
        assert_eq!((f.width, f.height, f.encoding.as_str()), (640, 480, "rgb8"));
        assert_eq!(f.frame_id, "camera_optical_frame");
        assert_eq!(f.category, "chair");
        assert_eq!(f.pixel_sum, pixel_sums[f.sequence as usize], "frame {}: pixels", f.sequence);
        assert_eq!(f.objects.len(), 1, "frame {}: one object", f.sequence);
        let rust = rust_seen.get(&key).unwrap_or_else(|| panic!("Rust consumer missed frame {}", f.sequence));
        let dds = answers.get(&key).unwrap_or_else(|| panic!("no DDS keypoints for frame {}", f.sequence));
        let gt = truth.get(&key).unwrap_or_else(|| panic!("no ground truth for frame {}", f.sequence));
        for ((p, r), d) in f.objects.iter().zip(rust).zip(&dds.objects) {
            let n = r.num_keypoints as usize;
            assert_eq!(p.track_id, r.track_id);
            assert_eq!(p.detection_id, d.detection_id);
            assert_eq!(p.position, r.position);
            assert_eq!(p.points_3d, r.points_3d[..n]);
            assert_eq!(p.keypoints_2d, r.keypoints_2d[..n], "Python and Rust read the same record");
            let dds_points: Vec<[f64; 2]> = d.points.iter().map(|q| [q.x, q.y]).collect();
            assert_eq!(p.keypoints_2d, dds_points, "iceoryx2 and DDS carry the same keypoints");
            let t = gt.objects.iter().find(|t| t.detection_id == d.detection_id).expect("truth of the object");
            pcks.push(pck(d, t));
        }
    }
    let mean_pck = pcks.iter().sum::<f64>() / pcks.len() as f64;
    eprintln!("iceoryx2 path: {} frames, PCK@0.1 {mean_pck:.3} against the ground truth", peer.len());
    assert!(mean_pck >= 0.25, "PCK@0.1 {mean_pck:.3}");
    for key in ["skipped_iceoryx2_receive", "skipped_iceoryx2_publish", "skipped_image_encoding"] {
        assert_eq!(diagnostic(&diags, key), None, "{key}");
    }
}

/// Runs mock_camera over iceoryx2 for `frames` frames (0: until killed), stderr captured.
fn camera(service: &str, frames: usize) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mock_camera"));
    cmd.args(["--ros-args", "-p", "transport:=iceoryx2", "-p", "rate:=20.0"])
        .args(["-p", &format!("frames:={frames}"), "-p", &format!("iceoryx2_service:={service}")])
        .args(["-p", &format!("model_dir:={}", bundled_model().display())])
        .env("ROS_DOMAIN_ID", "76")
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

#[test]
fn a_killed_publisher_is_cleaned_up_and_the_next_one_is_received() {
    let service = service("restart");
    let frames = FrameSubscriber::new("inn3d_test_frames", &service).unwrap();
    let received = |count: &mut usize| {
        while let Some(f) = frames.receive().unwrap() {
            assert_eq!(f.view().unwrap().width, 640);
            *count += 1;
        }
    };
    let mut first = Proc(camera(&service, 0).spawn().unwrap(), "mock_camera");
    let mut n = 0;
    assert!(poll_until(Duration::from_secs(60), || {
        received(&mut n);
        n >= 3
    }));
    let pid = first.0.id() as i32;
    first.0.kill().unwrap(); // SIGKILL: no chance to clean up
    first.0.wait().unwrap();
    assert!(dead_processes().contains(&pid), "the killed camera left its iceoryx2 node behind");
    let second = camera(&service, 10).spawn().unwrap();
    let mut m = 0;
    poll_until(Duration::from_secs(60), || {
        received(&mut m);
        m >= 5
    });
    let output = second.wait_with_output().unwrap();
    let output = String::from_utf8_lossy(&output.stdout).into_owned() + &String::from_utf8_lossy(&output.stderr);
    assert!(m >= 5, "{m} frames from the second camera: {output}");
    assert!(!dead_processes().contains(&pid), "the dead camera's resources are gone: {output}");
}

#[test]
fn a_dev_shm_too_small_for_the_frames_is_a_clear_error() {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !(root && Command::new("unshare").args(["-m", "true"]).status().is_ok_and(|s| s.success())) {
        eprintln!("skipped: needs root and unshare -m to mount a small /dev/shm");
        return;
    }
    let cmd = camera(&service("small"), 1);
    let exe = cmd.get_program().to_string_lossy().into_owned();
    let args: Vec<String> = cmd.get_args().map(|a| format!("'{}'", a.to_string_lossy())).collect();
    let script = format!("mount -t tmpfs -o size=2m tmpfs /dev/shm && exec {exe} {}", args.join(" "));
    let output =
        Command::new("unshare").args(["-m", "bash", "-c", &script]).env("ROS_DOMAIN_ID", "76").output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "mock_camera started with a 2 MiB /dev/shm: {stderr}");
    assert!(stderr.contains("/dev/shm has") && stderr.contains("MiB free") && stderr.contains("shm-size"), "{stderr}");
}
