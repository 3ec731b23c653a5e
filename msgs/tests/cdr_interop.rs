//! Every message type against an independent CDR serializer, the PyPI `rosbags` typestores of
//! Jazzy and Humble (`rosbags_peer.py`, from the `.venv` that scripts/test-all makes): the same
//! value gives the same bytes, and our bytes decode there and come back unchanged; our decoder
//! reads them too.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};

use inn3d_msgs::RosMessage;
use inn3d_msgs::builtin_interfaces::{Duration, Time};
use inn3d_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use inn3d_msgs::geometry_msgs::*;
use inn3d_msgs::inn3d_msgs::*;
use inn3d_msgs::sensor_msgs::*;
use inn3d_msgs::std_msgs::{ColorRGBA, Header};
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::vision_msgs::*;
use inn3d_msgs::visualization_msgs::*;
use serde::Serialize;

fn header(i: i32) -> Header {
    Header {
        stamp: Time { sec: 1_700_000_000 + i, nanosec: 123_456_789 },
        frame_id: format!("camera_{i}_optical_frame"),
    }
}

fn pose(i: f64) -> Pose {
    Pose {
        position: Point { x: 0.5 + i, y: -1.25, z: 3.0 },
        orientation: Quaternion { x: 0.1, y: -0.2, z: 0.3, w: 0.927 },
    }
}

fn covariance() -> PoseWithCovariance {
    let mut c = PoseWithCovariance { pose: pose(1.0), covariance: [0.0; 36] };
    for (i, v) in c.covariance.iter_mut().enumerate() {
        *v = i as f64 * 0.5 - 3.0;
    }
    c
}

fn hypothesis() -> ObjectHypothesisWithPose {
    ObjectHypothesisWithPose {
        hypothesis: ObjectHypothesis { class_id: "chair".into(), score: 0.875 },
        pose: covariance(),
    }
}

fn bbox2d() -> BoundingBox2D {
    BoundingBox2D {
        center: Pose2D { position: Point2D { x: 320.5, y: 240.25 }, theta: 0.1 },
        size_x: 120.0,
        size_y: 200.5,
    }
}

fn detection2d(i: i32) -> Detection2D {
    Detection2D { header: header(i), results: vec![hypothesis(), hypothesis()], bbox: bbox2d(), id: format!("det{i}") }
}

fn detection3d(i: i32) -> Detection3D {
    Detection3D {
        header: header(i),
        results: vec![hypothesis()],
        bbox: BoundingBox3D { center: pose(2.0), size: Vector3 { x: 0.5, y: 0.9, z: 0.55 } },
        id: format!("det{i}"),
    }
}

fn transform() -> TransformStamped {
    TransformStamped {
        header: header(3),
        child_frame_id: "chair_0".into(),
        transform: Transform { translation: Vector3 { x: 1.0, y: 2.0, z: 3.0 }, rotation: Quaternion::default() },
    }
}

fn marker() -> Marker {
    Marker {
        header: header(4),
        ns: "inn3d/chair".into(),
        id: 7,
        r#type: Marker::LINE_LIST,
        action: Marker::ADD,
        pose: pose(0.0),
        scale: Vector3 { x: 0.01, y: 0.0, z: 0.0 },
        color: ColorRGBA { r: 1.0, g: 0.5, b: 0.25, a: 1.0 },
        lifetime: Duration { sec: 0, nanosec: 500_000_000 },
        frame_locked: true,
        points: vec![Point { x: 0.0, y: 1.0, z: 2.0 }, Point { x: 3.0, y: 4.0, z: 5.0 }],
        colors: vec![ColorRGBA { r: 0.1, g: 0.2, b: 0.3, a: 0.4 }],
        texture_resource: String::new(),
        texture: CompressedImage { header: header(5), format: "png".into(), data: vec![1, 2, 3] },
        uv_coordinates: vec![UVCoordinate { u: 0.5, v: 0.25 }],
        text: "chair".into(),
        mesh_resource: String::new(),
        mesh_file: MeshFile { filename: "m.dae".into(), data: vec![9, 8] },
        mesh_use_embedded_materials: false,
    }
}

fn keypoints() -> ObjectKeypoints {
    ObjectKeypoints {
        header: header(6),
        detection_id: "det6".into(),
        category: "chair".into(),
        names: vec!["leg_front_left".into(), "seat_back_right".into()],
        points: vec![Point2D { x: 10.5, y: 20.25 }, Point2D { x: 30.0, y: 40.0 }],
        scores: vec![0.9, 0.4],
        visible: vec![true, false],
        bbox: bbox2d(),
        confidence: 0.75,
    }
}

fn skeleton() -> Skeleton3D {
    Skeleton3D {
        header: header(7),
        detection_id: "det7".into(),
        category: "sofa".into(),
        names: vec!["a".into(), "b".into(), "c".into()],
        points: vec![Point { x: 0.1, y: 0.2, z: 1.5 }; 3],
        edges: vec![0, 1, 1, 2],
        alpha: vec![120.0, 0.3, -0.2],
        pose: covariance(),
        inv_focal: 1.0 / 300.0,
        confidence: 0.5,
        metric: true,
    }
}

