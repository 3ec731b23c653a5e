//! One training loop for every stage, in the shape of burn's `Learner`: a [`Stage`] says what
//! differs (the loss of a step's batch, its validation, its names), and [`fit`] owns the rest:
//! resuming from the checkpoint, the cosine learning rate, the guard against a non-finite loss,
//! `metrics.csv` and the loss plot (`run_log`), a checkpoint and a validation every N steps, the
//! progress bar, and the best validation step for a stage that keeps it.
//!
//! Written here rather than taken from `burn-train`: its `Learner` pulls batches from a
//! `DataLoader` and saves through its own checkpointer, while these stages draw each step's batch
//! as a function of (seed, step), so that a run killed with SIGKILL resumes to the same weights
//! from the atomic checkpoint folder of `checkpoint.rs` (`tests/train.rs`), and one stage keeps
//! the best validation step instead of the last.

use std::fs;
use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::checkpoint::{CheckpointDir, CheckpointState};
pub(crate) use super::run_log::LossPlot;
use super::run_log::{MetricsCsv, csv_header, csv_line, validation_loss_column, write_loss_plot};
use crate::error::{ModelError, Result, io_error};
use crate::nn::tensor_values;

/// Cosine decay from the peak learning rate to 1 % of it over the run.
pub fn learning_rate(peak: f64, step: u64, steps: u64) -> f64 {
    let t = step as f64 / steps.max(1) as f64;
    let floor = 0.01 * peak;
    floor + (peak - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
}

/// How long a run is, how often it validates and saves, and its peak learning rate.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Schedule {
    pub steps: u64,
    pub checkpoint_every: u64,
    pub learning_rate: f64,
}

/// What a run's spec tells the loop: its schedule, and itself with another step count (a
/// checkpoint resumes only a run whose spec differs in nothing else).
pub(crate) trait RunSpec: Clone + PartialEq + Serialize + DeserializeOwned {
    fn schedule(&self) -> Schedule;
    fn with_steps(&self, steps: u64) -> Self;
}

/// `RunSpec` of a spec with `steps`, `checkpoint_every` and `learning_rate` fields.
macro_rules! run_spec {
    ($spec:ty) => {
        impl $crate::train::learner::RunSpec for $spec {
            fn schedule(&self) -> $crate::train::learner::Schedule {
                $crate::train::learner::Schedule {
                    steps: self.steps,
                    checkpoint_every: self.checkpoint_every,
                    learning_rate: self.learning_rate,
                }
            }

            fn with_steps(&self, steps: u64) -> Self {
                Self { steps, ..self.clone() }
            }
        }
    };
}
pub(crate) use run_spec;

/// One step's loss: the tensor descended, the parts logged beside it (`Stage::PARTS`), and the
/// samples in the batch (for the rate).
pub(crate) struct StepLoss {
    pub loss: Tensor<1>,
    pub parts: Vec<f64>,
    pub samples: usize,
}

/// What a stage's validation measures, in the order of its `metrics.csv` columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Metric {
    /// The training loss on the held-out set.
    Loss,
    /// PCK@0.1 on the held-out set.
    Pck,
}

impl Metric {
    pub(crate) fn column(self) -> &'static str {
        match self {
            Metric::Loss => "validation_loss",
            Metric::Pck => "validation_pck",
        }
    }
}

/// A validation's values (NaN for what the stage does not measure, and before the first).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Validation {
    pub loss: f64,
    pub pck: f64,
}

impl Validation {
    pub const NONE: Validation = Validation { loss: f64::NAN, pck: f64::NAN };

    pub(crate) fn cell(&self, metric: Metric) -> String {
        match metric {
            Metric::Loss => format!("{:.6}", self.loss),
            Metric::Pck => format!("{:.4}", self.pck),
        }
    }
}

/// Which model a run hands back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Keep {
    /// The model after the last step.
    Last,
    /// The model of the validation with the best PCK, the starting one included.
    BestPck,
}

/// What one training stage does differently from the others.
pub(crate) trait Stage {
    type Model: Module;
    type Spec: RunSpec;
    /// Names of the loss's parts (`metrics.csv` columns after `loss`).
    const PARTS: &'static [&'static str] = &[];
    const VALIDATES: &'static [Metric];
    const KEEP: Keep = Keep::Last;
    /// Whether the starting model is validated before the first step (the report's initial PCK).
    const VALIDATES_INITIAL: bool = false;
    /// What an error calls the stage's loss ("stage-1" → "stage-1 loss at step 12").
    const LOSS_NAME: &'static str;

    fn spec(&self) -> &Self::Spec;
    fn step_loss(&self, model: &Self::Model, step: u64, device: &Device) -> Result<StepLoss>;
    /// The held-out measures, without autodiff.
    fn validate(&self, model: &Self::Model, device: &Device) -> Result<Validation>;
    /// The progress bar's prefix.
    fn label(&self) -> String;
    /// `None`: the run draws no loss plot.
    fn loss_plot(&self) -> Option<LossPlot> {
        None
    }
}

