//! `inn3d_node`: image (+ detections, camera_info) in; keypoints, skeletons, detections_3d,
//! markers, debug_image, /diagnostics and /tf out. Parameters and remaps in ROS 2 conventions:
//! `inn3d_node --ros-args --params-file launch_cfg/params/inn3d.yaml -p model_dir:=models/chair -r image:=/camera/image_raw`.

use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_msgs::RosMessage;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::rosgraph_msgs::Clock;
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::vision_msgs::{Detection2DArray, Detection3DArray};
use inn3d_msgs::visualization_msgs::MarkerArray;
use inn3d_node::config::{self, ImageTransport, InputReliability, NodeConfig};
use inn3d_node::diagnostics::Stats;
use inn3d_node::frame_input::InputFrame;
use inn3d_node::image::encode_rgb8;
use inn3d_node::pipeline::Pipeline;
use inn3d_node::pose::Intrinsics;
use inn3d_node::shm::{self, frames::FrameSubscriber, results::ResultsPublisher};
use inn3d_node::sync::{ApproximateSync, SyncEvent};
use inn3d_node::track::Tracker;
use inn3d_node::{outputs, overlay, resolve_model_dir, ros};
use ros2_client::dds::{Node, Publisher, Subscription};
use ros2_client::{NodeOptions, ParameterValue};

const NODE_NAME: &str = "inn3d_node";

struct Outputs {
    keypoints: Publisher<ObjectKeypointsArray>,
    skeletons: Publisher<Skeleton3DArray>,
    detections_3d: Publisher<Detection3DArray>,
    markers: Publisher<MarkerArray>,
    debug_image: Publisher<Image>,
    diagnostics: Publisher<DiagnosticArray>,
    tf: Option<Publisher<TFMessage>>,
    /// Processed frames with their results, over iceoryx2.
    shm_results: Option<ResultsPublisher>,
}

