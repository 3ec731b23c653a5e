//! The node's parameters (ROS 2 names, types and defaults; documented in
//! `launch_cfg/params/inn3d.yaml`), read from defaults < `--params-file` < `-p`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use inn3d_launch::ParamValue;
use inn3d_model::infer::int8::Int8Mode;
use inn3d_model::infer::{Backend, Spinning};
use inn3d_model::pose_filter::FilterSettings;

use crate::qos::QosOverrides;
use crate::ros::ServiceWire;

mod reader;
mod updates;

pub(crate) use reader::Reader;
pub use updates::check_update;
pub(crate) use updates::{apply_update, updated};

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("parameter {name}: expected {expected}, got {got}")]
    Type { name: String, expected: &'static str, got: &'static str },
    #[error("parameter {name}: {reason}")]
    Value { name: String, reason: String },
    #[error("parameter {0}: read at start-up only (set it in the params file or with -p and restart the node)")]
    ReadOnly(String),
    #[error("parameter {0}: no such parameter")]
    Unknown(String),
}

/// Parameters that `ros2 param set` may change while the node runs: they are read per frame.
/// The others choose the model, the inference threads and the subscriptions, so they are read
/// at start-up.
pub const RUNTIME_PARAMETERS: &[&str] = &[
    "class_ids",
    "min_detection_score",
    "crop_margin",
    "max_objects",
    "keypoint_score_threshold",
    "mirror_averaging",
    "refine",
    "object_size",
    "object_size_rel_std",
    "marker_lifetime",
    "track_min_iou",
    "track_timeout",
    "smoothing",
    "smoothing_time_constant",
    "smoothing_shape_time_constant",
    "flip_gate_deg",
    "flip_hold_frames",
    "outlier_gate_sigma",
    "tf_child_prefix",
    "debug_image",
    "diagnostics_period",
];

/// Where the node takes its frames from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageTransport {
    /// The `image` topic (sensor_msgs/Image over DDS).
    Dds,
    /// An iceoryx2 service on the same host (zero-copy; `shm`).
    Iceoryx2,
}

/// Delivery of the input subscriptions (outputs are always reliable).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputReliability {
    BestEffort,
    Reliable,
}

