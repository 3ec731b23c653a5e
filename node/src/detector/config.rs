//! `inn3d_detector`'s parameters (documented in `launch_cfg/params/detector.yaml`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use inn3d_launch::ParamValue;
use inn3d_model::infer::Spinning;

use crate::config::{ConfigError, ImageTransport, Reader, updated};
use crate::ros::ServiceWire;

/// Read per frame; the others choose the graph and its threads at start-up.
pub const RUNTIME_PARAMETERS: &[&str] =
    &["classes", "score_threshold", "iou_threshold", "max_detections", "diagnostics_period"];

#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// None: the bundled `models/detector`.
    pub detector_dir: Option<PathBuf>,
    /// Configure and activate at start (a managed node, as `inn3d_node`).
    pub autostart: bool,
    /// The lifecycle services' wire layout (`inn3d_node`'s `service_mapping`).
    pub service_mapping: ServiceWire,
    /// COCO class names to publish (empty: all 80).
    pub classes: Vec<String>,
    pub score_threshold: f64,
    pub iou_threshold: f64,
    pub max_detections: usize,
    pub backend: String,
    pub inference_threads: usize,
    pub inference_spinning: Spinning,
    pub input_depth: usize,
    pub diagnostics_period: f64,
    /// Where frames come from: the `image` topic, or an iceoryx2 service on this host.
    pub image_transport: ImageTransport,
    /// The iceoryx2 service of the frames ("": `inn3d/<image topic>`, as the node's).
    pub iceoryx2_image_service: String,
}

impl DetectorConfig {
    pub fn defaults() -> BTreeMap<String, ParamValue> {
        use ParamValue::*;
        let furniture = inn3d_model::detect::LIFTED_CLASSES.map(std::string::String::from).to_vec();
        [
            ("detector_dir", String("".into())),
            ("autostart", Bool(true)),
            ("service_mapping", String("enhanced".into())),
            ("classes", StringArray(furniture)),
            ("score_threshold", Double(0.4)),
            ("iou_threshold", Double(0.6)),
            ("max_detections", Integer(32)),
            ("backend", String("auto".into())),
            ("inference_threads", Integer(2)),
            ("inference_spinning", Bool(false)),
            ("input_depth", Integer(2)),
            ("diagnostics_period", Double(1.0)),
            ("image_transport", String("dds".into())),
            ("iceoryx2_image_service", String("".into())),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    pub fn from_params(p: &BTreeMap<String, ParamValue>) -> Result<DetectorConfig, ConfigError> {
        let r = Reader(p);
        let dir = r.string("detector_dir")?;
        let config = DetectorConfig {
            detector_dir: (!dir.is_empty()).then(|| PathBuf::from(dir)),
            autostart: r.bool("autostart")?,
            service_mapping: r.choice("service_mapping", &ServiceWire::CHOICES)?,
            classes: r.strings("classes")?.into_iter().filter(|c| !c.is_empty()).collect(),
            score_threshold: r.double("score_threshold")?,
            iou_threshold: r.double("iou_threshold")?,
            max_detections: r.positive("max_detections")?,
            backend: r.string("backend")?,
            inference_threads: r.positive("inference_threads")?,
            inference_spinning: r.spinning("inference_spinning")?,
            input_depth: r.positive("input_depth")?,
            diagnostics_period: r.double("diagnostics_period")?,
            image_transport: r
                .choice("image_transport", &[("dds", ImageTransport::Dds), ("iceoryx2", ImageTransport::Iceoryx2)])?,
            iceoryx2_image_service: r.string("iceoryx2_image_service")?,
        };
        for (name, v) in [("score_threshold", config.score_threshold), ("iou_threshold", config.iou_threshold)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(ConfigError::Value { name: name.into(), reason: format!("{v} must lie in 0..=1") });
            }
        }
        if !(config.diagnostics_period.is_finite() && config.diagnostics_period > 0.0) {
            let reason = format!("{} must be positive", config.diagnostics_period);
            return Err(ConfigError::Value { name: "diagnostics_period".into(), reason });
        }
        Ok(config)
    }
}

/// The configuration after `ros2 param set name value`.
pub fn check_update(
    params: &BTreeMap<String, ParamValue>,
    name: &str,
    value: &ParamValue,
) -> Result<DetectorConfig, ConfigError> {
    updated(params, name, value, RUNTIME_PARAMETERS, DetectorConfig::from_params)
}

/// The detector directory to use: `detector_dir` when given, else the bundled one.
pub fn resolve_detector_dir(dir: Option<&std::path::Path>) -> PathBuf {
    crate::resolve_bundled(dir, "models/detector", inn3d_model::detect::DETECTOR_JSON)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_updates_are_checked() {
        let p = DetectorConfig::defaults();
        let c = DetectorConfig::from_params(&p).unwrap();
        assert!(c.classes.contains(&"dining table".to_string()) && c.detector_dir.is_none());
        assert_eq!(check_update(&p, "score_threshold", &ParamValue::Double(0.5)).unwrap().score_threshold, 0.5);
        let e = check_update(&p, "score_threshold", &ParamValue::Double(1.5)).unwrap_err().to_string();
        assert!(e.contains("score_threshold"), "{e}");
        let e = check_update(&p, "backend", &ParamValue::String("tract".into())).unwrap_err();
        assert!(matches!(e, ConfigError::ReadOnly(_)), "{e}");
        for name in RUNTIME_PARAMETERS {
            assert!(p.contains_key(*name), "{name} is a parameter");
        }
    }
}
