//! Bad input on every input path: the node counts and skips it and keeps serving the next good
//! frame. The test publishes the frames itself (a rendered chair as the good one). Among them
//! issue 22's findings: an image stamped 1,000 s in the future with no detections (it stalled
//! the sync), a CameraInfo focal length of 1e308, a detection score of +inf and a box of 1e15
//! pixels (all accepted before).

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use common::*;
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::SynthConfig;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};
use inn3d_node::image::encode_rgb8;
use inn3d_node::ros;

fn detection(class: &str, cx: f64, cy: f64, w: f64, h: f64) -> Detection2D {
    Detection2D {
        results: vec![ObjectHypothesisWithPose {
            hypothesis: ObjectHypothesis { class_id: class.into(), score: 0.9 },
            ..Default::default()
        }],
        bbox: BoundingBox2D { center: Pose2D { position: Point2D { x: cx, y: cy }, theta: 0.0 }, size_x: w, size_y: h },
        id: format!("{class}-{cx}"),
        ..Default::default()
    }
}

#[test]
fn bad_inputs_are_counted_and_the_next_good_frame_is_served() {
    let domain = 62;
    let model_arg = format!("model_dir:={}", bundled_model().display());
    let (_ctx, mut node) = test_node(domain, "inn3d_test_bad_input");
    let qos = ros::output_qos(20);
    let image_pub = ros::publisher::<Image>(&mut node, "/image", qos.clone()).unwrap();
    let det_pub = ros::publisher::<Detection2DArray>(&mut node, "/detections", qos.clone()).unwrap();
    let info_pub = ros::publisher::<CameraInfo>(&mut node, "/camera_info", qos).unwrap();
    let keypoints_sub = reliable_sub::<ObjectKeypointsArray>(&mut node, "/keypoints");
    let diag_sub = reliable_sub::<DiagnosticArray>(&mut node, "/diagnostics");
    spin(&mut node);
    let _node = spawn(
        "inn3d_node",
        env!("CARGO_BIN_EXE_inn3d_node"),
        domain,
        &["-p", &model_arg, "-p", "input_reliability:=reliable", "-p", "class_ids:=[chair]", "-p", "sync_slop:=0.0"],
    );
    std::thread::sleep(Duration::from_secs(4));

    let renderer =
        Renderer::new(Skeleton::builtin("chair").unwrap(), SynthConfig::default(), RenderConfig::default(), 77)
            .unwrap();
    let good = renderer.render(0).unwrap();
    let (w, h) = (good.width, good.height);
    let good_box = || detection("chair", w as f64 / 2.0, h as f64 / 2.0, w as f64, h as f64);
    let header = |i: i32| Header { stamp: Time { sec: 100 + i, nanosec: 0 }, frame_id: "cam".into() };
    let mut info = CameraInfo { header: header(0), width: w as u32, height: h as u32, ..Default::default() };
    info.k = [f64::NAN, 0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0];
    info_pub.publish(info.clone()).unwrap(); // invalid K: counted, poses stay in crop units
    info.k = [1e308, 0.0, 0.0, 0.0, 1e308, 0.0, 0.0, 0.0, 1.0];
    info_pub.publish(info).unwrap(); // finite but degenerate: refused the same way

    // Each case: (stamp, image, detections); the good frames must be answered.
    let mut yuv = encode_rgb8(header(1), w, h, good.rgb.clone());
    yuv.encoding = "yuv422".into();
    let mut truncated = encode_rgb8(header(2), w, h, good.rgb.clone());
    truncated.data.truncate(1000);
    let mut bad_step = encode_rgb8(header(3), w, h, good.rgb.clone());
    bad_step.step = 10;
    let boxes = vec![
        detection("chair", f64::NAN, 10.0, 50.0, 50.0),
        detection("chair", 50.0, 50.0, 0.0, 10.0),
        detection("chair", 5000.0, 50.0, 50.0, 50.0),
        detection("person", 50.0, 50.0, 50.0, 50.0),
    ];
    let mut infinite_score = good_box();
    infinite_score.results[0].hypothesis.score = f64::INFINITY;
    let huge = detection("chair", w as f64 / 2.0, h as f64 / 2.0, 1e15, 1e15);
    let cases: Vec<(Image, Vec<Detection2D>)> = vec![
        (yuv, vec![good_box()]),
        (truncated, vec![good_box()]),
        (bad_step, vec![good_box()]),
        (encode_rgb8(header(4), w, h, good.rgb.clone()), boxes),
        (encode_rgb8(header(5), w, h, good.rgb.clone()), vec![good_box()]),
        (encode_rgb8(header(6), w, h, good.rgb.clone()), vec![infinite_score, huge]),
    ];
    for (image, detections) in cases {
        det_pub.publish(Detection2DArray { header: image.header.clone(), detections }).unwrap();
        image_pub.publish(image).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    // An image from the far future with no detections, then good frames: they are answered.
    image_pub.publish(encode_rgb8(header(1_000), w, h, good.rgb.clone())).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    for i in 7..10 {
        let image = encode_rgb8(header(i), w, h, good.rgb.clone());
        det_pub.publish(Detection2DArray { header: image.header.clone(), detections: vec![good_box()] }).unwrap();
        image_pub.publish(image).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }

    let (mut answers, mut diags): (Vec<ObjectKeypointsArray>, Vec<DiagnosticArray>) = Default::default();
    poll_until(Duration::from_secs(20), || {
        drain(&keypoints_sub, &mut answers);
        drain(&diag_sub, &mut diags);
        answers.iter().any(|a| a.header.stamp.sec == 109) && diags.len() >= 2
    });
    let by_stamp: BTreeMap<i32, usize> = answers.iter().map(|a| (a.header.stamp.sec, a.objects.len())).collect();
    assert_eq!(by_stamp.get(&105), Some(&1), "the good frame after the bad ones is served: {by_stamp:?}");
    assert_eq!(by_stamp.get(&104), Some(&0), "a frame whose boxes are all bad is answered empty: {by_stamp:?}");
    assert_eq!(by_stamp.get(&106), Some(&0), "an infinite score and a 1e15 px box are refused: {by_stamp:?}");
    for i in 107..110 {
        assert_eq!(by_stamp.get(&i), Some(&1), "frame {i} after the far-future image: {by_stamp:?}");
    }
    for bad in [101, 102, 103] {
        assert!(!by_stamp.contains_key(&bad), "malformed image {bad} produced an answer");
    }
    std::thread::sleep(Duration::from_millis(1200));
    drain(&diag_sub, &mut diags);
    let values: BTreeMap<String, String> =
        diags.last().unwrap().status[0].values.iter().map(|v| (v.key.clone(), v.value.clone())).collect();
    for (key, want) in [
        ("skipped_image_encoding", "1"),
        ("skipped_image_size", "1"),
        ("skipped_image_step", "1"),
        ("skipped_bad_box", "4"),
        ("skipped_bad_score", "1"),
        ("skipped_unknown_class", "1"),
        ("skipped_camera_info_invalid", "2"),
        ("camera_info", "false"),
    ] {
        assert_eq!(values.get(key).map(String::as_str), Some(want), "{key} in {values:?}");
    }
}