#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// Exported model directory (model.json, keypoints.onnx, interpreter.onnx); empty: the bundled chair (`models/chair_photo`).
    pub model_dir: Option<PathBuf>,
    /// Several models in one node (instead of `model_dir`): each a model directory, or the name
    /// of a bundled one (`chair_photo`, `sofa`, ...). A detection goes to the first model whose
    /// category or COCO classes name its class.
    pub models: Vec<String>,
    /// With `models`: each model's size prior in metres, in the same order (empty: each
    /// category's typical size, `inn3d_model::metric_pose::typical_diagonal`).
    pub object_sizes: Vec<f64>,
    /// Configure and activate at start (the lifecycle's first two transitions); false: start
    /// unconfigured and wait for `~/change_state`.
    pub autostart: bool,
    /// The lifecycle services' wire layout, as the callers' RMW has it (start-up only).
    pub service_mapping: ServiceWire,
    /// `auto` (ONNX Runtime, else tract), `ort` or `tract`.
    pub backend: Backend,
    pub inference_threads: usize,
    /// When ONNX Runtime's idle threads spin-wait: `false` (never), `during_run` (between a
    /// graph's ops only, asleep between frames), `true` (always: a busy core).
    pub inference_spinning: Spinning,
    /// When the keypoint estimator runs its int8 graph: `auto` (where it is safe, no less
    /// accurate and faster on this CPU), `true` or `false` (`inn3d_model::infer::int8`).
    pub int8_estimator: Int8Mode,
    /// Pair images with `detections`; false: the whole image is one centred object (the paper's setting).
    pub use_detections: bool,
    /// Subscribe to `depth` (sensor_msgs/Image, 16UC1 millimetres or 32FC1 metres, registered
    /// to the colour camera) and scale each metric pose to the depth at its visible keypoints
    /// (`inn3d_model::depth`); a frame with no depth within `sync_slop` keeps the size prior.
    pub use_depth: bool,
    /// Detection class ids this node lifts (empty, or only empty strings: all; a YAML file cannot
    /// type an empty list, so `[""]` is the way to say none).
    pub class_ids: Vec<String>,
    pub min_detection_score: f64,
    /// The detection box is scaled by this before it is grown to the model's aspect ratio.
    pub crop_margin: f64,
    /// Most objects lifted per frame (the rest are counted as dropped).
    pub max_objects: usize,
    pub sync_slop: f64,
    pub sync_queue_size: usize,
    /// Seconds a stamp may lie from the other topic's newest before it is treated as skewed
    /// (it may pair, but cannot expire other messages; see `sync`).
    pub max_stamp_skew: f64,
    pub input_reliability: InputReliability,
    pub input_depth: usize,
    /// Keypoints whose heatmap peak is below this are published as not visible.
    pub keypoint_score_threshold: f64,
    /// Run the estimator on each crop and its mirror image and average the heatmaps (twice its time).
    pub mirror_averaging: bool,
    /// Refine each object after the interpreter (Levenberg–Marquardt on its decoded keypoints,
    /// weighted by their scores, pulled towards the interpreter's answer; `inn3d_model::refine`).
    pub refine: bool,
    /// Size prior: the object's 3D skeleton diagonal in metres (fixes the metric scale).
    pub object_size: f64,
    /// Relative standard deviation of that prior (the depth variance in the pose covariance).
    pub object_size_rel_std: f64,
    pub marker_lifetime: f64,
    /// Tracking for stable marker ids and /tf frames: least IoU of a box with a track's last box,
    /// and the seconds (header time) a track survives unseen.
    pub track_min_iou: f64,
    pub track_timeout: f64,
    /// Filter each track's pose over time (`track_smoothing`), with these settings (the gap
    /// after which a track starts afresh is `track_timeout`).
    pub smoothing: bool,
    pub filter: FilterSettings,
    pub publish_tf: bool,
    pub tf_child_prefix: String,
    pub diagnostics_period: f64,
    pub debug_image: bool,
    pub use_sim_time: bool,
    pub image_transport: ImageTransport,
    /// The iceoryx2 service frames come from ("": `inn3d/<image topic>`).
    pub iceoryx2_image_service: String,
    /// The iceoryx2 service processed frames with their results go to ("": none).
    pub iceoryx2_results_service: String,
    /// `qos_overrides.<topic>.<publisher|subscription>.<policy>` parameters (`qos`).
    pub qos: QosOverrides,
}