/// What a finished run hands back to its stage's report.
pub(crate) struct Fitted<M> {
    /// On the inference device: the last model, or the best (`Keep::BestPck`).
    pub model: M,
    pub resumed_from: Option<u64>,
    /// Training seconds over every session of the run.
    pub wall_time_s: f64,
    pub final_train_loss: f64,
    /// The last validation (after the last step).
    pub last: Validation,
    /// The starting model's validation (`Stage::VALIDATES_INITIAL`; otherwise NaN).
    pub initial: Validation,
    /// The best PCK and its step (`Keep::BestPck`; otherwise the last).
    pub best_pck: f64,
    pub best_step: u64,
}

/// The model with the best validation PCK so far (what a `Keep::BestPck` run hands back).
struct Best<M> {
    model: M,
    pck: f64,
    step: u64,
}

impl<M: Clone> Best<M> {
    fn offer(&mut self, model: &M, pck: f64, step: u64) {
        if pck > self.pck {
            *self = Best { model: model.clone(), pck, step };
        }
    }
}

/// Trains `initial` (or the run's checkpoint in `out_dir`, when one exists) to the stage's step
/// count, writing `metrics.csv`, checkpoints and (when the stage draws one) `loss.png`.
pub(crate) fn fit<S: Stage>(
    stage: &S,
    initial: S::Model,
    out_dir: &Path,
    show_progress: bool,
    device: &Device,
) -> Result<Fitted<S::Model>> {
    let (schedule, checkpoints) = (stage.spec().schedule(), CheckpointDir::new(out_dir));
    let (Resume { mut model, mut optimizer, start, elapsed_before, resumed_from }, initial_validation, mut best) =
        begin(stage, initial, &checkpoints, device)?;
    let mut csv = MetricsCsv::resume(out_dir, &csv_header(S::PARTS, S::VALIDATES), start)?;
    let progress = super::progress_bar(show_progress, schedule.steps, start, stage.label());
    let (session, mut last_loss, mut validation) = (Instant::now(), f64::NAN, initial_validation);
    for step in start..schedule.steps {
        let (started, lr) = (Instant::now(), learning_rate(schedule.learning_rate, step, schedule.steps));
        let Stepped { total, parts, samples };
        (model, Stepped { total, parts, samples }) = descend(stage, model, &mut optimizer, (step, lr), device)?;
        last_loss = total;
        let done = step + 1;
        let at_checkpoint = done % schedule.checkpoint_every == 0 || done == schedule.steps;
        if at_checkpoint {
            validation = stage.validate(&model, device)?;
            if let Some(best) = &mut best {
                best.offer(&model, validation.pck, done);
            }
        }
        let [elapsed, rate] =
            [elapsed_before + session.elapsed().as_secs_f64(), samples as f64 / started.elapsed().as_secs_f64()];
        let line =
            csv_line(done, total, &parts, [lr, rate, elapsed], (S::VALIDATES, at_checkpoint.then_some(&validation)));
        csv.push(line, at_checkpoint)?;
        if at_checkpoint {
            let state = CheckpointState { step: done, elapsed_s: elapsed, spec: stage.spec().clone() };
            checkpoints.save(&model, &optimizer, &state)?;
        }
        progress.set_message(progress_message::<S, _>(total, &validation, lr, best.as_ref()));
        progress.inc(1);
    }
    progress.finish();
    let lines = csv.finish()?;
    if start >= schedule.steps {
        // Nothing left to train (resumed at the last step): measure the checkpoint.
        validation = stage.validate(&model, device)?;
        last_loss = lines.last().and_then(|l| l.split(',').nth(1)?.parse().ok()).unwrap_or(f64::NAN);
    }
    if let Some(plot) = stage.loss_plot() {
        write_loss_plot(&out_dir.join("loss.png"), &plot, &lines, validation_loss_column(S::PARTS, S::VALIDATES))?;
    }
    let kept = best.unwrap_or(Best { model, pck: validation.pck, step: schedule.steps });
    Ok(Fitted {
        best_pck: kept.pck,
        best_step: kept.step,
        model: kept.model.valid(),
        resumed_from,
        wall_time_s: elapsed_before + session.elapsed().as_secs_f64(),
        final_train_loss: last_loss,
        last: validation,
        initial: initial_validation,
    })
}

