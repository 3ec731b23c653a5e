//! Training: stage 2 (the interpreter on synthetic heatmaps) with resumable checkpoints, and the
//! presets the CLI names. Stage 1 (keypoints on images) and stage 3 (end-to-end through the
//! projection layer) build on the same pieces.

pub mod checkpoint;
pub mod interpreter;
pub mod presets;
pub mod synth_batch;

pub use interpreter::{InterpreterReport, InterpreterSpec, InterpreterTrainer, learning_rate};
pub use presets::{Overrides, Preset, interpreter_spec, train_interpreter_and_export};