impl NodeConfig {
    /// Every parameter with its default.
    pub fn defaults() -> BTreeMap<String, ParamValue> {
        use ParamValue::*;
        [
            ("model_dir", String("".into())),
            ("models", StringArray(vec![])),
            ("object_sizes", DoubleArray(vec![])),
            ("autostart", Bool(true)),
            ("service_mapping", String("enhanced".into())),
            ("backend", String("auto".into())),
            ("inference_threads", Integer(2)),
            ("inference_spinning", Bool(false)),
            ("int8_estimator", String("auto".into())),
            ("use_detections", Bool(true)),
            ("use_depth", Bool(false)),
            ("class_ids", StringArray(vec![])),
            ("min_detection_score", Double(0.0)),
            ("crop_margin", Double(1.0)),
            ("max_objects", Integer(16)),
            ("sync_slop", Double(0.05)),
            ("sync_queue_size", Integer(10)),
            ("max_stamp_skew", Double(crate::sync::DEFAULT_MAX_STAMP_SKEW_S)),
            ("input_reliability", String("best_effort".into())),
            ("input_depth", Integer(5)),
            ("keypoint_score_threshold", Double(0.2)),
            ("mirror_averaging", Bool(false)),
            ("refine", Bool(false)),
            ("object_size", Double(1.1)),
            ("object_size_rel_std", Double(0.25)),
            ("marker_lifetime", Double(0.5)),
            ("track_min_iou", Double(0.3)),
            ("track_timeout", Double(1.0)),
            ("smoothing", Bool(true)),
            ("smoothing_time_constant", Double(0.4)),
            ("smoothing_shape_time_constant", Double(1.0)),
            ("flip_gate_deg", Double(30.0)),
            ("flip_hold_frames", Integer(5)),
            ("outlier_gate_sigma", Double(4.0)),
            ("publish_tf", Bool(false)),
            ("tf_child_prefix", String("inn3d_object".into())),
            ("diagnostics_period", Double(1.0)),
            ("debug_image", Bool(true)),
            ("use_sim_time", Bool(false)),
            ("image_transport", String("dds".into())),
            ("iceoryx2_image_service", String("".into())),
            ("iceoryx2_results_service", String("".into())),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    pub fn from_params(p: &BTreeMap<String, ParamValue>) -> Result<NodeConfig, ConfigError> {
        let r = Reader(p);
        let reliability = r.choice(
            "input_reliability",
            &[("best_effort", InputReliability::BestEffort), ("reliable", InputReliability::Reliable)],
        )?;
        let image_transport =
            r.choice("image_transport", &[("dds", ImageTransport::Dds), ("iceoryx2", ImageTransport::Iceoryx2)])?;
        let model_dir = r.string("model_dir")?;
        let config = NodeConfig {
            model_dir: (!model_dir.is_empty()).then(|| PathBuf::from(model_dir)),
            models: r.strings("models")?.into_iter().filter(|m| !m.is_empty()).collect(),
            object_sizes: r.doubles("object_sizes")?,
            autostart: r.bool("autostart")?,
            service_mapping: r.choice("service_mapping", &ServiceWire::CHOICES)?,
            backend: r
                .choice("backend", &[("auto", Backend::Auto), ("ort", Backend::Ort), ("tract", Backend::Tract)])?,
            inference_threads: r.positive("inference_threads")?,
            inference_spinning: r.spinning("inference_spinning")?,
            int8_estimator: r.int8_mode("int8_estimator")?,
            use_detections: r.bool("use_detections")?,
            use_depth: r.bool("use_depth")?,
            class_ids: r.strings("class_ids")?.into_iter().filter(|c| !c.is_empty()).collect(),
            min_detection_score: r.double("min_detection_score")?,
            crop_margin: r.double("crop_margin")?,
            max_objects: r.positive("max_objects")?,
            sync_slop: r.double("sync_slop")?,
            sync_queue_size: r.positive("sync_queue_size")?,
            max_stamp_skew: r.double("max_stamp_skew")?,
            input_reliability: reliability,
            input_depth: r.positive("input_depth")?,
            keypoint_score_threshold: r.double("keypoint_score_threshold")?,
            mirror_averaging: r.bool("mirror_averaging")?,
            refine: r.bool("refine")?,
            object_size: r.double("object_size")?,
            object_size_rel_std: r.double("object_size_rel_std")?,
            marker_lifetime: r.double("marker_lifetime")?,
            track_min_iou: r.double("track_min_iou")?,
            track_timeout: r.double("track_timeout")?,
            smoothing: r.bool("smoothing")?,
            filter: filter_settings(&r)?,
            publish_tf: r.bool("publish_tf")?,
            tf_child_prefix: r.string("tf_child_prefix")?,
            diagnostics_period: r.double("diagnostics_period")?,
            debug_image: r.bool("debug_image")?,
            use_sim_time: r.bool("use_sim_time")?,
            image_transport,
            iceoryx2_image_service: r.string("iceoryx2_image_service")?,
            iceoryx2_results_service: r.string("iceoryx2_results_service")?,
            qos: QosOverrides::from_params(p)?,
        };
        config.check()?;
        Ok(config)
    }

    /// What no single parameter can say: `model_dir` or `models`, a size per model, and the
    /// values that must be positive.
    fn check(&self) -> Result<(), ConfigError> {
        if self.model_dir.is_some() && !self.models.is_empty() {
            let reason = "set model_dir (one model) or models (several), not both".into();
            return Err(ConfigError::Value { name: "models".into(), reason });
        }
        if !self.object_sizes.is_empty() && self.object_sizes.len() != self.models.len() {
            let reason = format!("{} sizes for {} models", self.object_sizes.len(), self.models.len());
            return Err(ConfigError::Value { name: "object_sizes".into(), reason });
        }
        let sizes = self.object_sizes.iter().map(|&v| ("object_sizes", v));
        for (name, v) in [
            ("crop_margin", self.crop_margin),
            ("object_size", self.object_size),
            ("diagnostics_period", self.diagnostics_period),
            ("track_min_iou", self.track_min_iou),
            ("track_timeout", self.track_timeout),
            ("max_stamp_skew", self.max_stamp_skew),
            ("smoothing_time_constant", self.filter.time_constant),
            ("smoothing_shape_time_constant", self.filter.shape_time_constant),
            ("flip_gate_deg", self.filter.flip_gate),
            ("outlier_gate_sigma", self.filter.outlier_gate),
        ]
        .into_iter()
        .chain(sizes)
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::Value { name: name.into(), reason: format!("{v} must be positive") });
            }
        }
        Ok(())
    }
}

