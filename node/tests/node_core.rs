//! `Inn3dNode`, the node's loop without its transport, fed in process: what a frame publishes,
//! load shedding, a poisoned stamp, runtime parameters, the debug overlay's rule, several
//! models, and aligned depth.

use inn3d_launch::ParamValue;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::depth::DepthEncoding;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::config::NodeConfig;
use inn3d_node::frame_input::InputFrame;
use inn3d_node::node::{Frame, FrameOutput, FrameSink, Inn3dNode, SendError};
use inn3d_node::pipeline::Pipeline;
use inn3d_node::scene::{Scene, SceneMaker, camera_info};
use inn3d_node::scene_depth::SceneDepth;

/// Keeps what the node sends.
#[derive(Default)]
struct Collect {
    debug_subscribers: bool,
    sent: Vec<FrameOutput>,
}

impl FrameSink for Collect {
    fn wants_debug_image(&self) -> bool {
        self.debug_subscribers
    }

    fn send(&mut self, _frame: &Frame, output: FrameOutput) -> Result<(), SendError> {
        self.sent.push(output);
        Ok(())
    }
}

fn node_with(overrides: &[(&str, ParamValue)]) -> (Inn3dNode, SceneMaker) {
    let dir = inn3d_node::resolve_model_dir(None);
    let mut params = NodeConfig::defaults();
    params.insert("backend".into(), ParamValue::String("tract".into()));
    params.insert("inference_threads".into(), ParamValue::Integer(1));
    for (name, value) in overrides {
        params.insert(name.to_string(), value.clone());
    }
    let pipeline = Pipeline::new(&dir, NodeConfig::from_params(&params).unwrap()).unwrap();
    let scenes = SceneMaker::new(ModelJson::read(&dir.join(MODEL_JSON)).unwrap(), 640, 480, 1, 3).unwrap();
    (Inn3dNode::new("/inn3d_node", params, pipeline), scenes)
}

fn scene_at(scenes: &mut SceneMaker, secs: i32, frame_id: &str) -> Scene {
    let header = Header { stamp: Time { sec: secs, nanosec: 0 }, frame_id: frame_id.into() };
    scenes.next(&header).unwrap()
}

/// Hands a scene's detections and image to the node, in the live loop's order.
fn feed(node: &mut Inn3dNode, scene: Scene) {
    node.on_detections(scene.detections);
    let sequence = node.images_received();
    node.on_image(InputFrame::Dds(scene.image, sequence));
}

/// Processes the ready frame, if any; true when one was.
fn serve(node: &mut Inn3dNode, sink: &mut Collect) -> bool {
    match node.take_frame() {
        Some(frame) => {
            node.on_frame(frame, sink);
            true
        }
        None => false,
    }
}

#[test]
fn a_frame_publishes_every_output_with_the_image_header() {
    let (mut node, mut scenes) = node_with(&[("publish_tf", ParamValue::Bool(true))]);
    let mut sink = Collect::default();
    feed(&mut node, scene_at(&mut scenes, 7, "camera_optical"));
    assert!(serve(&mut node, &mut sink));
    let out = &sink.sent[0];
    assert_eq!((out.header.stamp.sec, out.header.frame_id.as_str()), (7, "camera_optical"));
    assert_eq!(out.keypoints.header, out.header);
    assert_eq!(out.skeletons.header, out.header);
    assert_eq!(out.detections_3d.header, out.header);
    assert_eq!(out.keypoints.objects.len(), 1);
    assert_eq!(out.skeletons.skeletons.len(), 1);
    assert!(out.markers.markers.iter().all(|m| m.header == out.header));
    let tf = out.tf.as_ref().expect("publish_tf is set");
    assert!(tf.transforms.iter().all(|t| t.header == out.header));
    assert!(out.debug_image.is_none(), "no overlay without subscribers");
    assert_eq!(node.stats().frames_out, 1);
}

#[test]
fn the_overlay_is_drawn_only_for_subscribers() {
    let (mut node, mut scenes) = node_with(&[]);
    let mut sink = Collect { debug_subscribers: true, ..Collect::default() };
    feed(&mut node, scene_at(&mut scenes, 1, "cam"));
    assert!(serve(&mut node, &mut sink));
    let image = sink.sent[0].debug_image.as_ref().expect("a subscriber wants the overlay");
    assert_eq!((image.width, image.height, image.header.frame_id.as_str()), (640, 480, "cam"));
    node.set_parameter("debug_image".into(), ParamValue::Bool(false));
    feed(&mut node, scene_at(&mut scenes, 2, "cam"));
    assert!(serve(&mut node, &mut sink));
    assert!(sink.sent[1].debug_image.is_none(), "debug_image switched off at run time");
}

