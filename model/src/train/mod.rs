//! Training: stage 2 (the interpreter on synthetic heatmaps) with resumable checkpoints, and the
//! presets the CLI names. Stage 1 (keypoints on images) and stage 3 (end-to-end through the
//! projection layer) build on the same pieces.

pub mod checkpoint;
pub mod finetune;
pub mod head;
pub mod interpreter;
mod joined_model;
pub mod keypoints;
pub mod labels;
pub mod presets;
pub mod synth_batch;

pub use crate::metrics::pck_of_box;
pub use finetune::{FinetuneReport, FinetuneSpec, FinetuneTrainer, finetune_and_export};
pub use head::{HeadReport, HeadSpec, HeadTrainer};
pub use interpreter::{InterpreterReport, InterpreterSpec, InterpreterTrainer, learning_rate};
pub use keypoints::{KeypointReport, KeypointSpec, KeypointTrainer};
pub use labels::{LabelsReport, LabelsSpec, LabelsTrainer, train_labels_and_export};
pub use presets::{
    Overrides, Preset, finetune_spec, head_spec, interpreter_spec, keypoint_spec, labels_spec, train_head,
    train_head_and_export, train_interpreter_and_export, train_keypoints_and_export,
};

/// The data lines of an existing `metrics.csv` whose step (first column) is at most `up_to`
/// (a resumed run drops what it wrote after its checkpoint).
pub(crate) fn csv_lines_up_to(path: &std::path::Path, up_to: u64) -> crate::Result<Vec<String>> {
    if up_to == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(crate::error::io_error(path))?;
    Ok(text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= up_to))
        .map(str::to_string)
        .collect())
}

/// `metrics.csv` of a run (re)started at `start`: `header`, then the lines a resumed run keeps
/// (up to its checkpoint), open for the next rows.
pub(crate) fn resumed_csv(
    path: &std::path::Path,
    header: &str,
    start: u64,
) -> crate::Result<std::io::BufWriter<std::fs::File>> {
    use std::io::Write;
    let kept = csv_lines_up_to(path, start)?;
    let io = crate::error::io_error;
    let mut csv = std::io::BufWriter::new(std::fs::File::create(path).map_err(io(path))?);
    for line in std::iter::once(header.to_string()).chain(kept) {
        writeln!(csv, "{line}").map_err(io(path))?;
    }
    Ok(csv)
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

/// Where a run starts: step, training seconds so far, and the step it resumed from.
pub(crate) struct Resume<M> {
    pub model: M,
    pub optimizer: burn::optim::ModuleOptimizer,
    pub start: u64,
    pub elapsed_before: f64,
    pub resumed_from: Option<u64>,
}

/// Loads `checkpoints` into (`model`, a fresh Adam) when it exists; refuses a checkpoint whose
/// spec differs from `spec` in anything but the step count (`same_run`).
pub(crate) fn resume<M, S>(
    checkpoints: &checkpoint::CheckpointDir,
    model: M,
    spec: &S,
    same_run: impl Fn(&S, &S) -> bool,
) -> crate::Result<Resume<M>>
where
    M: burn::module::Module + Clone,
    S: for<'de> serde::Deserialize<'de>,
{
    let optimizer: burn::optim::ModuleOptimizer = burn::optim::AdamConfig::new().init();
    let Some((model, optimizer, state)) = checkpoints.load::<_, S>(model.clone(), optimizer.clone())? else {
        return Ok(Resume { model, optimizer, start: 0, elapsed_before: 0.0, resumed_from: None });
    };
    if !same_run(&state.spec, spec) {
        return Err(crate::ModelError::Checkpoint {
            path: checkpoints.path().to_path_buf(),
            reason: "was written by a run with another configuration; use another --out or delete it".into(),
        });
    }
    tracing::info!(step = state.step, checkpoint = %checkpoints.path().display(), "resuming");
    Ok(Resume { model, optimizer, start: state.step, elapsed_before: state.elapsed_s, resumed_from: Some(state.step) })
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