fn main() -> Result<()> {
    let args = RosArgs::parse(std::env::args().skip(1))?;
    let level = args.log_level.clone().unwrap_or_else(|| "info".into());
    inn3d_node::logging::init(&format!("{level},rustdds=warn,ros2_client=warn"));
    let fqn = args.fully_qualified_name(NODE_NAME);
    let mut params = args.resolve_parameters(&fqn, NodeConfig::defaults())?;
    let config = NodeConfig::from_params(&params)?;
    let model_dir = resolve_model_dir(config.model_dir.as_deref());
    let mut pipeline = Pipeline::new(&model_dir, config.clone())
        .with_context(|| format!("loading the model from {}", model_dir.display()))?;
    tracing::info!(model = %model_dir.display(), category = pipeline.category(), backend = pipeline.predictor.backend(), "model loaded");

    let context = ros::context_from_env()?;
    // `ros2 param set`: ros2-client's services call the validator, then the set action, which
    // hands the change to the main loop.
    let (param_tx, param_rx) = std::sync::mpsc::channel::<(String, ParamValue)>();
    let startup = params.clone();
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true)
        .parameter_validator(Box::new(move |name, value| {
            let value = param_value(value).ok_or_else(|| format!("parameter {name}: unsupported type"))?;
            config::check_update(&startup, name, &value).map(|_| ()).map_err(|e| e.to_string())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            if let Some(value) = param_value(value) {
                let _ = param_tx.send((name.to_string(), value));
            }
            Ok(())
        }));
    for (k, v) in &params {
        options = options.declare_parameter(k, ros_value(v));
    }
    let node_name = ros::node_name(&fqn)?;
    let mut node = context.new_node(node_name, options)?;
    tracing::info!(node = %fqn, domain = context.domain_id(), "node started");

    let input_qos = ros::input_qos(config.input_reliability == InputReliability::Reliable, config.input_depth);
    let (image_sub, shm_frames) = match config.image_transport {
        ImageTransport::Dds => {
            (Some(ros::subscribe::<Image>(&mut node, args.remap("image"), input_qos.clone())?), None)
        }
        ImageTransport::Iceoryx2 => {
            let service = match config.iceoryx2_image_service.as_str() {
                "" => shm::service_for_topic(args.remap("image")),
                name => name.to_string(),
            };
            let frames = FrameSubscriber::new(NODE_NAME, &service).context("subscribing to frames over iceoryx2")?;
            tracing::info!(service, "frames from iceoryx2");
            (None, Some(frames))
        }
    };
    let detections_sub = ros::subscribe::<Detection2DArray>(&mut node, args.remap("detections"), input_qos.clone())?;
    let info_sub = ros::subscribe::<CameraInfo>(&mut node, args.remap("camera_info"), input_qos.clone())?;
    // use_sim_time: the node's clock is /clock (rosgraph_msgs/Clock, as `ros2 bag play --clock` and
    // `inn3d_bag play --clock` publish it). ros2-client's own sim time listens for another type.
    let clock_sub = if config.use_sim_time {
        Some(ros::subscribe::<Clock>(&mut node, "/clock", ros::input_qos(false, 1))?)
    } else {
        None
    };
    let mut sim_now: Option<inn3d_msgs::builtin_interfaces::Time> = None;
    let out_qos = ros::output_qos(10);
    let mut outputs = Outputs {
        keypoints: ros::publisher(&mut node, args.remap("keypoints"), out_qos.clone())?,
        skeletons: ros::publisher(&mut node, args.remap("skeletons"), out_qos.clone())?,
        detections_3d: ros::publisher(&mut node, args.remap("detections_3d"), out_qos.clone())?,
        markers: ros::publisher(&mut node, args.remap("markers"), out_qos.clone())?,
        debug_image: ros::publisher(&mut node, args.remap("debug_image"), ros::output_qos(2))?,
        diagnostics: ros::publisher(&mut node, args.remap("/diagnostics"), out_qos.clone())?,
        tf: None,
        shm_results: None,
    };
    if !config.iceoryx2_results_service.is_empty() {
        let service = &config.iceoryx2_results_service;
        let publisher = ResultsPublisher::new(NODE_NAME, service).context("publishing results over iceoryx2")?;
        tracing::info!(service, "processed frames to iceoryx2");
        outputs.shm_results = Some(publisher);
    }
    if config.publish_tf {
        outputs.tf = Some(ros::publisher(&mut node, args.remap("/tf"), out_qos)?);
    }
    smol::spawn(node.spinner()?.spin()).detach();

    let mut tracker = Tracker::new(config.track_min_iou, config.track_timeout);
    let mut stats = Stats::new(pipeline.predictor.backend(), &pipeline.predictor.model().category);
    // A frame in shared memory stays borrowed while it waits for its detections, and a
    // subscriber may hold only so many.
    let queue_size = match config.image_transport {
        ImageTransport::Dds => config.sync_queue_size,
        ImageTransport::Iceoryx2 => config.sync_queue_size.min(shm::SUBSCRIBER_BORROWED - 1),
    };
    let mut sync: ApproximateSync<(InputFrame, Instant), Detection2DArray> =
        ApproximateSync::new(config.sync_slop, queue_size).with_max_stamp_skew(config.max_stamp_skew);
    let mut incoming: Vec<InputFrame> = Vec::new();
    let mut intrinsics: Option<Intrinsics> = None;
    let mut events = Vec::new();
    let mut last_diagnostics = Instant::now();
    let mut period = Duration::from_secs_f64(config.diagnostics_period);
    loop {
        let mut busy = false;
        for (name, value) in param_rx.try_iter() {
            if params.get(&name) == Some(&value) {
                continue;
            }
            match config::check_update(&params, &name, &value) {
                Ok(updated) => {
                    tracing::info!(parameter = %name, value = ?value, "parameter set");
                    params.insert(name, value);
                    tracker.set_limits(updated.track_min_iou, updated.track_timeout);
                    period = Duration::from_secs_f64(updated.diagnostics_period);
                    pipeline.config = updated;
                }
                Err(e) => tracing::warn!(error = %e, "parameter change refused"),
            }
        }
        busy |= take_all(&info_sub, &mut stats, "camera_info_decode", |info, stats| {
            intrinsics = Intrinsics::from_camera_info(&info);
            if intrinsics.is_none() {
                stats.error("camera_info_invalid", &"CameraInfo.K is unset or not finite");
            }
            stats.camera_info = intrinsics.is_some();
        });
        busy |= take_all(&detections_sub, &mut stats, "detections_decode", |d, stats| {
            if stats.detections_in == 0 {
                tracing::info!(detections = d.detections.len(), "first detections");
            }
            stats.detections_in += 1;
            if config.use_detections {
                sync.push_detections(d.header.stamp.as_nanos(), d, &mut events);
            }
        });
        if let Some(sub) = &image_sub {
            busy |= take_all(sub, &mut stats, "image_decode", |img, stats| {
                incoming.push(InputFrame::Dds(img, stats.images_in + incoming.len() as u64));
            });
        }
        if let Some(frames) = &shm_frames {
            busy |= receive_frames(frames, &mut stats, &mut incoming);
        }
        // Load shedding: of the frames that became ready since the last pass, only the newest is
        // processed; the others are counted as dropped_overload (a node that falls behind answers
        // the latest frame, not a backlog).
        let mut newest: Option<Frame> = None;
        for image in incoming.drain(..) {
            if stats.images_in == 0 {
                let (width, height, encoding) = image.describe();
                tracing::info!(width, height, encoding, "first image");
            }
            stats.image_in();
            let received = Instant::now();
            if config.use_detections {
                sync.push_image(image.stamp_ns(), (image, received), &mut events);
            } else {
                keep_newest(&mut newest, Frame { image, detections: None, received }, &mut stats);
            }
        }
        for event in events.drain(..) {
            match event {
                SyncEvent::Pair((image, received), dets) => {
                    keep_newest(&mut newest, Frame { image, detections: Some(dets), received }, &mut stats)
                }
                SyncEvent::UnmatchedImage(_) => {
                    stats.error("image_without_detections", &"no detections within sync_slop")
                }
                SyncEvent::UnmatchedDetections(_) => stats.count("detections_without_image", 1),
                SyncEvent::SkewedImage(_) => {
                    stats.error("image_stamp_skewed", &"image stamp too far from the detections' (max_stamp_skew)")
                }
                SyncEvent::SkewedDetections(_) => stats.count("detections_stamp_skewed", 1),
            }
        }
        if let Some(frame) = newest {
            handle_frame(&mut pipeline, &mut tracker, &node, &mut outputs, &mut stats, intrinsics, frame);
        }
        if let Some(sub) = &clock_sub {
            busy |= take_all(sub, &mut stats, "clock_decode", |c, _| sim_now = Some(c.clock));
        }
        if last_diagnostics.elapsed() >= period {
            last_diagnostics = Instant::now();
            let stamp = if config.use_sim_time { sim_now.unwrap_or_default() } else { ros::now() };
            let header = Header { stamp, frame_id: String::new() };
            publish("diagnostics", &outputs.diagnostics, stats.to_msg(header, &fqn));
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Keeps the newer (by stamp) of `frame` and `slot`'s, counting the other as dropped_overload.
fn keep_newest(slot: &mut Option<Frame>, frame: Frame, stats: &mut Stats) {
    if let Some(old) = slot.take() {
        stats.overload_drop();
        *slot = Some(if old.image.stamp_ns() > frame.image.stamp_ns() { old } else { frame });
    } else {
        *slot = Some(frame);
    }
}

/// An image with its detections (none: the whole image is the object), as received.
struct Frame {
    image: InputFrame,
    detections: Option<Detection2DArray>,
    received: Instant,
}

fn handle_frame(
    pipeline: &mut Pipeline,
    tracker: &mut Tracker,
    node: &Node,
    outputs: &mut Outputs,
    stats: &mut Stats,
    intrinsics: Option<Intrinsics>,
    Frame { image, detections, received }: Frame,
) {
    let frame = match image.view() {
        Ok(view) => view,
        Err(e) => return stats.error(e.kind(), &e),
    };
    let mut result = pipeline.process_frame(&frame, detections.as_ref(), intrinsics);
    let header = image.header();
    let boxes: Vec<(&str, _)> = result.objects.iter().map(|o| (o.class_id.as_str(), o.bbox)).collect();
    let track_ids = tracker.assign(header.stamp.as_nanos() as f64 * 1e-9, &boxes);
    for (o, id) in result.objects.iter_mut().zip(track_ids) {
        o.track_id = id;
    }
    for (reason, n) in &result.skipped {
        stats.errors_of(reason.as_str(), *n, &format!("{n} detection(s) in the frame stamped {:?}", header.stamp));
    }
    // The pipeline holds the node's parameters and the model's skeleton; borrow both.
    let (config, skeleton) = (&pipeline.config, pipeline.predictor.skeleton());
    let header = &header;
    let objects = &result.objects;
    let threshold = config.keypoint_score_threshold;
    publish("keypoints", &outputs.keypoints, outputs::keypoints(header, skeleton, objects, threshold));
    publish("skeletons", &outputs.skeletons, outputs::skeletons(header, skeleton, objects));
    publish("detections_3d", &outputs.detections_3d, outputs::detections_3d(header, objects));
    let markers = outputs::markers(header, skeleton, objects, config.marker_lifetime);
    publish("markers", &outputs.markers, markers);
    if let Some(tf) = &outputs.tf {
        let transforms = outputs::transforms(header, objects, &config.tf_child_prefix);
        publish("tf", tf, TFMessage { transforms });
    }
    if config.debug_image
        && outputs.debug_image.get_subscription_count(node) > 0
        && let Some(rgb) = overlay::render(&frame, skeleton, objects)
    {
        publish("debug_image", &outputs.debug_image, encode_rgb8(header.clone(), frame.width, frame.height, rgb));
    }
    if let Some(results) = &mut outputs.shm_results {
        let records: Vec<_> = objects.iter().map(|o| shm::results::object_record(o, threshold)).collect();
        let sent = image.shm_parts().and_then(|(frame_header, rows)| {
            results.publish(frame_header, rows, &skeleton.category, &records, result.inference_ms)
        });
        if let Err(e) = sent {
            stats.error("iceoryx2_publish", &e);
        }
    }
    stats.frame_out(objects.len(), result.inference_ms, received.elapsed().as_secs_f64() * 1e3);
}

/// Takes every frame waiting in shared memory (bounded, like `take_all`); true when any came.
fn receive_frames(frames: &FrameSubscriber, stats: &mut Stats, incoming: &mut Vec<InputFrame>) -> bool {
    for _ in 0..shm::SUBSCRIBER_BUFFER {
        match frames.receive() {
            Ok(Some(frame)) => incoming.push(InputFrame::Shm(frame)),
            Ok(None) => break,
            Err(e) => {
                stats.error("iceoryx2_receive", &e);
                break;
            }
        }
    }
    !incoming.is_empty()
}

/// Publishes `msg`; a failure (no space in a reliable writer's window) is logged, never fatal.
fn publish<M: serde::Serialize + std::fmt::Debug>(what: &str, publisher: &Publisher<M>, msg: M) {
    if let Err(e) = publisher.publish(msg) {
        tracing::debug!(what, error = ?e, "publish failed");
    }
}

/// Hands every waiting message of `sub` to `f`; a message that does not decode (truncated or
/// corrupt CDR) is counted as `kind` and skipped. True when anything arrived.
fn take_all<M: RosMessage + 'static>(
    sub: &Subscription<M>,
    stats: &mut Stats,
    kind: &str,
    mut f: impl FnMut(M, &mut Stats),
) -> bool {
    let mut any = false;
    // Bounded, so a reader that keeps failing cannot starve the other inputs.
    for _ in 0..1000 {
        match sub.take() {
            Ok(Some((m, _))) => {
                any = true;
                f(m, stats);
            }
            Ok(None) => return any,
            Err(e) => {
                any = true;
                stats.error(kind, &format!("{e:?}"));
            }
        }
    }
    any
}

/// A ROS parameter value as ours; None for types no parameter of ours has (byte arrays, unset).
fn param_value(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v.clone() {
        ParameterValue::Boolean(b) => ParamValue::Bool(b),
        ParameterValue::Integer(i) => ParamValue::Integer(i),
        ParameterValue::Double(d) => ParamValue::Double(d),
        ParameterValue::String(s) => ParamValue::String(s),
        ParameterValue::BooleanArray(a) => ParamValue::BoolArray(a),
        ParameterValue::IntegerArray(a) => ParamValue::IntegerArray(a),
        ParameterValue::DoubleArray(a) => ParamValue::DoubleArray(a),
        ParameterValue::StringArray(a) => ParamValue::StringArray(a),
        _ => return None,
    })
}

fn ros_value(v: &ParamValue) -> ParameterValue {
    match v.clone() {
        ParamValue::Bool(b) => ParameterValue::Boolean(b),
        ParamValue::Integer(i) => ParameterValue::Integer(i),
        ParamValue::Double(d) => ParameterValue::Double(d),
        ParamValue::String(s) => ParameterValue::String(s),
        ParamValue::BoolArray(a) => ParameterValue::BooleanArray(a),
        ParamValue::IntegerArray(a) => ParameterValue::IntegerArray(a),
        ParamValue::DoubleArray(a) => ParameterValue::DoubleArray(a),
        ParamValue::StringArray(a) => ParameterValue::StringArray(a),
    }
}