#[test]
fn a_backlog_is_shed_oldest_first() {
    let (mut node, mut scenes) = node_with(&[]);
    let mut sink = Collect::default();
    for secs in 1..=5 {
        feed(&mut node, scene_at(&mut scenes, secs, "cam"));
    }
    assert!(serve(&mut node, &mut sink));
    assert!(!serve(&mut node, &mut sink), "one frame per pass");
    assert_eq!(sink.sent.len(), 1);
    assert_eq!(sink.sent[0].header.stamp.sec, 5, "the newest frame is answered");
    assert_eq!(node.stats().errors.get("dropped_overload"), Some(&4));
    // Once the load ends, the next frame is answered at once.
    feed(&mut node, scene_at(&mut scenes, 6, "cam"));
    assert!(serve(&mut node, &mut sink));
    assert_eq!(sink.sent[1].header.stamp.sec, 6);
}

#[test]
fn a_far_future_image_without_detections_does_not_stall_the_node() {
    let (mut node, mut scenes) = node_with(&[]);
    let mut sink = Collect::default();
    let poisoned = scene_at(&mut scenes, 1_000_000, "cam");
    let sequence = node.images_received();
    node.on_image(InputFrame::Dds(poisoned.image, sequence));
    for secs in 10..13 {
        feed(&mut node, scene_at(&mut scenes, secs, "cam"));
        assert!(serve(&mut node, &mut sink), "the frame stamped {secs} s was not answered: {:?}", node.stats().errors);
    }
    let answered: Vec<i32> = sink.sent.iter().map(|o| o.header.stamp.sec).collect();
    assert_eq!(answered, [10, 11, 12]);
}

#[test]
fn runtime_parameters_apply_and_start_up_ones_are_refused() {
    let (mut node, mut scenes) = node_with(&[]);
    let mut sink = Collect::default();
    node.set_parameter("class_ids".into(), ParamValue::StringArray(vec!["car".into()]));
    assert_eq!(node.config().class_ids, ["car"]);
    feed(&mut node, scene_at(&mut scenes, 1, "cam"));
    assert!(serve(&mut node, &mut sink));
    assert!(sink.sent[0].skeletons.skeletons.is_empty(), "a chair is not among the class_ids");
    let (backend, param) = (node.config().backend, node.params().get("backend").cloned());
    node.set_parameter("backend".into(), ParamValue::String("ort".into()));
    assert_eq!(node.config().backend, backend, "backend is read at start-up only");
    assert_eq!(node.params().get("backend").cloned(), param);
}

#[test]
fn diagnostics_come_once_per_period() {
    let (mut node, _) = node_with(&[("diagnostics_period", ParamValue::Double(3600.0))]);
    assert!(node.diagnostics_due(Time::default).is_none(), "not before the first period ends");
    node.set_parameter("diagnostics_period".into(), ParamValue::Double(1e-6));
    std::thread::sleep(std::time::Duration::from_millis(1));
    let msg = node.diagnostics_due(|| Time { sec: 42, nanosec: 0 }).expect("the period has ended");
    assert_eq!(msg.header.stamp.sec, 42);
    assert!(msg.status[0].name.starts_with("/inn3d_node"));
    // A frame stamped 2 s ago: its stamp lag is about 2,000 ms.
    let (mut node, mut scenes) = node_with(&[("diagnostics_period", ParamValue::Double(1e-6))]);
    let now = inn3d_node::ros::now();
    let mut scene = scenes.next(&Header { stamp: Time { sec: now.sec - 2, ..now }, frame_id: "cam".into() }).unwrap();
    scene.detections.header.stamp = scene.image.header.stamp;
    feed(&mut node, scene);
    assert!(serve(&mut node, &mut Collect::default()));
    std::thread::sleep(std::time::Duration::from_millis(1));
    let msg = node.diagnostics_due(Time::default).unwrap();
    let lag: f64 = msg.status[0].values.iter().find(|v| v.key == "stamp_lag_ms_max").unwrap().value.parse().unwrap();
    assert!((1990.0..3000.0).contains(&lag), "stamp lag {lag} ms");
    for stage in ["wait", "crop", "estimator", "lift", "pose", "messages", "publish"] {
        let key = format!("stage_{stage}_ms_mean");
        let value = msg.status[0].values.iter().find(|v| v.key == key);
        assert!(value.is_some_and(|v| v.value.parse::<f64>().is_ok_and(|ms| ms >= 0.0)), "{key}: {value:?}");
    }
    // The CPU and the estimator graph `int8_estimator` chose, with its reason.
    let value = |key: &str| msg.status[0].values.iter().find(|v| v.key == key).map(|v| v.value.clone());
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect();
    assert_eq!(value("cpu"), Some(cpu.summary()));
    assert_eq!(value("cpu_int8_dot_products"), Some(cpu.dot.to_string()));
    assert!(matches!(value("estimator_graph").as_deref(), Some("int8" | "float")));
    assert!(value("estimator_graph_reason").is_some_and(|r| !r.is_empty()));
}

