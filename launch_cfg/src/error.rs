//! Typed errors of this crate.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("parameter {name}: {reason}")]
    Parameter { name: String, reason: String },
    #[error("--ros-args: {0}")]
    Arguments(String),
}