/// Where a run begins: the checkpoint resumed (or `initial` with a fresh optimizer), the starting
/// model's validation (`Stage::VALIDATES_INITIAL`), and for `Keep::BestPck` the best model so far
/// (the starting one, or a resumed checkpoint that validates better).
type Begun<M> = (Resume<M>, Validation, Option<Best<M>>);

fn begin<S: Stage>(
    stage: &S,
    initial: S::Model,
    checkpoints: &CheckpointDir,
    device: &Device,
) -> Result<Begun<S::Model>> {
    let initial_validation = if S::VALIDATES_INITIAL { stage.validate(&initial, device)? } else { Validation::NONE };
    if S::KEEP == Keep::Last {
        return Ok((resume(checkpoints, initial, stage.spec())?, initial_validation, None));
    }
    let resumed = resume(checkpoints, initial.clone(), stage.spec())?;
    let mut best = Best { model: initial, pck: initial_validation.pck, step: 0 };
    if resumed.start > 0 {
        best.offer(&resumed.model, stage.validate(&resumed.model, device)?.pck, resumed.start);
    }
    Ok((resumed, initial_validation, Some(best)))
}

/// One optimisation step (`(step, learning rate)`): the stage's loss, refused when not finite,
/// descended: the model after it, and what the step's loss was.
fn descend<S: Stage>(
    stage: &S,
    model: S::Model,
    optimizer: &mut burn::optim::ModuleOptimizer,
    (step, lr): (u64, f64),
    device: &Device,
) -> Result<(S::Model, Stepped)> {
    let StepLoss { loss, parts, samples } = stage.step_loss(&model, step, device)?;
    let total = tensor_values(loss.clone())[0] as f64;
    if !total.is_finite() {
        return Err(ModelError::NonFinite { name: format!("{} loss at step {step}", S::LOSS_NAME), value: total });
    }
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    Ok((optimizer.step(lr, model, grads), Stepped { total, parts, samples }))
}

/// A step's loss as logged: its value, its parts, the samples in its batch.
struct Stepped {
    total: f64,
    parts: Vec<f64>,
    samples: usize,
}

/// Writes a run's report as `out_dir/training.json`.
pub(crate) fn write_training_json(out_dir: &Path, report: &impl Serialize) -> Result<()> {
    let path = out_dir.join("training.json");
    fs::write(&path, serde_json::to_string_pretty(report).expect("report serialises")).map_err(io_error(&path))
}

fn progress_message<S: Stage, M>(loss: f64, v: &Validation, lr: f64, best: Option<&Best<M>>) -> String {
    let mut message = format!("loss {loss:.5}");
    for metric in S::VALIDATES {
        message += &match metric {
            Metric::Loss => format!(" val {:.5}", v.loss),
            Metric::Pck => format!(" PCK {:.1}%", 100.0 * v.pck),
        };
    }
    message += &format!(" lr {lr:.1e}");
    if let Some(best) = best {
        message += &format!(" (best {:.1}% at {})", 100.0 * best.pck, best.step);
    }
    message
}

/// Where a run starts: step, training seconds so far, and the step it resumed from.
struct Resume<M> {
    model: M,
    optimizer: burn::optim::ModuleOptimizer,
    start: u64,
    elapsed_before: f64,
    resumed_from: Option<u64>,
}

/// Loads `checkpoints` into (`model`, a fresh Adam) when it exists; refuses a checkpoint whose
/// spec differs from `spec` in anything but the step count.
fn resume<M: Module, S: RunSpec>(checkpoints: &CheckpointDir, model: M, spec: &S) -> Result<Resume<M>> {
    let optimizer: burn::optim::ModuleOptimizer = burn::optim::AdamConfig::new().init();
    let Some((model, optimizer, state)) = checkpoints.load::<_, S>(model.clone(), optimizer.clone())? else {
        return Ok(Resume { model, optimizer, start: 0, elapsed_before: 0.0, resumed_from: None });
    };
    if &state.spec.with_steps(spec.schedule().steps) != spec {
        return Err(ModelError::Checkpoint {
            path: checkpoints.path().to_path_buf(),
            reason: "was written by a run with another configuration; use another --out or delete it".into(),
        });
    }
    tracing::info!(step = state.step, checkpoint = %checkpoints.path().display(), "resuming");
    Ok(Resume { model, optimizer, start: state.step, elapsed_before: state.elapsed_s, resumed_from: Some(state.step) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learning_rate_decays_from_its_peak_to_one_percent() {
        assert_eq!(learning_rate(1e-3, 0, 100), 1e-3);
        assert!((learning_rate(1e-3, 100, 100) - 1e-5).abs() < 1e-12);
        assert!(learning_rate(1e-3, 30, 100) > learning_rate(1e-3, 60, 100));
    }
}