#[test]
fn an_absurd_frame_id_is_refused_and_the_next_frame_answered() {
    let (mut node, mut scenes) = node_with(&[]);
    let mut sink = Collect::default();
    feed(&mut node, scene_at(&mut scenes, 1, &"x".repeat(64 * 1024)));
    assert!(serve(&mut node, &mut sink));
    assert!(sink.sent.is_empty());
    assert_eq!(node.stats().errors.get("frame_id_too_long"), Some(&1));
    feed(&mut node, scene_at(&mut scenes, 2, "camera_optical_frame"));
    assert!(serve(&mut node, &mut sink));
    assert_eq!(sink.sent.len(), 1);
}

/// `models: [chair_photo, sofa]`: each detection goes to the model of its class, one batch per
/// model; the outputs keep the detections' order and carry each object's category, its size
/// prior is its own, and a class no model lifts is counted, not lifted.
#[test]
fn one_node_lifts_each_detection_with_the_model_of_its_class() {
    let models = ParamValue::StringArray(vec!["chair_photo".into(), "sofa".into()]);
    let mut params = NodeConfig::defaults();
    params.insert("backend".into(), ParamValue::String("tract".into()));
    params.insert("inference_threads".into(), ParamValue::Integer(1));
    params.insert("models".into(), models);
    params.insert("publish_tf".into(), ParamValue::Bool(true));
    let config = NodeConfig::from_params(&params).unwrap();
    let pipeline = Pipeline::from_config(config).unwrap();
    assert_eq!(pipeline.categories(), ["chair", "sofa"]);
    let mut node = Inn3dNode::new("/inn3d_node", params, pipeline);
    let dir = inn3d_node::resolve_model_dir(None);
    let mut scenes = SceneMaker::new(ModelJson::read(&dir.join(MODEL_JSON)).unwrap(), 960, 480, 3, 5).unwrap();
    let mut scene = scene_at(&mut scenes, 3, "cam");
    for (d, class) in scene.detections.detections.iter_mut().zip(["couch", "tv", "chair"]) {
        d.results[0].hypothesis.class_id = class.into();
    }
    let ids: Vec<String> = scene.detections.detections.iter().map(|d| d.id.clone()).collect();
    let mut sink = Collect::default();
    feed(&mut node, scene);
    assert!(serve(&mut node, &mut sink));
    let out = &sink.sent[0];
    let categories: Vec<&str> = out.skeletons.skeletons.iter().map(|s| s.category.as_str()).collect();
    assert_eq!(categories, ["sofa", "chair"], "in the detections' order, each with its model's category");
    let lifted: Vec<&str> = out.skeletons.skeletons.iter().map(|s| s.detection_id.as_str()).collect();
    assert_eq!(lifted, [ids[0].as_str(), ids[2].as_str()]);
    assert_eq!(out.skeletons.skeletons[0].names.len(), 14, "the sofa's own skeleton");
    assert_eq!(out.skeletons.skeletons[1].names.len(), 10, "the chair's");
    let keypoint_categories: Vec<&str> = out.keypoints.objects.iter().map(|o| o.category.as_str()).collect();
    assert_eq!(keypoint_categories, categories);
    let namespaces: Vec<&str> = out.markers.markers.iter().map(|m| m.ns.as_str()).collect();
    assert_eq!(namespaces, ["inn3d/sofa", "inn3d/sofa", "inn3d/chair", "inn3d/chair"]);
    assert_eq!(out.category, "chair,sofa");
    let indices: Vec<u32> = out.records.iter().map(|r| r.category_index).collect();
    assert_eq!(indices, [1, 0], "the shared-memory records name their category");
    assert_eq!(node.stats().errors.get("unknown_class"), Some(&1));
}

