//! Training: stage 2 (the interpreter on synthetic heatmaps) with resumable checkpoints, and the
//! presets the CLI names. Stage 1 (keypoints on images) and stage 3 (end-to-end through the
//! projection layer) build on the same pieces.

pub mod checkpoint;
pub mod interpreter;
pub mod keypoints;
pub mod presets;
pub mod synth_batch;

pub use interpreter::{InterpreterReport, InterpreterSpec, InterpreterTrainer, learning_rate};
pub use keypoints::{KeypointReport, KeypointSpec, KeypointTrainer};
pub use presets::{
    Overrides, Preset, interpreter_spec, keypoint_spec, train_interpreter_and_export, train_keypoints_and_export,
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