/// The track filters' settings (`smoothing_*`, `flip_*`, `outlier_gate_sigma`; a gap longer than
/// `track_timeout` restarts a track's filter).
fn filter_settings(r: &Reader<'_>) -> Result<FilterSettings, ConfigError> {
    Ok(FilterSettings {
        time_constant: r.double("smoothing_time_constant")?,
        shape_time_constant: r.double("smoothing_shape_time_constant")?,
        flip_gate: r.double("flip_gate_deg")?.to_radians(),
        outlier_gate: r.double("outlier_gate_sigma")?,
        hold_frames: u32::try_from(r.positive("flip_hold_frames")?).unwrap_or(u32::MAX),
        max_gap: r.double("track_timeout")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_bad_values_are_named() {
        let c = NodeConfig::from_params(&NodeConfig::defaults()).unwrap();
        assert!(c.use_detections && c.model_dir.is_none());
        let mut p = NodeConfig::defaults();
        p.insert("sync_queue_size".into(), ParamValue::Integer(0));
        let e = NodeConfig::from_params(&p).unwrap_err().to_string();
        assert!(e.contains("sync_queue_size"), "{e}");
        let mut p = NodeConfig::defaults();
        p.insert("use_detections".into(), ParamValue::String("yes".into()));
        let e = NodeConfig::from_params(&p).unwrap_err().to_string();
        assert!(e.contains("expected boolean, got string"), "{e}");
    }

    #[test]
    fn inference_spinning_is_a_bool_or_during_run() {
        let spinning = |v: ParamValue| {
            let mut p = NodeConfig::defaults();
            p.insert("inference_spinning".into(), v);
            NodeConfig::from_params(&p).map(|c| c.inference_spinning).map_err(|e| e.to_string())
        };
        assert_eq!(spinning(ParamValue::Bool(false)), Ok(Spinning::Off));
        assert_eq!(spinning(ParamValue::Bool(true)), Ok(Spinning::Always));
        assert_eq!(spinning(ParamValue::String("during_run".into())), Ok(Spinning::DuringRun));
        let e = spinning(ParamValue::String("sometimes".into())).unwrap_err();
        assert!(e.contains("inference_spinning") && e.contains("during_run"), "{e}");
        assert!(spinning(ParamValue::Integer(1)).is_err());
    }

    #[test]
    fn qos_overrides_are_read_and_refused_at_run_time() {
        let mut p = NodeConfig::defaults();
        let name = "qos_overrides./image.subscription.reliability";
        p.insert(name.into(), ParamValue::String("reliable".into()));
        let c = NodeConfig::from_params(&p).unwrap();
        assert!(!c.qos.is_empty());
        let e = check_update(&p, name, &ParamValue::String("best_effort".into())).unwrap_err();
        assert!(matches!(e, ConfigError::ReadOnly(_)), "{e}");
        p.insert(name.into(), ParamValue::String("often".into()));
        let e = NodeConfig::from_params(&p).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains("often"), "{e}");
    }

    #[test]
    fn runtime_updates_are_checked() {
        let p = NodeConfig::defaults();
        let c = check_update(&p, "min_detection_score", &ParamValue::Double(0.5)).unwrap();
        assert_eq!(c.min_detection_score, 0.5);
        assert!(check_update(&p, "mirror_averaging", &ParamValue::Bool(true)).unwrap().mirror_averaging);
        let e = check_update(&p, "model_dir", &ParamValue::String("other".into())).unwrap_err();
        assert!(matches!(e, ConfigError::ReadOnly(_)), "{e}");
        // A start-up parameter set to its current value is no change (ros2-client checks every
        // declared value this way when the node starts).
        check_update(&p, "model_dir", &ParamValue::String("".into())).unwrap();
        let e = check_update(&p, "crop_margin", &ParamValue::Double(-1.0)).unwrap_err().to_string();
        assert!(e.contains("crop_margin"), "{e}");
        let e = check_update(&p, "max_objects", &ParamValue::String("many".into())).unwrap_err().to_string();
        assert!(e.contains("expected integer"), "{e}");
        assert!(matches!(check_update(&p, "nope", &ParamValue::Bool(true)), Err(ConfigError::Unknown(_))));
        for name in RUNTIME_PARAMETERS {
            assert!(p.contains_key(*name), "{name} is a parameter");
        }
    }
}
