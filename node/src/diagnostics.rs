//! Counters for `/diagnostics` (diagnostic_msgs/DiagnosticArray at `diagnostics_period`) and
//! rate-limited logging of bad input: one line per kind per interval, with the count since.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use inn3d_model::infer::cpu::CpuInt8;
use inn3d_model::infer::int8::EstimatorChoice;
use inn3d_model::pose_filter::FilterStep;

use crate::reason::Reason;
use crate::stage::Stage;
use inn3d_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use inn3d_msgs::std_msgs::Header;

/// Everything the node counts.
#[derive(Debug)]
pub struct Stats {
    window_start: Instant,
    pub images_in: u64,
    pub detections_in: u64,
    /// Depth images received (`use_depth`), and objects whose pose was scaled to depth.
    pub depth_in: u64,
    pub objects_depth_fitted: u64,
    pub frames_out: u64,
    pub objects_out: u64,
    window_images: u64,
    window_frames: u64,
    /// Frames dropped by load shedding in this window.
    window_dropped: u64,
    inference_ms: Vec<f64>,
    latency_ms: Vec<f64>,
    /// Wall clock at publishing minus the frame's header.stamp (the camera's and transport's
    /// delay before the node, plus the node's own).
    stamp_lag_ms: Vec<f64>,
    /// Per stage of a frame (receive to publish), its milliseconds in this window.
    stage_ms: BTreeMap<Stage, Vec<f64>>,
    /// Dropped or skipped inputs by reason (`Reason::key`), since start.
    pub errors: BTreeMap<String, u64>,
    /// What the track filters did that a user should see (gated frames, switches), since start.
    pub filter_steps: BTreeMap<FilterStep, u64>,
    pub backend: String,
    pub model: String,
    /// Which keypoint-estimator graph runs (`int8` or `float`) and why (none for the detector).
    pub estimator_graph: Option<(&'static str, String)>,
    /// This CPU's model name and int8 flags, and how it computes int8 dot products.
    cpu: (String, String),
    pub camera_info: bool,
    last_log: BTreeMap<String, (Instant, u64)>,
}

const LOG_INTERVAL: Duration = Duration::from_secs(5);

impl Stats {
    /// Reports which keypoint-estimator graph runs and why (`estimator_graph`,
    /// `estimator_graph_reason` in `/diagnostics`).
    pub fn with_estimator(mut self, choice: EstimatorChoice) -> Stats {
        self.estimator_graph = Some((choice.graph_name(), choice.reason.to_string()));
        self
    }

    pub fn new(backend: &str, model: &str) -> Stats {
        Stats {
            window_start: Instant::now(),
            images_in: 0,
            detections_in: 0,
            depth_in: 0,
            objects_depth_fitted: 0,
            frames_out: 0,
            objects_out: 0,
            window_images: 0,
            window_frames: 0,
            window_dropped: 0,
            inference_ms: Vec::new(),
            latency_ms: Vec::new(),
            stamp_lag_ms: Vec::new(),
            stage_ms: BTreeMap::new(),
            errors: BTreeMap::new(),
            filter_steps: BTreeMap::new(),
            backend: backend.into(),
            model: model.into(),
            estimator_graph: None,
            cpu: {
                let cpu = CpuInt8::detect();
                (cpu.summary(), cpu.dot.to_string())
            },
            camera_info: false,
            last_log: BTreeMap::new(),
        }
    }

    pub fn image_in(&mut self) {
        self.images_in += 1;
        self.window_images += 1;
    }

    pub fn frame_out(&mut self, objects: usize, inference_ms: f64, latency_ms: f64) {
        if self.frames_out == 0 {
            tracing::info!(objects, inference_ms, "first frame answered");
        }
        self.frames_out += 1;
        self.window_frames += 1;
        self.objects_out += objects as u64;
        if objects > 0 {
            self.inference_ms.push(inference_ms);
        }
        self.latency_ms.push(latency_ms);
    }

    /// A published frame's stamp lag (ms): now minus its header.stamp, on the wall clock.
    pub fn stamp_lag(&mut self, ms: f64) {
        if ms.is_finite() {
            self.stamp_lag_ms.push(ms);
        }
    }

    /// One stage's milliseconds in one frame (`stage_<name>_ms_mean`/`_max` in the window).
    pub fn stage(&mut self, name: Stage, ms: f64) {
        self.stage_ms.entry(name).or_default().push(ms);
    }

    /// Counts a skipped input and logs it, at most once per reason every 5 s.
    pub fn error(&mut self, reason: Reason, detail: &dyn std::fmt::Display) {
        self.errors_of(reason, 1, detail);
    }

    /// Counts a skipped input and logs what its reason means.
    pub fn skip(&mut self, reason: Reason) {
        let detail = reason.describe();
        self.errors_of(reason, 1, &detail);
    }

    /// Counts `n` skipped inputs of one reason, logged as for [`Self::error`].
    pub fn errors_of(&mut self, reason: Reason, n: u64, detail: &dyn std::fmt::Display) {
        let kind = reason.key();
        *self.errors.entry(kind.clone()).or_default() += n;
        let now = Instant::now();
        let entry = self.last_log.entry(kind).or_insert((now - LOG_INTERVAL * 2, 0));
        entry.1 += n;
        if now.duration_since(entry.0) >= LOG_INTERVAL {
            tracing::warn!(kind = %reason, count_since_last_log = entry.1, "skipped input: {detail}");
            *entry = (now, 0);
        }
    }

