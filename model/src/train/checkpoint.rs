//! Resumable checkpoints: model and optimizer state (burnpack records) and the step, written to
//! a fresh folder and renamed into place, so a process killed at any moment leaves either the
//! previous checkpoint or the new one, never half of one.

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::optim::OptimizerRecord;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result, io_error};

/// What `state.json` holds besides the two records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState<S> {
    /// Steps completed.
    pub step: u64,
    /// Training wall time so far, seconds (over all resumed sessions).
    pub elapsed_s: f64,
    /// The run's specification; a resume with a different one is refused.
    pub spec: S,
}

/// `<run>/checkpoint`, with `checkpoint.new` and `checkpoint.old` used while replacing it.
#[derive(Debug, Clone)]
pub struct CheckpointDir {
    root: PathBuf,
}

fn checkpoint_error(path: &Path, reason: impl std::fmt::Display) -> ModelError {
    ModelError::Checkpoint { path: path.to_path_buf(), reason: reason.to_string() }
}

impl CheckpointDir {
    pub fn new(run_dir: &Path) -> CheckpointDir {
        CheckpointDir { root: run_dir.join("checkpoint") }
    }

    pub fn path(&self) -> &Path {
        &self.root
    }

    fn sibling(&self, suffix: &str) -> PathBuf {
        self.root.with_extension(suffix)
    }

    /// Writes a checkpoint and makes it the current one.
    pub fn save<M: Module, S: Serialize>(
        &self,
        model: &M,
        optimizer: &ModuleOptimizer,
        state: &CheckpointState<S>,
    ) -> Result<()> {
        let new = self.sibling("new");
        if new.exists() {
            fs::remove_dir_all(&new).map_err(io_error(&new))?;
        }
        fs::create_dir_all(&new).map_err(io_error(&new))?;
        model.clone().into_record().save(new.join("model.bpk")).map_err(|e| checkpoint_error(&new, e))?;
        optimizer.to_record().save(new.join("optimizer.bpk")).map_err(|e| checkpoint_error(&new, e))?;
        let json = serde_json::to_string_pretty(state).map_err(|e| checkpoint_error(&new, e))?;
        fs::write(new.join("state.json"), json).map_err(io_error(new.join("state.json")))?;
        let old = self.sibling("old");
        if self.root.exists() {
            if old.exists() {
                fs::remove_dir_all(&old).map_err(io_error(&old))?;
            }
            fs::rename(&self.root, &old).map_err(io_error(&self.root))?;
        }
        fs::rename(&new, &self.root).map_err(io_error(&new))?;
        if old.exists() {
            fs::remove_dir_all(&old).map_err(io_error(&old))?;
        }
        Ok(())
    }

    /// The newest complete checkpoint (`checkpoint`, or `checkpoint.old` if the process died
    /// between the two renames), if any.
    fn current(&self) -> Option<PathBuf> {
        [self.root.clone(), self.sibling("old")].into_iter().find(|p| p.join("state.json").exists())
    }

    /// Loads the newest checkpoint into `model` and `optimizer`; `None` when there is none.
    pub fn load<M: Module, S: for<'de> Deserialize<'de>>(
        &self,
        model: M,
        optimizer: ModuleOptimizer,
    ) -> Result<Option<(M, ModuleOptimizer, CheckpointState<S>)>> {
        let Some(dir) = self.current() else { return Ok(None) };
        let state_path = dir.join("state.json");
        let text = fs::read_to_string(&state_path).map_err(io_error(&state_path))?;
        let state: CheckpointState<S> = serde_json::from_str(&text).map_err(|e| checkpoint_error(&state_path, e))?;
        let record = ModuleRecord::load(dir.join("model.bpk")).map_err(|e| checkpoint_error(&dir, e))?;
        let model = model.try_load_record(record).map_err(|e| checkpoint_error(&dir, e))?;
        let optim_record = OptimizerRecord::load(dir.join("optimizer.bpk")).map_err(|e| checkpoint_error(&dir, e))?;
        Ok(Some((model, optimizer.load_record(optim_record), state)))
    }
}