/// A node with `use_depth`, its camera_info, and scenes whose objects are all `true_size`
/// metres (the prior is 1.1 m), each frame with its depth image.
fn depth_node(true_size: f64, encoding: DepthEncoding) -> (Inn3dNode, SceneMaker) {
    let (mut node, scenes) =
        node_with(&[("use_depth", ParamValue::Bool(true)), ("smoothing", ParamValue::Bool(false))]);
    node.on_camera_info(&camera_info(Header::default(), 640, 480, 525.0));
    let depth = SceneDepth { size_spread: 0.0, ..SceneDepth::new(525.0, true_size, encoding) };
    (node, scenes.with_depth(depth))
}

/// The published depth of the frame's only object, and its true depth.
fn served_depth(node: &mut Inn3dNode, scene: Scene) -> (f64, f64) {
    let truth = scene.metric_truth[0].position.z;
    feed(node, scene);
    let mut sink = Collect::default();
    assert!(serve(node, &mut sink), "the frame is answered");
    (sink.sent[0].skeletons.skeletons[0].pose.pose.position.z, truth)
}

#[test]
fn depth_paired_by_stamp_places_the_pose_and_bad_depth_falls_back_to_the_size_prior() {
    for encoding in [DepthEncoding::Millimetres16, DepthEncoding::Metres32] {
        let (mut node, mut scenes) = depth_node(1.6, encoding);
        // Each frame: the depth as it came (paired), and then without it.
        let mut scene = scene_at(&mut scenes, 1, "cam");
        node.on_depth(scene.depth.take().unwrap());
        let (with_depth, truth) = served_depth(&mut node, scene);
        let with_error = (with_depth / truth - 1.0).abs();
        assert!(with_error < 0.15, "{encoding:?}: depth places the object at {with_depth:.2} m, truly {truth:.2} m");
        assert_eq!(node.stats().objects_depth_fitted, 1);

        let mut scene = scene_at(&mut scenes, 2, "cam");
        let mut late = scene.depth.take().unwrap();
        late.header.stamp.sec += 1; // a second off: outside sync_slop
        node.on_depth(late);
        let (prior, truth) = served_depth(&mut node, scene);
        let prior_error = (prior / truth - 1.0).abs();
        assert!(prior_error > 2.0 * with_error, "the size prior ({prior:.2} m for {truth:.2} m) is further off");
        assert_eq!(node.stats().errors.get("depth_unpaired"), Some(&1), "a frame with no depth is counted");
    }
}

#[test]
fn depth_without_camera_info_is_counted_as_not_metric() {
    let (mut node, scenes) = node_with(&[("use_depth", ParamValue::Bool(true))]);
    let mut scenes = scenes.with_depth(SceneDepth::new(525.0, 1.1, DepthEncoding::Millimetres16));
    let mut scene = scene_at(&mut scenes, 1, "cam");
    node.on_depth(scene.depth.take().unwrap());
    served_depth(&mut node, scene);
    assert_eq!(node.stats().errors.get("depth_not_metric"), Some(&1), "no camera_info: no metric pose to scale");
    assert_eq!(node.stats().errors.get("depth_too_few_readings"), None);
    assert_eq!(node.stats().objects_depth_fitted, 0);
}

#[test]
fn malformed_or_misaligned_depth_is_counted_and_the_frame_still_answered() {
    let (mut node, mut scenes) = depth_node(1.1, DepthEncoding::Millimetres16);
    let mut scene = scene_at(&mut scenes, 1, "cam");
    let good = scene.depth.take().unwrap();
    let mut colour = good.clone();
    colour.encoding = "rgb8".into();
    node.on_depth(colour);
    assert_eq!(node.stats().errors.get("depth_encoding"), Some(&1));
    let mut truncated = good;
    truncated.data.truncate(100);
    node.on_depth(truncated);
    assert_eq!(node.stats().errors.get("depth_size"), Some(&1));
    served_depth(&mut node, scene);
    assert_eq!(node.stats().errors.get("depth_unpaired"), Some(&1));

    let mut scene = scene_at(&mut scenes, 2, "cam");
    let mut small = scene.depth.take().unwrap();
    (small.width, small.height, small.step) = (320, 240, 640);
    node.on_depth(small);
    served_depth(&mut node, scene);
    assert_eq!(node.stats().errors.get("depth_size_mismatch"), Some(&1), "depth of another size than the frame");
    assert_eq!(node.stats().objects_depth_fitted, 0);
    assert_eq!(node.stats().frames_out, 2);
}
