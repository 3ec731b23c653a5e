//! Training stage 2 (paper, "Training Strategy"): the 3D interpreter on synthetic heatmaps
//! streamed from `synth`, loss on the normalised parameters plus the 3D keypoint loss,
//! checkpoints every N steps, resumable after a kill, a metrics CSV and a loss-curve PNG.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::Reprojection;
use super::learner::{self, LossPlot, Metric, RunSpec, Schedule, Stage, StepLoss, Validation};
use super::synth_batch::{BatchPlan, SynthBatch, synth_batch};
use crate::error::{ModelError, Result};
use crate::heatmap::HeatmapGeometry;
use crate::nn::projection::{keypoint_3d_loss, parameter_loss};
use crate::nn::{Interpreter, NetworkConfig, ParamCodec, tensor_from, tensor_values};
use crate::skeleton::Skeleton;
use crate::synth::{Generator, SynthConfig};

/// Everything that determines a stage-2 run (a resume must present the same, except `steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InterpreterSpec {
    pub network: NetworkConfig,
    pub synth: SynthConfig,
    /// Total optimisation steps.
    pub steps: u64,
    /// Distinct training objects (`None`: a fresh object for every sample).
    pub train_set: Option<u64>,
    pub seed: u64,
    pub checkpoint_every: u64,
    /// Held-out samples (seed `seed + 1`) for the validation loss at every checkpoint.
    pub validation_samples: usize,
}

impl RunSpec for InterpreterSpec {
    fn schedule(&self) -> Schedule {
        Schedule {
            steps: self.steps,
            checkpoint_every: self.checkpoint_every,
            learning_rate: self.network.training.learning_rate,
        }
    }

    fn with_steps(&self, steps: u64) -> Self {
        InterpreterSpec { steps, ..self.clone() }
    }
}

/// What a finished run reports (also written to `training.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InterpreterReport {
    pub spec: InterpreterSpec,
    pub steps_done: u64,
    pub resumed_from: Option<u64>,
    pub wall_time_s: f64,
    pub final_train_loss: f64,
    pub final_validation_loss: f64,
    pub parameters: usize,
}

/// The stage-2 trainer for one skeleton.
pub struct InterpreterTrainer {
    pub spec: InterpreterSpec,
    pub skeleton: Skeleton,
    pub out_dir: PathBuf,
    pub show_progress: bool,
    codec: ParamCodec,
    generator: Generator,
}

impl InterpreterTrainer {
    pub fn new(spec: InterpreterSpec, skeleton: Skeleton, out_dir: &Path) -> Result<InterpreterTrainer> {
        if spec.steps == 0 || spec.checkpoint_every == 0 {
            return Err(ModelError::InvalidConfig("steps and checkpoint_every must be positive".into()));
        }
        let synth = SynthConfig { salt_pepper: 0.0, ..spec.synth.clone() };
        let generator = Generator::new(skeleton.clone(), synth, spec.seed)?;
        let codec = ParamCodec::new(&skeleton);
        Ok(InterpreterTrainer { spec, skeleton, out_dir: out_dir.to_path_buf(), show_progress: true, codec, generator })
    }

    pub fn codec(&self) -> &ParamCodec {
        &self.codec
    }

    pub fn generator(&self) -> &Generator {
        &self.generator
    }

    /// A fresh interpreter for this skeleton on `device` (seeded by the run's seed).
    pub fn new_model(&self, device: &Device) -> Interpreter {
        device.seed(self.spec.seed);
        let g = self.generator.geometry();
        let k = self.skeleton.num_keypoints();
        Interpreter::new(&self.spec.network.interpreter, k, g.width * g.height, self.codec.len(), device)
    }

    fn plan(&self, step: u64, noise_seed: u64) -> BatchPlan {
        BatchPlan {
            step,
            batch_size: self.spec.network.training.batch_size,
            train_set: self.spec.train_set,
            salt_pepper_max: self.spec.network.training.salt_pepper_max,
            noise_seed,
        }
    }

    /// Trains to `spec.steps`, resuming from `out_dir/checkpoint` when it exists; returns the
    /// trained model (on the inference device) and the report.
    pub fn run(&self, device: &Device) -> Result<(Interpreter, InterpreterReport)> {
        let initial = self.new_model(device);
        let stage = Stage2 { trainer: self, validation: self.validation_batch()?, loss: self.loss(device) };
        let fitted = learner::fit(&stage, initial, &self.out_dir, self.show_progress, device)?;
        let model = fitted.model;
        let weights = self.out_dir.join("interpreter.bpk");
        model
            .clone()
            .into_record()
            .save(&weights)
            .map_err(|e| ModelError::Checkpoint { path: weights.clone(), reason: e.to_string() })?;
        let report = InterpreterReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from: fitted.resumed_from,
            wall_time_s: fitted.wall_time_s,
            final_train_loss: fitted.final_train_loss,
            final_validation_loss: fitted.last.loss,
            parameters: model.num_params(),
        };
        learner::write_training_json(&self.out_dir, &report)?;
        Ok((model, report))
    }

    fn validation_batch(&self) -> Result<SynthBatch> {
        let generator = Generator::new(self.skeleton.clone(), self.generator.config.clone(), self.spec.seed + 1)?;
        let plan = BatchPlan {
            step: 0,
            batch_size: self.spec.validation_samples.max(1),
            train_set: None,
            salt_pepper_max: self.spec.network.training.salt_pepper_max,
            noise_seed: self.spec.seed + 1,
        };
        synth_batch(&generator, &self.codec, &plan)
    }

    /// Parameter + 3D loss on the held-out batch, without autodiff.
    fn validation_loss(&self, model: &Interpreter, batch: &SynthBatch, device: &Device) -> f64 {
        let inference = device.clone().inner();
        let (total, _, _) = self.loss(&inference).of(&model.valid(), batch, &inference);
        scalar(total)
    }

    /// Stage 2's loss on `device`.
    fn loss(&self, device: &Device) -> Stage2Loss {
        Stage2Loss::new(
            &self.codec,
            &self.skeleton,
            self.generator.geometry(),
            self.spec.network.training.keypoint_3d_weight,
            device,
        )
    }
}

