//! Crash-only restarts (issue 37, item 6): under a 30 Hz camera stream, the node, the detector and
//! the camera are each killed with SIGKILL mid-stream and started again; answers resume. Over DDS,
//! and with the frames over iceoryx2 shared memory, where a killed process leaves its ports
//! behind (the next start must clean them up or reuse them, never block on them). The time from
//! the new process's start to the first answer is printed for each.

mod common;

use std::time::{Duration, Instant};

use common::*;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use inn3d_msgs::vision_msgs::Detection2DArray;
use ros2_client::dds::Subscription;

/// A restart must answer within this (the issue's target is 1 s; printed, not asserted: start-up
/// on a loaded 2-core machine varies).
const RESUME_BOUND: Duration = Duration::from_secs(20);

/// Waits for the first new answer on `sub`; how long after `since`.
fn first_answer<M: inn3d_msgs::RosMessage + 'static>(sub: &Subscription<M>, since: Instant) -> Option<Duration> {
    let mut seen: Vec<M> = Vec::new();
    drain(sub, &mut seen);
    seen.clear();
    poll_until(RESUME_BOUND, || {
        drain(sub, &mut seen);
        !seen.is_empty()
    })
    .then(|| since.elapsed())
}

/// Kills `proc` with SIGKILL, waits for it to be gone, and gives the seconds in between to
/// anything it had in flight.
fn kill(proc: &mut Proc) {
    proc.0.kill().expect("SIGKILL");
    proc.0.wait().expect("reaped");
    std::thread::sleep(Duration::from_millis(300));
}

fn node_args(model: &str, iceoryx2: Option<&str>) -> Vec<String> {
    let mut args = vec!["-p".into(), format!("model_dir:={model}")];
    if let Some(service) = iceoryx2 {
        args.extend(["-p".into(), "image_transport:=iceoryx2".into()]);
        args.extend(["-p".into(), format!("iceoryx2_image_service:={service}")]);
    }
    args
}

fn camera_args(model: &str, iceoryx2: Option<&str>) -> Vec<String> {
    let mut args = vec!["-p".into(), format!("model_dir:={model}"), "-p".into(), "rate:=30.0".into()];
    args.extend(["-p".into(), "frames:=0".into()]);
    if let Some(service) = iceoryx2 {
        args.extend(["-p".into(), "transport:=iceoryx2".into()]);
        args.extend(["-p".into(), format!("iceoryx2_service:={service}")]);
    }
    args
}

fn start(bin: &'static str, exe: &str, domain: u16, args: &[String]) -> (Proc, Instant) {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    (spawn(bin, exe, domain, &args), Instant::now())
}

/// Kills and restarts the node, then the camera, under the stream; `iceoryx2` names the frames'
/// shared-memory service when they go that way.
fn node_and_camera_restart(domain: u16, iceoryx2: Option<&str>) {
    let model = bundled_model().display().to_string();
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_crash");
    let answers = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/keypoints");
    spin(&mut listener);
    let (node_exe, camera_exe) = (env!("CARGO_BIN_EXE_inn3d_node"), env!("CARGO_BIN_EXE_mock_camera"));
    let (mut node, started) = start("inn3d_node", node_exe, domain, &node_args(&model, iceoryx2));
    let (mut camera, _) = start("mock_camera", camera_exe, domain, &camera_args(&model, iceoryx2));
    let first = first_answer(&answers, started).expect("answers from the first node");
    eprintln!("{}: first node, start → first answer {first:?}", label(iceoryx2));

    kill(&mut node);
    let (_node, restarted) = start("inn3d_node", node_exe, domain, &node_args(&model, iceoryx2));
    let resumed = first_answer(&answers, restarted).expect("answers after the node's SIGKILL and restart");
    eprintln!("{}: node killed, restart → first answer {resumed:?}", label(iceoryx2));

    kill(&mut camera);
    let (_camera, restarted) = start("mock_camera", camera_exe, domain, &camera_args(&model, iceoryx2));
    let resumed = first_answer(&answers, restarted).expect("answers after the camera's SIGKILL and restart");
    eprintln!("{}: camera killed, restart → first answer {resumed:?}", label(iceoryx2));
}

fn label(iceoryx2: Option<&str>) -> &'static str {
    if iceoryx2.is_some() { "iceoryx2 frames" } else { "DDS frames" }
}

#[test]
fn the_node_and_the_camera_restart_after_sigkill_over_dds() {
    node_and_camera_restart(81, None);
}

#[test]
fn the_node_and_the_camera_restart_after_sigkill_over_iceoryx2() {
    let service = format!("inn3d_test/crash{}/image", std::process::id());
    node_and_camera_restart(82, Some(&service));
}

#[test]
fn the_detector_restarts_after_sigkill() {
    let domain = 83;
    let model = bundled_model().display().to_string();
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_crash_detector");
    let detections = reliable_sub::<Detection2DArray>(&mut listener, "/detector/detections");
    spin(&mut listener);
    let exe = env!("CARGO_BIN_EXE_inn3d_detector");
    let args: Vec<String> = ["-r", "detections:=/detector/detections"].map(String::from).to_vec();
    let (mut detector, started) = start("inn3d_detector", exe, domain, &args);
    let (_camera, _) = start("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_args(&model, None));
    let first = first_answer(&detections, started).expect("detections from the first detector");
    eprintln!("detector: start → first answer {first:?}");
    kill(&mut detector);
    let (_detector, restarted) = start("inn3d_detector", exe, domain, &args);
    let resumed = first_answer(&detections, restarted).expect("detections after the detector's SIGKILL and restart");
    eprintln!("detector: killed, restart → first answer {resumed:?}");
}
