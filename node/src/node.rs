//! The node's behaviour without its transport: inputs in (`on_camera_info`, `on_detections`,
//! `on_image`, `set_parameter`), at most one frame out per pass (`take_frame`, `on_frame`), and
//! the diagnostics it keeps. `live::LiveNode` feeds it from DDS and iceoryx2; tests feed it
//! directly. A frame goes one way: received → paired with its detections (`sync`) → the newest
//! ready pair kept (load shedding) → `pipeline` → tracks → filtered poses (`track_smoothing`) →
//! messages → a [`FrameSink`].

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use inn3d_launch::ParamValue;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::vision_msgs::{Detection2DArray, Detection3DArray};
use inn3d_msgs::visualization_msgs::MarkerArray;

use crate::config::{self, ImageTransport, NodeConfig};
use crate::depth_queue::{DepthQueue, depth_view};
use crate::diagnostics::Stats;
use crate::frame_input::InputFrame;
use crate::image::encode_rgb8;
use crate::pipeline::Pipeline;
use crate::reason::Reason;
use crate::shm::layout::ObjectRecord;
use crate::stage::Stage;
use crate::sync::{ApproximateSync, SyncEvent};
use crate::track::Tracker;
use crate::track_smoothing::TrackSmoother;
use crate::{outputs, overlay, shm};
use inn3d_model::metric_pose::Intrinsics;

/// Longer `header.frame_id`s are refused (`frame_id_too_long`): a TF frame name is a few dozen
/// bytes, and every output message copies it, once per object in the marker and skeleton arrays.
pub const MAX_FRAME_ID_BYTES: usize = 256;

/// The node's parameters by name, as declared to ROS.
pub type Params = BTreeMap<String, ParamValue>;

/// An image with its detections (none: the whole image is the object), as received.
#[derive(Debug)]
pub struct Frame {
    pub image: InputFrame,
    pub detections: Option<Detection2DArray>,
    pub received: Instant,
}

/// What one processed frame publishes. Every message carries the image's header.
#[derive(Debug)]
pub struct FrameOutput {
    pub header: Header,
    pub keypoints: ObjectKeypointsArray,
    pub skeletons: Skeleton3DArray,
    pub detections_3d: Detection3DArray,
    pub markers: MarkerArray,
    /// When `publish_tf` is set.
    pub tf: Option<TFMessage>,
    /// When `debug_image` is set and the sink wants one.
    pub debug_image: Option<Image>,
    /// The objects for the processed-frames service over iceoryx2.
    pub records: Vec<ObjectRecord>,
    pub category: String,
    pub inference_ms: f64,
}

