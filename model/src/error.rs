//! Typed errors at the edge of the model library.

use std::path::PathBuf;

/// An inference backend's own error (ONNX Runtime's, tract's).
pub type BackendError = Box<dyn std::error::Error + Send + Sync>;

/// An error and its sources as one line, `outer: inner: innermost` (for logs that print
/// `Display` only).
pub struct Chain<'a>(pub &'a (dyn std::error::Error + 'static));

impl std::fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)?;
        let mut source = self.0.source();
        while let Some(s) = source {
            write!(f, ": {s}")?;
            source = s.source();
        }
        Ok(())
    }
}

/// Everything that can go wrong in `inn3d-model`. Each variant names the offending object or value.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("unknown category {name:?}; known: {known}")]
    UnknownCategory { name: String, known: String },

    #[error("asset {asset}: {reason}")]
    MalformedAsset { asset: String, reason: String },

    #[error("asset {asset}: not valid JSON: {source}")]
    AssetJson {
        asset: String,
        #[source]
        source: serde_json::Error,
    },

    #[error("{name} is not finite: {value}")]
    NonFinite { name: String, value: f64 },

    #[error("{what}: expected {expected}, got {got}")]
    ShapeMismatch { what: String, expected: usize, got: usize },

    #[error("invalid configuration: {0}")]
    InvalidConfig(String),

    /// Bad data from outside (an image, a detection box): the caller skips it and carries on.
    #[error("invalid input: {0}")]
    InvalidInput(String),

    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("safetensors {path}: {reason}")]
    Tensor { path: PathBuf, reason: String },

    #[error("checkpoint {path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },

    #[error("ONNX {what}: {reason}")]
    Onnx { what: String, reason: String },

    /// A backend's failure: what was being done, and the backend's own error where it gives one
    /// that can cross threads (print the chain with [`Chain`]).
    #[error("inference backend {backend}: {reason}")]
    Inference {
        backend: String,
        reason: String,
        #[source]
        source: Option<BackendError>,
    },

    /// A furniture mesh that cannot be read, or has no usable geometry.
    #[error("mesh {path}: {reason}")]
    Mesh { path: PathBuf, reason: String },

    #[error("plot {path}: {reason}")]
    Plot { path: PathBuf, reason: String },

    /// A generated block of a results page (`report`) that cannot be made.
    #[error("results page {}: {source}", page.display())]
    Report {
        page: PathBuf,
        #[source]
        source: crate::report::ReportError,
    },
}

pub type Result<T> = std::result::Result<T, ModelError>;

/// Returns `NonFinite` naming `name` unless `value` is finite.
pub fn ensure_finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(ModelError::NonFinite { name: name.to_string(), value }) }
}

/// An I/O error on `path`.
pub fn io_error(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ModelError {
    let path = path.into();
    move |source| ModelError::Io { path, source }
}

pub(crate) fn malformed(asset: &str, reason: impl Into<String>) -> ModelError {
    ModelError::MalformedAsset { asset: asset.to_string(), reason: reason.into() }
}
