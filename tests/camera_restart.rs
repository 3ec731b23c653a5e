//! A publisher that disappears and comes back: one mock camera runs and exits, a second one (other
//! scenes, a new DDS participant) starts later; the node, still running, serves both.

mod common;

use std::collections::BTreeSet;
use std::time::Duration;

use common::*;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::Skeleton3DArray;

const FRAMES: usize = 6;

#[test]
fn node_serves_a_camera_that_goes_away_and_a_new_one() {
    let domain = 64;
    let model = ("model_dir", bundled_model().display().to_string());
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_restart");
    let answers_sub = reliable_sub::<Skeleton3DArray>(&mut listener, "/skeletons");
    let truth_sub = reliable_sub::<Skeleton3DArray>(&mut listener, "/ground_truth/skeletons");
    let diag_sub = reliable_sub::<DiagnosticArray>(&mut listener, "/diagnostics");
    spin(&mut listener);
    let mut node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, std::slice::from_ref(&model));

    let (mut answers, mut truth, mut diags) = (Vec::new(), Vec::new(), Vec::new());
    let mut stamps_of_camera = Vec::new();
    for (seed, delay) in [(1000, "3.0"), (5000, "1.0")] {
        let camera_params = [
            model.clone(),
            ("seed", seed.to_string()),
            ("frames", FRAMES.to_string()),
            ("rate", "4.0".into()),
            ("start_delay", delay.into()),
        ];
        let mut camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);
        let before = truth.len();
        let done = poll_until(Duration::from_secs(30), || {
            drain(&truth_sub, &mut truth);
            camera.0.try_wait().unwrap().is_some()
        });
        assert!(done, "mock_camera (seed {seed}) did not finish");
        std::thread::sleep(Duration::from_millis(500));
        drain(&truth_sub, &mut truth);
        let stamps: BTreeSet<i64> = truth[before..].iter().map(|t| t.header.stamp.as_nanos()).collect();
        assert!(stamps.len() >= FRAMES - 1, "ground truth of camera {seed}: {} frames", stamps.len());
        stamps_of_camera.push(stamps);
        // The camera's participant is gone now; the node must notice nothing worse than silence.
        std::thread::sleep(Duration::from_secs(1));
    }
    poll_until(Duration::from_secs(5), || {
        drain(&answers_sub, &mut answers);
        drain(&diag_sub, &mut diags);
        let answered: BTreeSet<i64> = answers.iter().map(|a| a.header.stamp.as_nanos()).collect();
        stamps_of_camera.iter().all(|s| s.is_subset(&answered))
    });
    assert!(node.0.try_wait().unwrap().is_none(), "the node exited");
    let answered: BTreeSet<i64> = answers.iter().map(|a| a.header.stamp.as_nanos()).collect();
    for (k, stamps) in stamps_of_camera.iter().enumerate() {
        let served = stamps.intersection(&answered).count();
        eprintln!("camera {k}: {served} of {} frames answered", stamps.len());
        // Best-effort images: allow one lost frame per camera.
        assert!(served + 1 >= stamps.len(), "camera {k}: {served} of {} frames answered", stamps.len());
    }
    let images_in = diagnostic(&diags, "images_in").and_then(|v| v.parse::<usize>().ok()).unwrap_or(0);
    // Diagnostics come at 1 Hz: the newest may predate the last frames of the second camera.
    assert!(images_in > FRAMES, "diagnostics count {images_in} images");
}