/// (type name, serde JSON, our CDR) of one value of every message type.
fn cases() -> Vec<(&'static str, serde_json::Value, Vec<u8>)> {
    fn case<T: RosMessage + Serialize + PartialEq + std::fmt::Debug>(
        v: T,
    ) -> (&'static str, serde_json::Value, Vec<u8>) {
        let bytes = v.to_cdr().unwrap();
        assert_eq!(T::from_cdr(&bytes).unwrap(), v, "{} round trip", T::TYPE_NAME);
        (T::TYPE_NAME, serde_json::to_value(&v).unwrap(), bytes)
    }
    let camera_info = CameraInfo {
        header: header(1),
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.0, 0.001, 0.0],
        k: [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [525.0, 0.0, 319.5, 0.0, 0.0, 525.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 1,
        binning_y: 2,
        roi: RegionOfInterest { x_offset: 1, y_offset: 2, height: 3, width: 4, do_rectify: true },
    };
    vec![
        case(Time { sec: -5, nanosec: 7 }),
        case(Duration { sec: 3, nanosec: 999_999_999 }),
        case(header(0)),
        case(ColorRGBA { r: 0.1, g: 0.2, b: 0.3, a: 0.4 }),
        case(Image {
            header: header(2),
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        }),
        case(CompressedImage { header: header(2), format: "jpeg".into(), data: vec![0xff, 0xd8, 0xff] }),
        case(RegionOfInterest { x_offset: 5, y_offset: 6, height: 7, width: 8, do_rectify: false }),
        case(camera_info),
        case(Point { x: 1.0, y: 2.0, z: 3.0 }),
        case(Vector3 { x: -1.0, y: 0.5, z: 1e-9 }),
        case(Quaternion::default()),
        case(pose(0.0)),
        case(covariance()),
        case(transform().transform),
        case(transform()),
        case(Point2D { x: 1.5, y: 2.5 }),
        case(bbox2d().center),
        case(bbox2d()),
        case(detection3d(0).bbox),
        case(hypothesis().hypothesis),
        case(hypothesis()),
        case(detection2d(1)),
        case(Detection2DArray { header: header(1), detections: vec![detection2d(2), detection2d(3)] }),
        case(detection3d(1)),
        case(Detection3DArray { header: header(1), detections: vec![detection3d(2)] }),
        case(UVCoordinate { u: 0.25, v: 0.75 }),
        case(marker().mesh_file),
        case(marker()),
        case(MarkerArray { markers: vec![marker(), marker()] }),
        case(KeyValue { key: "fps".into(), value: "30.0".into() }),
        case(DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "inn3d_node: rates".into(),
            message: "slow".into(),
            hardware_id: "cpu".into(),
            values: vec![KeyValue { key: "k".into(), value: "v".into() }],
        }),
        case(DiagnosticArray { header: header(8), status: vec![DiagnosticStatus::default()] }),
        case(TFMessage { transforms: vec![transform(), transform()] }),
        case(keypoints()),
        case(ObjectKeypointsArray { header: header(9), objects: vec![keypoints(), keypoints()] }),
        case(skeleton()),
        case(Skeleton3DArray { header: header(9), skeletons: vec![skeleton()] }),
        case(inn3d_msgs::rosgraph_msgs::Clock { clock: Time { sec: 12, nanosec: 34 } }),
    ]
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn every_message_type_matches_the_rosbags_serializer_byte_for_byte() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join("../.venv/bin/python3");
    assert!(python.exists(), "{} is missing: scripts/test-all creates it", python.display());
    let mut peer = Command::new(python)
        .arg(root.join("tests/rosbags_peer.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = peer.stdin.take().unwrap();
    let mut stdout = BufReader::new(peer.stdout.take().unwrap());
    let cases = cases();
    assert!(cases.len() >= 37);
    for (name, value, ours) in &cases {
        let req = serde_json::json!({"type": name, "value": value, "cdr": hex(ours)});
        writeln!(stdin, "{req}").unwrap();
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        assert!(!line.is_empty(), "the rosbags peer failed on {name}");
        let reply: serde_json::Value = serde_json::from_str(&line).unwrap();
        for distro in ["jazzy", "humble"] {
            let r = &reply[distro];
            assert_eq!(r["cdr"].as_str().unwrap(), hex(ours), "{name}: rosbags ({distro}) serializes it differently");
            assert_eq!(r["roundtrip"].as_str().unwrap(), hex(ours), "{name}: rosbags ({distro}) does not read it back");
        }
    }
    drop(stdin);
    assert!(peer.wait().unwrap().success());
}

#[test]
fn truncated_or_garbage_cdr_is_a_typed_error() {
    let bytes = marker().to_cdr().unwrap();
    let err = Marker::from_cdr(&bytes[..bytes.len() / 2]).unwrap_err();
    assert!(err.to_string().contains("visualization_msgs/msg/Marker"), "{err}");
    assert!(Image::from_cdr(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).is_err());
    assert_eq!(Image::dds_type_name(), "sensor_msgs::msg::dds_::Image_");
}

#[test]
fn recorded_schemas_are_current_with_the_msg_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new(root.join("../.venv/bin/python3"))
        .arg(root.join("tests/gen_schemas.py"))
        .arg("--check")
        .status()
        .unwrap();
    assert!(status.success(), "msgs/ros/schemas is stale: run msgs/tests/gen_schemas.py");
    for t in ["sensor_msgs/msg/Image", "inn3d_msgs/msg/Skeleton3DArray", "rosgraph_msgs/msg/Clock"] {
        let schema = inn3d_msgs::schema::ros2msg(t).unwrap();
        assert!(schema.contains("MSG: builtin_interfaces/Time"), "{t}: dependencies included");
    }
    assert!(inn3d_msgs::schema::ros2msg("std_msgs/msg/String").is_none());
}
