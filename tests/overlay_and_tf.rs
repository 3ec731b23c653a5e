//! The optional outputs: `debug_image` (published while someone subscribes: the input image with
//! keypoints and wireframe drawn on it) and `/tf` (one frame per tracked object, at the pose of
//! its skeleton), and marker ids that name the same tracks.

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use common::*;
use inn3d_msgs::inn3d_msgs::Skeleton3DArray;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::visualization_msgs::MarkerArray;

const FRAMES: usize = 8;

#[test]
fn debug_image_tf_and_markers_follow_the_input_frames() {
    let domain = 65;
    let model = ("model_dir", bundled_model().display().to_string());
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_overlay");
    let images_sub =
        inn3d_node::ros::subscribe::<Image>(&mut listener, "/image", inn3d_node::ros::input_qos(false, 20))
            .expect("image subscription");
    let overlay_sub = reliable_sub::<Image>(&mut listener, "/debug_image");
    let tf_sub = reliable_sub::<TFMessage>(&mut listener, "/tf");
    let skeletons_sub = reliable_sub::<Skeleton3DArray>(&mut listener, "/skeletons");
    let markers_sub = reliable_sub::<MarkerArray>(&mut listener, "/markers");
    spin(&mut listener);
    let node_params = [model.clone(), ("publish_tf", "true".into())];
    let _node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &node_params);
    let camera_params = [
        model,
        ("objects", "2".into()),
        ("frames", FRAMES.to_string()),
        ("rate", "4.0".into()),
        ("start_delay", "3.0".into()),
    ];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);

    let (mut images, mut overlays, mut tfs, mut skeletons, mut markers) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    poll_until(Duration::from_secs(40), || {
        drain(&images_sub, &mut images);
        drain(&overlay_sub, &mut overlays);
        drain(&tf_sub, &mut tfs);
        drain(&skeletons_sub, &mut skeletons);
        drain(&markers_sub, &mut markers);
        overlays.len() >= FRAMES - 1 && tfs.len() >= FRAMES - 1 && markers.len() >= FRAMES - 1
    });
    assert!(overlays.len() + 2 >= FRAMES, "{} debug images for {FRAMES} frames", overlays.len());

    let inputs: BTreeMap<i64, &Image> = images.iter().map(|i| (i.header.stamp.as_nanos(), i)).collect();
    let mut compared = 0;
    for overlay in &overlays {
        let Some(input) = inputs.get(&overlay.header.stamp.as_nanos()) else { continue };
        compared += 1;
        assert_eq!(overlay.header, input.header);
        assert_eq!((overlay.width, overlay.height, overlay.encoding.as_str()), (input.width, input.height, "rgb8"));
        assert_eq!(overlay.data.len(), input.data.len());
        let changed = overlay.data.chunks(3).zip(input.data.chunks(3)).filter(|(a, b)| a != b).count();
        let pixels = (input.width * input.height) as usize;
        // Two wireframes and their keypoints: visible, and far from covering the image.
        assert!(changed > 500 && changed * 10 < pixels, "the overlay changed {changed} of {pixels} pixels");
    }
    assert!(compared >= 2, "only {compared} debug images had their input image here");

    let poses: BTreeMap<i64, &Skeleton3DArray> = skeletons.iter().map(|s| (s.header.stamp.as_nanos(), s)).collect();
    let marker_frames: BTreeMap<i64, &MarkerArray> =
        markers.iter().filter_map(|m| Some((m.markers.first()?.header.stamp.as_nanos(), m))).collect();
    for tf in &tfs {
        let stamp = tf.transforms.first().expect("a transform per object").header.stamp.as_nanos();
        let answer = poses.get(&stamp).expect("skeletons for every /tf stamp");
        assert_eq!(tf.transforms.len(), answer.skeletons.len());
        let mut track_ids = Vec::new();
        for (t, s) in tf.transforms.iter().zip(&answer.skeletons) {
            assert_eq!(t.header, s.header, "/tf stamped like the image, in its frame");
            let id: i32 = t.child_frame_id.strip_prefix("inn3d_object_").expect("child frame prefix").parse().unwrap();
            let p = &s.pose.pose.position;
            let v = &t.transform.translation;
            assert_eq!((v.x, v.y, v.z), (p.x, p.y, p.z), "the transform is the skeleton's pose");
            assert_eq!(t.transform.rotation, s.pose.pose.orientation);
            assert!(v.z > 0.0, "in front of the camera");
            track_ids.push(id);
        }
        let mut unique = track_ids.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), track_ids.len(), "one track per object in a frame");
        // The markers of the frame carry the same track ids: 2k (wireframe) and 2k+1 (keypoints).
        let m = marker_frames.get(&stamp).expect("markers for every /tf stamp");
        let ids: Vec<i32> = m.markers.iter().map(|m| m.id).collect();
        let expected: Vec<i32> = track_ids.iter().flat_map(|k| [2 * k, 2 * k + 1]).collect();
        assert_eq!(ids, expected);
    }
    eprintln!("overlay/tf: {} debug images ({compared} compared), {} /tf messages", overlays.len(), tfs.len());
}
