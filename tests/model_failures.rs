//! The model as bad input: a missing model directory stops the node at start-up with the path in
//! the error; a model whose outputs are NaN (a weight poisoned by `poison_model.py`) makes every
//! object a counted `non_finite_output` skip while the node keeps answering every frame.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;

#[test]
fn a_missing_model_directory_is_a_clear_start_up_error() {
    let missing = std::env::temp_dir().join("inn3d-no-such-model");
    let out = Command::new(env!("CARGO_BIN_EXE_inn3d_node"))
        .args(["--ros-args", "-p", &format!("model_dir:={}", missing.display())])
        .env("ROS_DOMAIN_ID", "69")
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&missing.display().to_string()), "the error names the directory: {err}");
}

#[test]
fn nan_model_outputs_are_counted_and_every_frame_still_answered() {
    let domain = 70;
    let poisoned = std::env::temp_dir().join(format!("inn3d-nan-model-{}", std::process::id()));
    let status = Command::new(repo().join(".venv/bin/python3"))
        .arg(repo().join("tests/peers/poison_model.py"))
        .arg(bundled_model())
        .arg(&poisoned)
        .status()
        .expect("running poison_model.py (scripts/test-all makes .venv)");
    assert!(status.success());

    let (_ctx, mut listener) = test_node(domain, "inn3d_test_nan_model");
    let answers_sub = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/keypoints");
    let truth_sub = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/ground_truth/keypoints");
    let diag_sub = reliable_sub::<DiagnosticArray>(&mut listener, "/diagnostics");
    spin(&mut listener);
    let mut node = spawn_with(
        "inn3d_node",
        env!("CARGO_BIN_EXE_inn3d_node"),
        domain,
        &[("model_dir", poisoned.display().to_string())],
    );
    let camera_params = [
        ("model_dir", bundled_model().display().to_string()),
        ("frames", "6".into()),
        ("rate", "4.0".into()),
        ("start_delay", "3.0".into()),
    ];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);
    let (mut answers, mut truth, mut diags) = (Vec::new(), Vec::new(), Vec::new());
    poll_until(Duration::from_secs(30), || {
        drain(&answers_sub, &mut answers);
        drain(&truth_sub, &mut truth);
        drain(&diag_sub, &mut diags);
        let skipped = diagnostic(&diags, "skipped_non_finite_output").and_then(|v| v.parse::<usize>().ok());
        answers.len() >= 5 && skipped.unwrap_or(0) >= 5
    });
    std::fs::remove_dir_all(&poisoned).ok();
    assert!(node.0.try_wait().unwrap().is_none(), "the node exited");
    assert!(
        answers.len() + 1 >= truth.len() && answers.len() >= 5,
        "{} answers for {} frames",
        answers.len(),
        truth.len()
    );
    assert!(answers.iter().all(|a| a.objects.is_empty()), "a NaN result was published");
    let skipped = diagnostic(&diags, "skipped_non_finite_output");
    assert!(skipped.as_deref().and_then(|v| v.parse::<usize>().ok()).unwrap_or(0) >= 5, "diagnostics: {skipped:?}");
}