/// Stage 2's loss (paper, "Training Strategy"): the weighted loss on the normalised parameters
/// plus `keypoint_3d_weight` times the 3D keypoint loss of the skeleton they decode to, on one
/// device. Stage 3 on labels takes the same loss on its synthetic batches.
pub(crate) struct Stage2Loss {
    pub reprojection: Reprojection,
    weights: Tensor<2>,
    geometry: HeatmapGeometry,
    num_keypoints: usize,
    num_bases: usize,
    keypoint_3d_weight: f64,
}

impl Stage2Loss {
    pub fn new(
        codec: &ParamCodec,
        skeleton: &Skeleton,
        geometry: HeatmapGeometry,
        keypoint_3d_weight: f64,
        device: &Device,
    ) -> Stage2Loss {
        Stage2Loss {
            reprojection: Reprojection::new(codec, skeleton, device),
            weights: tensor_from(codec.loss_weight.clone(), [1, codec.len()], device),
            geometry,
            num_keypoints: skeleton.num_keypoints(),
            num_bases: skeleton.num_bases(),
            keypoint_3d_weight,
        }
    }

    /// Total, parameter and 3D keypoint losses of one batch.
    pub fn of(&self, model: &Interpreter, batch: &SynthBatch, device: &Device) -> (Tensor<1>, Tensor<1>, Tensor<1>) {
        let (b, n, p) = (batch.size, self.num_keypoints, self.weights.dims()[1]);
        let g = &self.geometry;
        let input = tensor_from(batch.heatmaps.clone(), [b, n, g.height, g.width], device);
        let target = tensor_from(batch.targets.clone(), [b, p], device);
        let predicted = model.forward(input);
        let param = parameter_loss(predicted.clone(), target, self.weights.clone());
        let alpha = self.reprojection.decoder.forward(predicted).narrow(1, 0, self.num_bases);
        let shapes = tensor_from(batch.shapes.clone(), [b, 3, n], device);
        let diag = tensor_from(batch.diagonal_sq.clone(), [b, 1], device);
        let kp3d = keypoint_3d_loss(self.reprojection.projection.shape(alpha), shapes, diag);
        let total = param.clone() + kp3d.clone() * self.keypoint_3d_weight;
        (total, param, kp3d)
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    tensor_values(t)[0] as f64
}

/// Stage 2 as the learner runs it: a streamed synthetic batch per step, the loss on a held-out
/// batch at every checkpoint.
struct Stage2<'a> {
    trainer: &'a InterpreterTrainer,
    validation: SynthBatch,
    loss: Stage2Loss,
}

impl Stage for Stage2<'_> {
    type Model = Interpreter;
    type Spec = InterpreterSpec;
    const PARTS: &'static [&'static str] = &["param_loss", "kp3d_loss"];
    const VALIDATES: &'static [Metric] = &[Metric::Loss];
    const LOSS_NAME: &'static str = "stage-2";

    fn spec(&self) -> &InterpreterSpec {
        &self.trainer.spec
    }

    fn step_loss(&self, model: &Interpreter, step: u64, device: &Device) -> Result<StepLoss> {
        let t = self.trainer;
        let batch = synth_batch(&t.generator, &t.codec, &t.plan(step, t.spec.seed))?;
        let (loss, param, kp3d) = self.loss.of(model, &batch, device);
        Ok(StepLoss { loss, parts: vec![scalar(param), scalar(kp3d)], samples: batch.size })
    }

    fn validate(&self, model: &Interpreter, device: &Device) -> Result<Validation> {
        Ok(Validation { loss: self.trainer.validation_loss(model, &self.validation, device), ..Validation::NONE })
    }

    fn label(&self) -> String {
        format!("interpreter {}", self.trainer.skeleton.category)
    }

    fn loss_plot(&self) -> Option<LossPlot> {
        Some(LossPlot {
            title: format!("3D interpreter, {}: stage-2 loss", self.trainer.skeleton.category),
            y_label: "loss (parameters + 3D keypoints)",
            log_y: false,
        })
    }
}
