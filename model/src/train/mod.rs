//! Training: stage 1 (keypoints on renders: `keypoints`, or the head on the pretrained backbone:
//! `head`), stage 2 (the interpreter on synthetic heatmaps: `interpreter`), stage 3 (through the
//! projection layer, on renders: `finetune`, on real 2D labels: `labels`), and the presets the CLI
//! names. Every stage runs in the one loop of `learner` (resume, metrics.csv, checkpoints, plot).

pub mod checkpoint;
pub mod finetune;
pub mod head;
pub mod interpreter;
mod joined_model;
pub mod keypoints;
pub mod labels;
mod learner;
pub mod presets;
mod run_log;
pub mod synth_batch;

pub use crate::metrics::pck_of_box;
pub use finetune::{FinetuneReport, FinetuneSpec, FinetuneTrainer, finetune_and_export};
pub use head::{HeadReport, HeadSpec, HeadTrainer};
pub use interpreter::{InterpreterReport, InterpreterSpec, InterpreterTrainer};
pub use keypoints::{KeypointReport, KeypointSpec, KeypointTrainer};
pub use labels::{LabelsReport, LabelsSpec, LabelsTrainer, train_labels_and_export};
pub use learner::learning_rate;
pub use presets::{
    Overrides, Preset, finetune_spec, head_spec, interpreter_spec, keypoint_spec, labels_spec, train_head,
    train_head_and_export, train_interpreter_and_export, train_keypoints_and_export,
};

/// The parameter decoder and the projection layer (Eq. 2, 3) on one device: an interpreter's
/// output to its skeleton's projection, what stage 3's losses compare with 2D labels.
pub(crate) struct Reprojection {
    pub decoder: crate::nn::ParamDecoder,
    pub projection: crate::nn::ProjectionLayer,
}

impl Reprojection {
    pub fn new(
        codec: &crate::nn::ParamCodec,
        skeleton: &crate::skeleton::Skeleton,
        device: &burn::prelude::Device,
    ) -> Self {
        Reprojection {
            decoder: crate::nn::ParamDecoder::new(codec, device),
            projection: crate::nn::ProjectionLayer::new(skeleton, device),
        }
    }

    /// `[B, P]` normalised parameters → `[B, 2, K]` projected keypoints.
    pub fn forward(&self, predicted: burn::prelude::Tensor<2>) -> burn::prelude::Tensor<3> {
        self.projection.forward(self.decoder.forward(predicted))
    }
}

/// Writes `model` as an interpreter graph at `path` for the model directory `json` describes
/// (float16 weights when its model.json says so), what stage 3 and stage 3 on labels export.
pub(crate) fn write_interpreter(
    model: &crate::nn::Interpreter,
    json: &crate::contract::ModelJson,
    num_keypoints: usize,
    path: &std::path::Path,
) -> crate::Result<()> {
    let heatmap_size = [json.heatmap.width, json.heatmap.height];
    let mut bytes = crate::export::interpreter_onnx(model, &json.parameters.normalization, num_keypoints, heatmap_size);
    if json.weights == "float16" {
        bytes = crate::export::fp16::weights_to_fp16(&bytes)?.0;
    }
    std::fs::write(path, bytes).map_err(crate::error::io_error(path))
}

/// Stores `record` as `training[stage]` of `json` (making `training` an object if it is not).
pub(crate) fn record_training(json: &mut crate::contract::ModelJson, stage: &str, record: serde_json::Value) {
    if !json.training.is_object() {
        json.training = serde_json::json!({});
    }
    json.training[stage] = record;
}

/// The training progress bar (hidden when `show` is false), positioned at `start`.
pub(crate) fn progress_bar(show: bool, steps: u64, start: u64, prefix: String) -> indicatif::ProgressBar {
    let bar = if show { indicatif::ProgressBar::new(steps) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} steps, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    bar.set_position(start);
    bar.reset_eta();
    bar
}
