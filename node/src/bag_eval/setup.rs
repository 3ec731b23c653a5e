//! What `inn3d_bag eval` needs around [`super::evaluate`]: the node's pipeline as a params file
//! and a model directory make it, and the report's summary as a person reads it.

use std::path::{Path, PathBuf};

use inn3d_launch::{LaunchError, ParamValue, RosArgs};

use super::EvalReport;
use crate::config::{ConfigError, NodeConfig};
use crate::pipeline::{ModelLoadError, Pipeline};

/// Why the pipeline for an evaluation could not be made.
#[derive(Debug, thiserror::Error)]
pub enum EvalSetupError {
    #[error("the params file")]
    Arguments(#[from] LaunchError),
    #[error("the node's parameters")]
    Config(#[from] ConfigError),
    #[error("loading the model")]
    Model(#[from] ModelLoadError),
}

/// The node's configuration from `params_file` (the node's defaults without one), with
/// `model_dir` in place of its model: one model directory, or a directory of them (`models/`)
/// from which `category`'s is taken; and the pipeline it loads.
pub fn eval_pipeline(
    params_file: Option<&Path>,
    model_dir: Option<&Path>,
    category: &str,
) -> Result<(Pipeline, NodeConfig), EvalSetupError> {
    let mut ros_args = vec!["--ros-args".to_string()];
    if let Some(file) = params_file {
        ros_args.extend(["--params-file".into(), file.display().to_string()]);
    }
    let args = RosArgs::parse(ros_args)?;
    let mut params = args.resolve_parameters("/inn3d_node", NodeConfig::defaults())?;
    if let Some(dir) = model_dir {
        let dir: PathBuf = if dir.join("model.json").exists() { dir.into() } else { dir.join(category) };
        params.insert("model_dir".into(), ParamValue::String(dir.display().to_string()));
    }
    let config = NodeConfig::from_params(&params)?;
    let model_dir = crate::resolve_model_dir(config.model_dir.as_deref());
    Ok((Pipeline::new(&model_dir, config.clone())?, config))
}

impl EvalReport {
    /// What was read, the metrics as a Markdown table, the latency and every skip reason.
    pub fn summary(&self) -> String {
        let m = &self.metrics;
        let show = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
        let mut lines = vec![
            format!(
                "bag {} ({:?}, {} messages): {} images, {} frames, {} objects",
                self.bag, self.storage, self.read.messages, self.images, self.frames, self.objects
            ),
            "| objects with truth | PCK@0.1 | aligned 3D RMSE | 3D average recall | rotation ≤ 30° | azimuth ≤ 30° | median azimuth error ° |".into(),
            "|---|---|---|---|---|---|---|".into(),
            format!(
                "| {} | {} | {} | {} | {} | {} | {} |",
                m.objects_with_truth,
                show(m.pck_0_1),
                show(m.rmse_aligned),
                show(m.rmse_average_recall),
                show(m.rotation_within_30deg),
                show(m.azimuth_within_30deg),
                show(m.azimuth_median_deg)
            ),
        ];
        let l = &self.latency;
        lines.push(format!(
            "latency per frame (ms): p50 {} p90 {} p99 {} max {}",
            show(l.p50_ms),
            show(l.p90_ms),
            show(l.p99_ms),
            show(l.max_ms)
        ));
        lines.extend(self.skipped.iter().map(|(reason, n)| format!("skipped {reason}: {n}")));
        lines.extend(self.read.stopped.iter().map(|stopped| format!("stopped early: {stopped}")));
        lines.join("\n")
    }
}
