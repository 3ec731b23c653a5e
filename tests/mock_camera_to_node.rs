//! mock_camera → inn3d_node → this test's subscriber, three processes on one loopback DDS
//! domain: the node's keypoints and skeletons are checked against the mock camera's ground
//! truth (rendered objects the model never saw), stamps and frame ids against the inputs, and
//! the markers for well-formedness.

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use common::*;
use inn3d_model::metrics;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::visualization_msgs::{Marker, MarkerArray};
use nalgebra::{Matrix3xX, Quaternion, UnitQuaternion};

const FRAMES: usize = 30;

#[test]
fn node_lifts_mock_camera_objects_close_to_ground_truth() {
    let domain = 61;
    let model = bundled_model();
    let category = inn3d_model::contract::ModelJson::read(&model.join("model.json")).unwrap().category;
    let model_arg = format!("model_dir:={}", model.display());
    let (_ctx, mut node) = test_node(domain, "inn3d_test_listener");
    let keypoints_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/keypoints");
    let skeletons_sub = reliable_sub::<Skeleton3DArray>(&mut node, "/skeletons");
    let markers_sub = reliable_sub::<MarkerArray>(&mut node, "/markers");
    let gt_kp_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/ground_truth/keypoints");
    let gt_sk_sub = reliable_sub::<Skeleton3DArray>(&mut node, "/ground_truth/skeletons");
    let diag_sub = reliable_sub::<DiagnosticArray>(&mut node, "/diagnostics");
    spin(&mut node);

    // Every frame of these scenes draws new objects, so no track is one object over time: the
    // per-frame lift is scored here with the track filter off (`node/tests/steady_poses.rs` has it on).
    let node_args = ["-p", &model_arg, "-p", "smoothing:=false"];
    let _node = spawn("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &node_args);
    let frames = format!("frames:={FRAMES}");
    let mut camera_args =
        vec!["-p", &model_arg, "-p", "rate:=4.0", "-p", &frames, "-p", "start_delay:=3.0", "-p", "objects:=2"];
    // INN3D_TEST_MESH_LIBRARY=LIB: scenes of the library's held-out meshes (`inn3d meshes import`).
    let meshes = std::env::var("INN3D_TEST_MESH_LIBRARY").map(|l| format!("mesh_library:={l}"));
    if let Ok(arg) = &meshes {
        camera_args.extend(["-p", arg]);
    }
    let _camera = spawn("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_args);

    let mut kps: Vec<ObjectKeypointsArray> = Vec::new();
    let mut sks: Vec<Skeleton3DArray> = Vec::new();
    let mut mks: Vec<MarkerArray> = Vec::new();
    let mut gkp: Vec<ObjectKeypointsArray> = Vec::new();
    let mut gsk: Vec<Skeleton3DArray> = Vec::new();
    let mut diags: Vec<DiagnosticArray> = Vec::new();
    poll_until(Duration::from_secs(60), || {
        drain(&keypoints_sub, &mut kps);
        drain(&skeletons_sub, &mut sks);
        drain(&markers_sub, &mut mks);
        drain(&gt_kp_sub, &mut gkp);
        drain(&gt_sk_sub, &mut gsk);
        drain(&diag_sub, &mut diags);
        gkp.len() >= FRAMES && kps.len() >= FRAMES && sks.len() >= FRAMES && mks.len() >= FRAMES
    });
    let counts = (kps.len(), sks.len(), mks.len(), gkp.len(), gsk.len(), diags.len());
    assert!(
        gkp.len() >= FRAMES / 2,
        "ground truth of {} frames arrived; (kp, sk, markers, gt kp, gt sk, diag) {counts:?}",
        gkp.len()
    );
    // Best-effort image transport may drop a frame; most must be answered.
    assert!(kps.len() * 10 >= gkp.len() * 8, "{} of {} frames answered", kps.len(), gkp.len());

    let truth: BTreeMap<_, _> = gkp.iter().map(|g| ((g.header.stamp.as_nanos()), g)).collect();
    let truth_3d: BTreeMap<_, _> = gsk.iter().map(|g| ((g.header.stamp.as_nanos()), g)).collect();
    let mut pck = Vec::new();
    for answer in &kps {
        let stamp = answer.header.stamp.as_nanos();
        let gt = truth.get(&stamp).unwrap_or_else(|| panic!("answer stamp {stamp} is no input stamp"));
        assert_eq!(answer.header.frame_id, "camera_optical_frame");
        assert_eq!(answer.objects.len(), gt.objects.len(), "one result per detection");
        for (o, g) in answer.objects.iter().zip(&gt.objects) {
            assert_eq!(o.detection_id, g.detection_id);
            assert_eq!(o.header, answer.header);
            assert_eq!(o.names, g.names);
            pck.push(inn3d_node::bag_eval::pck(o, g));
        }
    }
    let mut rmse = Vec::new();
    let mut rotation_ok = Vec::new();
    for answer in &sks {
        let stamp = answer.header.stamp.as_nanos();
        let gt = truth_3d.get(&stamp).expect("3D ground truth for every answer");
        for (s, g) in answer.skeletons.iter().zip(&gt.skeletons) {
            assert!(s.metric, "camera_info was published, so poses are metric");
            assert!(s.points.iter().all(|p| p.z > 0.0), "in front of the camera");
            let m = |pts: &[inn3d_msgs::geometry_msgs::Point]| {
                Matrix3xX::from_fn(pts.len(), |r, c| [pts[c].x, pts[c].y, pts[c].z][r])
            };
            rmse.push(metrics::keypoint_rmse_aligned(&m(&s.points), &m(&g.points)));
            let q = |p: &inn3d_msgs::geometry_msgs::Quaternion| {
                UnitQuaternion::from_quaternion(Quaternion::new(p.w, p.x, p.y, p.z))
            };
            let (pred, truth) = (q(&s.pose.pose.orientation), q(&g.pose.pose.orientation));
            rotation_ok.push(pred.angle_to(&truth).to_degrees() <= 30.0);
        }
    }
    for m in &mks {
        let objects = m.markers.len() / 2;
        assert_eq!(m.markers.len(), 2 * objects);
        for pair in m.markers.chunks(2) {
            let (lines, spheres) = (&pair[0], &pair[1]);
            assert_eq!((lines.r#type, spheres.r#type), (Marker::LINE_LIST, Marker::SPHERE_LIST));
            assert_eq!(lines.ns, format!("inn3d/{category}"));
            assert_eq!(lines.points.len() % 2, 0);
            assert!(lines.lifetime.sec > 0 || lines.lifetime.nanosec > 0);
            assert!(lines.scale.x > 0.0 && spheres.scale.x > 0.0);
            assert_eq!(lines.header.frame_id, "camera_optical_frame");
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let (pck, rmse) = (mean(&pck), mean(&rmse));
    let rotation = rotation_ok.iter().filter(|&&ok| ok).count() as f64 / rotation_ok.len().max(1) as f64;
    eprintln!(
        "mock camera → node: {} frames, mean PCK@0.1 {pck:.3}, mean aligned 3D RMSE {rmse:.4}, rotation within 30° {rotation:.3}",
        kps.len()
    );
    // Tolerances from what the shipped chair models measured here (models/chair, keypoint stage
    // at 2,000 steps: PCK@0.1 0.43, rotation within 30° 0.48, aligned 3D RMSE 0.105; at 3,250:
    // 0.48, 0.60, 0.098; the bundled chair is models/chair_photo since, which passes them too);
    // an untrained (smoke) keypoint estimator gives PCK 0.04. The 3D bound is a sanity check of
    // the geometry (similarity alignment forgives pose and scale).
    assert!(pck >= 0.30, "mean PCK@0.1 {pck:.3} against the rendered ground truth");
    assert!(rotation >= 0.30, "rotation within 30° of the truth for {rotation:.3} of the objects");
    assert!(rmse <= 0.15, "mean similarity-aligned 3D RMSE {rmse:.4} (units of the skeleton diagonal)");
    let last = diags.last().expect("diagnostics at 1 Hz");
    let value = |k: &str| last.status[0].values.iter().find(|v| v.key == k).map(|v| v.value.clone());
    assert!(value("images_in").and_then(|v| v.parse::<u64>().ok()).unwrap_or(0) > 0);
    assert_eq!(value("camera_info").as_deref(), Some("true"));
}
