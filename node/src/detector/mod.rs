//! `inn3d_detector` without its transport: frames in, the newest one through the COCO detector
//! (`inn3d_model::detect`), a vision_msgs/Detection2DArray out with the frame's header and COCO
//! class names as class ids. `live::detector` wires it to ROS 2.

pub mod config;

use std::time::{Duration, Instant};

use inn3d_launch::ParamValue;
use inn3d_model::detect::{DetectOptions, Detection, Detector};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::geometry_msgs::PoseWithCovariance;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};

pub use config::DetectorConfig;

use crate::diagnostics::Stats;
use crate::frame_input::InputFrame;
use crate::node::Params;
use crate::reason::Reason;

pub struct DetectorNode {
    name: String,
    params: Params,
    config: DetectorConfig,
    detector: Detector,
    /// The newest frame received since the last `take_frame`, with its arrival.
    ready: Option<(InputFrame, Instant)>,
    stats: Stats,
    last_diagnostics: Instant,
}

impl DetectorNode {
    pub fn new(name: &str, params: Params, config: DetectorConfig, detector: Detector) -> DetectorNode {
        let stats = Stats::new(detector.backend(), "detector");
        DetectorNode {
            name: name.into(),
            params,
            config,
            detector,
            ready: None,
            stats,
            last_diagnostics: Instant::now(),
        }
    }

    /// The parameters as they are now (`ros2 param set` included).
    pub fn params(&self) -> &Params {
        &self.params
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn images_received(&self) -> u64 {
        self.stats.images_in
    }

    /// `ros2 param set`: a runtime parameter takes effect from the next frame.
    pub fn set_parameter(&mut self, name: String, value: ParamValue) {
        if let Some(updated) = crate::config::apply_update(&mut self.params, name, value, config::check_update) {
            self.config = updated;
        }
    }

    pub fn on_bad_message(&mut self, reason: Reason, detail: &dyn std::fmt::Display) {
        self.stats.error(reason, detail);
    }

    /// Load shedding as the lifting node's: of the frames since the last `take_frame` only the
    /// newest is kept, the others count as dropped_overload.
    pub fn on_image(&mut self, image: InputFrame) {
        self.stats.image_in();
        if let Some((old, _)) = &self.ready {
            self.stats.overload_drop();
            if old.stamp_ns() > image.stamp_ns() {
                return;
            }
        }
        self.ready = Some((image, Instant::now()));
    }

    pub fn take_frame(&mut self) -> Option<(InputFrame, Instant)> {
        self.ready.take()
    }

    /// The detections of one frame, or None for a frame that cannot be read (counted).
    pub fn on_frame(&mut self, (image, received): (InputFrame, Instant)) -> Option<Detection2DArray> {
        let view = match image.view() {
            Ok(view) => view,
            Err(e) => {
                self.stats.error(Reason::from(&e), &e);
                return None;
            }
        };
        let c = &self.config;
        let options = DetectOptions {
            score_threshold: c.score_threshold,
            iou_threshold: c.iou_threshold,
            classes: c.classes.clone(),
            max_detections: c.max_detections,
        };
        let started = Instant::now();
        let found = match self.detector.detect(&view, &options) {
            Ok(found) => found,
            Err(e) => {
                self.stats.error(Reason::DetectionFailed, &e);
                return None;
            }
        };
        let inference_ms = started.elapsed().as_secs_f64() * 1e3;
        let msg = detections_msg(&image.header(), &found);
        self.stats.frame_out(found.len(), inference_ms, received.elapsed().as_secs_f64() * 1e3);
        Some(msg)
    }

    /// How long until `diagnostics_due` has a message (zero when it has one now).
    pub fn until_diagnostics(&self) -> Duration {
        Duration::from_secs_f64(self.config.diagnostics_period).saturating_sub(self.last_diagnostics.elapsed())
    }

    pub fn diagnostics_due(&mut self, stamp: impl FnOnce() -> Time) -> Option<DiagnosticArray> {
        if self.last_diagnostics.elapsed() < Duration::from_secs_f64(self.config.diagnostics_period) {
            return None;
        }
        self.last_diagnostics = Instant::now();
        Some(self.stats.to_msg(Header { stamp: stamp(), frame_id: String::new() }, &self.name))
    }
}

/// One frame's detections as vision_msgs, each with the frame's header and its index as id.
pub fn detections_msg(header: &Header, found: &[Detection]) -> Detection2DArray {
    let detections = found
        .iter()
        .enumerate()
        .map(|(k, d)| Detection2D {
            header: header.clone(),
            results: vec![ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: d.class.clone(), score: d.score },
                pose: PoseWithCovariance::default(),
            }],
            bbox: BoundingBox2D {
                center: Pose2D { position: Point2D { x: d.bbox.cx, y: d.bbox.cy }, theta: 0.0 },
                size_x: d.bbox.width,
                size_y: d.bbox.height,
            },
            id: k.to_string(),
        })
        .collect();
    Detection2DArray { header: header.clone(), detections }
}