/// A sink's failure to send a frame's messages: counted under `kind`, never fatal.
#[derive(Debug, thiserror::Error)]
#[error("{reason}: {source}")]
pub struct SendError {
    pub reason: Reason,
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

/// Where processed frames go: the DDS publishers in the live node, a list in tests.
pub trait FrameSink {
    /// Whether anyone looks at the debug overlay (it costs a render and a frame-sized message).
    fn wants_debug_image(&self) -> bool;
    fn send(&mut self, frame: &Frame, output: FrameOutput) -> Result<(), SendError>;
}

type FrameSync = ApproximateSync<(InputFrame, Instant), Detection2DArray>;

pub struct Inn3dNode {
    name: String,
    params: Params,
    pipeline: Pipeline,
    tracker: Tracker,
    smoother: TrackSmoother,
    sync: FrameSync,
    events: Vec<SyncEvent<(InputFrame, Instant), Detection2DArray>>,
    /// The newest frame ready since the last `take_frame`.
    ready: Option<Frame>,
    /// With `use_depth`: the depth images waiting for their frames.
    depths: DepthQueue,
    intrinsics: Option<Intrinsics>,
    stats: Stats,
    diagnostics_period: Duration,
    last_diagnostics: Instant,
}

impl Inn3dNode {
    /// A node named `name` (fully qualified) serving `pipeline`, whose configuration `params`
    /// hold.
    pub fn new(name: &str, params: Params, pipeline: Pipeline) -> Inn3dNode {
        let config = pipeline.config();
        // A frame in shared memory stays borrowed while it waits for its detections, and a
        // subscriber may hold only so many.
        let queue_size = match config.image_transport {
            ImageTransport::Dds => config.sync_queue_size,
            ImageTransport::Iceoryx2 => config.sync_queue_size.min(shm::SUBSCRIBER_BORROWED - 1),
        };
        let sync = ApproximateSync::new(config.sync_slop, queue_size).with_max_stamp_skew(config.max_stamp_skew);
        Inn3dNode {
            name: name.into(),
            tracker: Tracker::new(config.track_min_iou, config.track_timeout),
            smoother: TrackSmoother::new(config.filter),
            stats: Stats::new(pipeline.predictor().backend(), pipeline.category_list())
                .with_estimator(pipeline.predictor().estimator_choice()),
            diagnostics_period: Duration::from_secs_f64(config.diagnostics_period),
            last_diagnostics: Instant::now(),
            sync,
            events: Vec::new(),
            ready: None,
            depths: DepthQueue::new(config.sync_queue_size, config.sync_slop),
            intrinsics: None,
            params,
            pipeline,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn config(&self) -> &NodeConfig {
        self.pipeline.config()
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// `ros2 param set`: a runtime parameter takes effect from the next frame; anything else is
    /// refused with a warning (the validator refuses it over the wire first).
    pub fn set_parameter(&mut self, name: String, value: ParamValue) {
        if let Some(updated) = config::apply_update(&mut self.params, name, value, config::check_update) {
            self.tracker.set_limits(updated.track_min_iou, updated.track_timeout);
            self.smoother.set_settings(updated.filter);
            self.diagnostics_period = Duration::from_secs_f64(updated.diagnostics_period);
            self.pipeline.set_config(updated);
        }
    }

    /// A message that did not decode (truncated or corrupt CDR, a failed shared-memory read):
    /// counted by its reason and skipped.
    pub fn on_bad_message(&mut self, reason: Reason, detail: &dyn std::fmt::Display) {
        self.stats.error(reason, detail);
    }

    pub fn on_camera_info(&mut self, info: &CameraInfo) {
        self.intrinsics = Intrinsics::from_k(&info.k);
        if self.intrinsics.is_none() {
            self.stats.skip(Reason::CameraInfoInvalid);
        }
        self.stats.camera_info = self.intrinsics.is_some();
    }

    pub fn on_detections(&mut self, detections: Detection2DArray) {
        if self.stats.detections_in == 0 {
            tracing::info!(detections = detections.detections.len(), "first detections");
        }
        self.stats.detections_in += 1;
        if self.config().use_detections {
            self.sync.push_detections(detections.header.stamp.as_nanos(), detections, &mut self.events);
            self.collect_pairs();
        }
    }

    /// A `depth` image (with `use_depth`): checked and queued for its frame; a malformed one is
    /// counted by kind and skipped.
    pub fn on_depth(&mut self, depth: Image) {
        if self.stats.depth_in == 0 {
            tracing::info!(width = depth.width, height = depth.height, encoding = depth.encoding, "first depth image");
        }
        self.stats.depth_in += 1;
        match self.depths.push(depth) {
            Ok(true) => self.stats.count(Reason::DepthWithoutImage, 1),
            Ok(false) => {}
            Err(e) => self.stats.error(Reason::from(&e), &e),
        }
    }

    /// The number of images received so far (a DDS frame's sequence number).
    pub fn images_received(&self) -> u64 {
        self.stats.images_in
    }

    pub fn on_image(&mut self, image: InputFrame) {
        if self.stats.images_in == 0 {
            let (width, height, encoding) = image.describe();
            tracing::info!(width, height, encoding, "first image");
        }
        self.stats.image_in();
        let received = Instant::now();
        if self.config().use_detections {
            self.sync.push_image(image.stamp_ns(), (image, received), &mut self.events);
            self.collect_pairs();
        } else {
            self.keep_newest(Frame { image, detections: None, received });
        }
    }

    fn collect_pairs(&mut self) {
        for event in std::mem::take(&mut self.events) {
            match event {
                SyncEvent::Pair((image, received), detections) => {
                    self.keep_newest(Frame { image, detections: Some(detections), received })
                }
                // An unused image is logged; unused detections are only counted (a detector
                // that runs ahead of the camera at start-up is no fault).
                SyncEvent::UnmatchedImage(_) | SyncEvent::SkewedImage(_) => {
                    Reason::of_sync(&event).into_iter().for_each(|reason| self.stats.skip(reason))
                }
                SyncEvent::UnmatchedDetections(_) | SyncEvent::SkewedDetections(_) => {
                    Reason::of_sync(&event).into_iter().for_each(|reason| self.stats.count(reason, 1))
                }
            }
        }
    }

    /// Load shedding: of the frames that became ready since the last `take_frame`, only the
    /// newest (by stamp) is kept; the others are counted as dropped_overload. A node that falls
    /// behind answers the latest frame, not a backlog.
    fn keep_newest(&mut self, frame: Frame) {
        let kept = match self.ready.take() {
            Some(old) => {
                self.stats.overload_drop();
                if old.image.stamp_ns() > frame.image.stamp_ns() { old } else { frame }
            }
            None => frame,
        };
        self.ready = Some(kept);
    }

    /// The frame to process now, if one is ready.
    pub fn take_frame(&mut self) -> Option<Frame> {
        self.ready.take()
    }

    /// One frame through the model into `sink`. Bad frames and detections are counted and
    /// skipped.
    pub fn on_frame(&mut self, frame: Frame, sink: &mut dyn FrameSink) {
        // From arrival to here: waiting for the detections, and behind the frame before it.
        let wait_ms = frame.received.elapsed().as_secs_f64() * 1e3;
        let view = match frame.image.view() {
            Ok(view) => view,
            Err(e) => return self.stats.error(Reason::from(&e), &e),
        };
        let header = frame.image.header();
        let frame_id_len = header.frame_id.len();
        if frame_id_len > MAX_FRAME_ID_BYTES {
            let detail = format!("a frame_id of {frame_id_len} bytes (at most {MAX_FRAME_ID_BYTES})");
            return self.stats.error(Reason::FrameIdTooLong, &detail);
        }
        let stamp_ns = header.stamp.as_nanos();
        let depth_message = self.paired_depth(stamp_ns, [view.width, view.height]);
        let depth = depth_message.as_ref().and_then(|d| depth_view(d).ok());
        let mut result = self.pipeline.process_frame(&view, frame.detections.as_ref(), self.intrinsics, depth.as_ref());
        self.count_depth_fits(&result.objects);
        let boxes: Vec<(&str, _)> = result.objects.iter().map(|o| (o.class_id.as_str(), o.bbox)).collect();
        let stamp_s = header.stamp.as_nanos() as f64 * 1e-9;
        let track_ids = self.tracker.assign(stamp_s, &boxes);
        for (o, id) in result.objects.iter_mut().zip(track_ids) {
            o.track_id = id;
        }
        if self.pipeline.config().smoothing {
            let started = Instant::now();
            for step in self.smoother.apply(stamp_s, &mut result.objects) {
                self.stats.filter_step(step);
            }
            result.stages.push((Stage::Filter, started.elapsed().as_secs_f64() * 1e3));
        }
        for (reason, n) in &result.skipped {
            let detail = format!("{n} detection(s) in the frame stamped {:?}", header.stamp);
            self.stats.errors_of(Reason::Skipped(*reason), *n, &detail);
        }
        let messages_start = Instant::now();
        let config = self.pipeline.config();
        let objects = &result.objects;
        let threshold = config.keypoint_score_threshold;
        let debug_image = (config.debug_image && sink.wants_debug_image())
            .then(|| overlay::render(&view, objects))
            .flatten()
            .map(|rgb| encode_rgb8(header.clone(), view.width, view.height, rgb));
        let output = FrameOutput {
            keypoints: outputs::keypoints(&header, objects, threshold),
            skeletons: outputs::skeletons(&header, objects),
            detections_3d: outputs::detections_3d(&header, objects),
            markers: outputs::markers(&header, objects, config.marker_lifetime),
            tf: config
                .publish_tf
                .then(|| TFMessage { transforms: outputs::transforms(&header, objects, &config.tf_child_prefix) }),
            debug_image,
            records: objects.iter().map(|o| shm::results::object_record(o, threshold)).collect(),
            category: self.pipeline.category_list().to_string(),
            inference_ms: result.inference_ms,
            header,
        };
        let publish_start = Instant::now();
        if let Err(e) = sink.send(&frame, output) {
            self.stats.error(e.reason.clone(), &e);
        }
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        self.stats.stage(Stage::Wait, wait_ms);
        for &(stage, stage_ms) in &result.stages {
            self.stats.stage(stage, stage_ms);
        }
        self.stats.stage(Stage::Messages, ms(publish_start - messages_start));
        self.stats.stage(Stage::Publish, ms(publish_start.elapsed()));
        let latency_ms = frame.received.elapsed().as_secs_f64() * 1e3;
        self.stats.frame_out(result.objects.len(), result.inference_ms, latency_ms);
        // On /clock the stamps are the bag's: no wall-clock lag to speak of.
        if !self.pipeline.config().use_sim_time {
            self.stats.stamp_lag((crate::ros::now().as_nanos() - stamp_ns) as f64 * 1e-6);
        }
    }

    /// With `use_depth`: the depth image of the frame stamped `stamp_ns` of `size` (width,
    /// height), or none (counted: none within `sync_slop`, or another size than the frame's).
    fn paired_depth(&mut self, stamp_ns: i64, size: [usize; 2]) -> Option<Image> {
        if !self.config().use_depth {
            return None;
        }
        let mut passed = 0;
        let depth = self.depths.take_for(stamp_ns, &mut passed);
        if passed > 0 {
            self.stats.count(Reason::DepthWithoutImage, passed);
        }
        let Some(depth) = depth else {
            self.stats.skip(Reason::DepthUnpaired);
            return None;
        };
        if [depth.width as usize, depth.height as usize] != size {
            let detail =
                format!("depth {}x{} for a {}x{} frame: size prior", depth.width, depth.height, size[0], size[1]);
            self.stats.error(Reason::DepthSizeMismatch, &detail);
            return None;
        }
        Some(depth)
    }

    /// How many objects depth placed, and why the others kept the size prior (too few readings,
    /// or no camera_info to make the pose metric).
    fn count_depth_fits(&mut self, objects: &[crate::pipeline::ObjectResult]) {
        for o in objects {
            match &o.depth_fit {
                Some(Ok(_)) => self.stats.objects_depth_fitted += 1,
                Some(Err(why)) => self.stats.error(Reason::NoDepthFit(*why), why),
                None => {}
            }
        }
    }

    /// How long until `diagnostics_due` has a message (zero when it has one now).
    pub fn until_diagnostics(&self) -> Duration {
        self.diagnostics_period.saturating_sub(self.last_diagnostics.elapsed())
    }

    /// The diagnostics of the period just ended, once every `diagnostics_period`; `stamp` gives
    /// the node's clock (wall or /clock).
    pub fn diagnostics_due(&mut self, stamp: impl FnOnce() -> Time) -> Option<DiagnosticArray> {
        if self.last_diagnostics.elapsed() < self.diagnostics_period {
            return None;
        }
        self.last_diagnostics = Instant::now();
        let header = Header { stamp: stamp(), frame_id: String::new() };
        Some(self.stats.to_msg(header, &self.name))
    }
}