    /// A ready frame dropped for a newer one (load shedding): counted as `dropped_overload`, and
    /// in the window's `dropped_overload_rate_hz`.
    pub fn overload_drop(&mut self) {
        self.count(Reason::DroppedOverload, 1);
        self.window_dropped += 1;
    }

    /// Counts what a track filter did with an object (`track_smoothing`): only the gates'
    /// work, the steps that are not a plain start or follow.
    pub fn filter_step(&mut self, step: FilterStep) {
        if !matches!(step, FilterStep::Started | FilterStep::Followed) {
            *self.filter_steps.entry(step).or_default() += 1;
        }
    }

    /// Adds to a counter without logging.
    pub fn count(&mut self, reason: Reason, n: u64) {
        *self.errors.entry(reason.key()).or_default() += n;
    }

    /// The status for the window since the last call (then starts a new window).
    pub fn to_msg(&mut self, header: Header, node_name: &str) -> DiagnosticArray {
        let secs = self.window_start.elapsed().as_secs_f64().max(1e-9);
        let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        let errors: u64 = self.errors.values().sum();
        let (level, message) = if self.images_in == 0 {
            (DiagnosticStatus::WARN, "no images received yet".to_string())
        } else if !self.camera_info {
            (DiagnosticStatus::WARN, "no camera_info: poses in crop units, scale unknown".to_string())
        } else if errors > 0 {
            (DiagnosticStatus::OK, format!("running; {errors} inputs skipped since start"))
        } else {
            (DiagnosticStatus::OK, "running".to_string())
        };
        let mut values = vec![
            kv("input_rate_hz", format!("{:.2}", self.window_images as f64 / secs)),
            kv("output_rate_hz", format!("{:.2}", self.window_frames as f64 / secs)),
            kv("dropped_overload_rate_hz", format!("{:.2}", self.window_dropped as f64 / secs)),
            kv("inference_ms_mean", format!("{:.2}", mean(&self.inference_ms))),
            kv("inference_ms_max", format!("{:.2}", max(&self.inference_ms))),
            kv("latency_ms_mean", format!("{:.2}", mean(&self.latency_ms))),
            kv("latency_ms_max", format!("{:.2}", max(&self.latency_ms))),
            kv("stamp_lag_ms_mean", format!("{:.2}", mean(&self.stamp_lag_ms))),
            kv("stamp_lag_ms_max", format!("{:.2}", max(&self.stamp_lag_ms))),
            kv("images_in", self.images_in.to_string()),
            kv("detections_in", self.detections_in.to_string()),
            kv("depth_in", self.depth_in.to_string()),
            kv("objects_depth_fitted", self.objects_depth_fitted.to_string()),
            kv("frames_out", self.frames_out.to_string()),
            kv("objects_out", self.objects_out.to_string()),
            kv("backend", self.backend.clone()),
            kv("model", self.model.clone()),
            kv("camera_info", self.camera_info.to_string()),
        ];
        values.push(kv("cpu", self.cpu.0.clone()));
        values.push(kv("cpu_int8_dot_products", self.cpu.1.clone()));
        if let Some((graph, reason)) = &self.estimator_graph {
            values.push(kv("estimator_graph", graph.to_string()));
            values.push(kv("estimator_graph_reason", reason.clone()));
        }
        for (stage, ms) in &self.stage_ms {
            values.push(kv(&format!("stage_{}_ms_mean", stage.as_str()), format!("{:.2}", mean(ms))));
            values.push(kv(&format!("stage_{}_ms_max", stage.as_str()), format!("{:.2}", max(ms))));
        }
        values.extend(self.errors.iter().map(|(k, v)| kv(&format!("skipped_{k}"), v.to_string())));
        values.extend(self.filter_steps.iter().map(|(k, v)| kv(&format!("filter_{}", k.as_str()), v.to_string())));
        self.window_start = Instant::now();
        self.window_images = 0;
        self.window_frames = 0;
        self.window_dropped = 0;
        self.inference_ms.clear();
        self.latency_ms.clear();
        self.stamp_lag_ms.clear();
        self.stage_ms.values_mut().for_each(Vec::clear);
        DiagnosticArray {
            header,
            status: vec![DiagnosticStatus {
                level,
                name: format!("{node_name}: 3D interpreter"),
                message,
                hardware_id: "inn3d".into(),
                values,
            }],
        }
    }
}

fn kv(key: &str, value: String) -> KeyValue {
    KeyValue { key: key.into(), value }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overload_drops_are_counted_and_rated_per_window() {
        let mut stats = Stats::new("ort", "chair");
        stats.overload_drop();
        stats.overload_drop();
        let value = |msg: &DiagnosticArray, key: &str| {
            msg.status[0].values.iter().find(|v| v.key == key).map(|v| v.value.clone()).unwrap_or_default()
        };
        let first = stats.to_msg(Header::default(), "/inn3d_node");
        assert_eq!(value(&first, "skipped_dropped_overload"), "2");
        assert_ne!(value(&first, "dropped_overload_rate_hz"), "0.00");
        let second = stats.to_msg(Header::default(), "/inn3d_node");
        assert_eq!(value(&second, "skipped_dropped_overload"), "2", "the counter is since start");
        assert_eq!(value(&second, "dropped_overload_rate_hz"), "0.00", "the rate is per window");
    }
}
