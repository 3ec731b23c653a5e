//! `inn3d_detector`: the transport-free `DetectorNode` on a photo (scikit-image's CC0 coffee: a
//! cup), a frame it cannot read, load shedding; then the binary on the wire, fed by mock_camera
//! playing a folder.

mod common;

use std::time::Duration;

use common::*;
use inn3d_launch::ParamValue;
use inn3d_model::detect::Detector;
use inn3d_model::infer::Backend;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::detector::config::resolve_detector_dir;
use inn3d_node::detector::{DetectorConfig, DetectorNode};
use inn3d_node::frame_input::InputFrame;
use inn3d_node::image::encode_rgb8;

fn coffee_png() -> std::path::PathBuf {
    repo().join("model/tests/data/backbone/coffee_224.png")
}

fn coffee(sec: i32) -> Image {
    let rgb = image::open(coffee_png()).unwrap().to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    encode_rgb8(Header { stamp: Time { sec, nanosec: 0 }, frame_id: "camera".into() }, w, h, rgb.into_raw())
}

/// The 224-pixel fixture's cup scores 0.35 in the 320 input, under the default threshold (0.4);
/// these tests are about the plumbing, `model/tests/detector_photos.rs` about the answers.
const CUP_SCORE_THRESHOLD: f64 = 0.3;

fn cup_detector() -> DetectorNode {
    let mut params = DetectorConfig::defaults();
    params.insert("classes".into(), ParamValue::StringArray(vec!["cup".into()]));
    params.insert("score_threshold".into(), ParamValue::Double(CUP_SCORE_THRESHOLD));
    let config = DetectorConfig::from_params(&params).unwrap();
    let detector = Detector::open(&resolve_detector_dir(None), Backend::Tract, 1).unwrap();
    DetectorNode::new("/inn3d_detector", params, config, detector)
}

#[test]
fn a_frame_gives_its_detections_with_its_header_and_bad_frames_are_counted() {
    let mut node = cup_detector();
    node.on_image(InputFrame::Dds(coffee(3), 0));
    let msg = node.take_frame().and_then(|f| node.on_frame(f)).expect("a readable frame");
    assert_eq!((msg.header.stamp.sec, msg.header.frame_id.as_str()), (3, "camera"));
    assert!(!msg.detections.is_empty());
    for d in &msg.detections {
        assert_eq!(d.header, msg.header);
        assert_eq!(d.results[0].hypothesis.class_id, "cup");
        assert!(d.bbox.size_x > 0.0 && d.bbox.size_y > 0.0);
    }
    // A frame whose rows are shorter than its geometry says: counted, nothing published.
    let mut broken = coffee(4);
    broken.data.truncate(100);
    node.on_image(InputFrame::Dds(broken, 1));
    assert!(node.take_frame().and_then(|f| node.on_frame(f)).is_none());
    assert_eq!(node.stats().errors.values().sum::<u64>(), 1, "{:?}", node.stats().errors);
    // A backlog: the newest frame only.
    for sec in 10..13 {
        node.on_image(InputFrame::Dds(coffee(sec), sec as u64));
    }
    let msg = node.take_frame().and_then(|f| node.on_frame(f)).unwrap();
    assert_eq!(msg.header.stamp.sec, 12);
    assert_eq!(node.stats().errors.get("dropped_overload"), Some(&2));
    node.set_parameter("classes".into(), ParamValue::StringArray(vec!["chair".into()]));
    node.on_image(InputFrame::Dds(coffee(20), 20));
    let msg = node.take_frame().and_then(|f| node.on_frame(f)).unwrap();
    assert!(msg.detections.iter().all(|d| d.results[0].hypothesis.class_id == "chair"), "classes set at run time");
}

/// The detector on the wire, fed by mock_camera playing a folder with the coffee photo over
/// `transport` (`dds` or `iceoryx2` shared memory); its answers on DDS `/detections`.
fn detector_answers_a_camera(domain: u16, transport: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(coffee_png(), dir.path().join("coffee.png")).unwrap();
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_detector");
    let sub = reliable_sub::<Detection2DArray>(&mut listener, "/detections");
    spin(&mut listener);
    let service = format!("inn3d/test{}/detector_frames", std::process::id());
    let _detector = spawn_with(
        "inn3d_detector",
        env!("CARGO_BIN_EXE_inn3d_detector"),
        domain,
        &[
            ("classes", "[cup]".into()),
            ("score_threshold", CUP_SCORE_THRESHOLD.to_string()),
            ("backend", "tract".into()),
            ("inference_threads", "1".into()),
            ("image_transport", transport.into()),
            ("iceoryx2_image_service", service.clone()),
        ],
    );
    let camera = [
        ("image_dir", dir.path().display().to_string()),
        ("frames", "0".into()),
        ("rate", "4.0".into()),
        ("start_delay", "2.0".into()),
        ("transport", transport.into()),
        ("iceoryx2_service", service),
    ];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera);
    let mut answers = Vec::new();
    poll_until(Duration::from_secs(30), || {
        drain(&sub, &mut answers);
        answers.len() >= 3
    });
    assert!(answers.len() >= 3, "{transport}: {} answers", answers.len());
    for a in &answers {
        assert!(a.detections.iter().any(|d| d.results[0].hypothesis.class_id == "cup"), "{a:?}");
        assert!(a.detections.iter().all(|d| d.header == a.header));
    }
}

#[test]
fn the_detector_node_answers_a_camera_on_the_wire() {
    detector_answers_a_camera(131, "dds");
}

#[test]
fn the_detector_node_takes_frames_over_iceoryx2() {
    detector_answers_a_camera(132, "iceoryx2");
}
