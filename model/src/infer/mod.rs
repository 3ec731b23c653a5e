//! Running exported graphs: one trait, two backends. `ort` (ONNX Runtime, loaded at run time
//! from the PyPI `onnxruntime` wheel, see [`ort_backend::find_onnxruntime`]) is the fast default;
//! `tract` is pure Rust, needs nothing installed, and is the fallback.
//!
//! A [`Graph`] has one float input with a symbolic batch dimension and float outputs; `run` takes
//! a batch of inputs (row-major) and fills preallocated output buffers, reused across calls.

pub mod cpu;
pub mod int8;
pub mod ort_backend;
pub mod tract_backend;

pub use ort_backend::{OrtGraph, find_onnxruntime};
pub use tract_backend::TractGraph;

use std::path::Path;

use crate::error::{ModelError, Result};

/// What a graph takes and gives, read from the ONNX file (`signature.rs`).
pub use signature::GraphSignature;
mod signature;

/// An exported graph ready to run.
pub trait Graph: Send {
    /// `ort` or `tract`.
    fn backend(&self) -> &'static str;
    /// Input and output names and sizes.
    fn signature(&self) -> &GraphSignature;
    /// Values of one sample of the input (the product of its non-batch dimensions).
    fn input_values(&self) -> usize {
        self.signature().input_dims.iter().product()
    }
    /// Output names, in the order `run` fills them.
    fn output_names(&self) -> &[String] {
        &self.signature().output_names
    }
    /// Values of one sample of each output.
    fn output_values(&self) -> &[usize] {
        &self.signature().output_values
    }
    /// Runs `batch` samples. `input.len() == batch · input_values()`; `outputs[i]` is resized to
    /// `batch · output_values()[i]` and overwritten.
    fn run(&mut self, input: &[f32], batch: usize, outputs: &mut [Vec<f32>]) -> Result<()>;
}

/// Which backend to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Ort,
    Tract,
    /// ort when ONNX Runtime can be found, else tract.
    Auto,
}

impl std::str::FromStr for Backend {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Backend> {
        match s {
            "ort" => Ok(Backend::Ort),
            "tract" => Ok(Backend::Tract),
            "auto" => Ok(Backend::Auto),
            other => Err(ModelError::InvalidConfig(format!("backend {other:?}: expected ort, tract or auto"))),
        }
    }
}

/// Loads `path` with `backend`. With `Auto`, a missing ONNX Runtime falls back to tract (the
/// returned graph says which it is).
pub fn load(path: &Path, backend: Backend, threads: impl Into<Threads>) -> Result<Box<dyn Graph>> {
    let threads = threads.into();
    match backend {
        Backend::Ort => Ok(Box::new(OrtGraph::load(path, threads)?)),
        Backend::Tract => Ok(Box::new(TractGraph::load(path)?)),
        Backend::Auto => match ort_backend::unavailable_reason() {
            None => Ok(Box::new(OrtGraph::load(path, threads)?)),
            Some(reason) => {
                tracing::warn!(%reason, "ONNX Runtime unavailable; using tract");
                Ok(Box::new(TractGraph::load(path)?))
            }
        },
    }
}

/// When ONNX Runtime's idle intra-op threads spin-wait instead of sleeping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Spinning {
    /// Never: a worker sleeps as soon as it has nothing to do, and each of a graph's parallel
    /// ops wakes it again (the wake-ups cost latency: `node/benches/graph_duty.rs`).
    #[default]
    Off,
    /// Within a run only: workers spin between a graph's ops and stop when its run returns
    /// (`session.force_spinning_stop`), so they sleep between frames.
    DuringRun,
    /// Always: workers keep spinning after a run, a busy core between frames that other
    /// processes on a robot need.
    Always,
}

impl Spinning {
    pub fn as_str(self) -> &'static str {
        match self {
            Spinning::Off => "false",
            Spinning::DuringRun => "during_run",
            Spinning::Always => "true",
        }
    }
}

impl std::str::FromStr for Spinning {
    type Err = ModelError;

    /// `false`, `during_run` or `true`, as the node's `inference_spinning` parameter says it.
    fn from_str(s: &str) -> Result<Spinning> {
        match s {
            "false" | "off" => Ok(Spinning::Off),
            "during_run" => Ok(Spinning::DuringRun),
            "true" | "always" => Ok(Spinning::Always),
            other => Err(ModelError::InvalidConfig(format!(
                "inference spinning {other:?}: expected false, during_run or true"
            ))),
        }
    }
}

/// How ONNX Runtime runs a graph (tract runs on the calling thread).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Threads {
    /// Intra-op threads; 0: ONNX Runtime's default (one per core).
    pub intra_op: usize,
    /// When idle intra-op threads spin-wait ([`Spinning`]).
    pub spinning: Spinning,
}

impl From<usize> for Threads {
    /// `intra_op` threads, without spinning.
    fn from(intra_op: usize) -> Threads {
        Threads { intra_op, spinning: Spinning::Off }
    }
}

/// Checks that `input` holds `batch ≥ 1` samples of `per_sample` values.
pub(crate) fn check_input(backend: &str, input: &[f32], batch: usize, per_sample: usize) -> Result<()> {
    if batch == 0 || input.len() != batch * per_sample {
        return Err(ModelError::Inference {
            backend: backend.into(),
            reason: format!("input has {} values, expected batch {batch} × {per_sample}", input.len()),
            source: None,
        });
    }
    Ok(())
}
