//! Training stage 2 (paper, "Training Strategy"): the 3D interpreter on synthetic heatmaps
//! streamed from `synth`, loss on the normalised parameters plus the 3D keypoint loss,
//! checkpoints every N steps, resumable after a kill, a metrics CSV and a loss-curve PNG.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use super::checkpoint::{CheckpointDir, CheckpointState};
use super::synth_batch::{BatchPlan, SynthBatch, synth_batch};
use crate::error::{ModelError, Result, io_error};
use crate::nn::projection::{keypoint_3d_loss, parameter_loss};
use crate::nn::{Interpreter, NetworkConfig, ParamCodec, ParamDecoder, ProjectionLayer, tensor_from, tensor_values};
use crate::plot::{LinePlot, Series};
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

/// One row of `metrics.csv`.
#[derive(Debug, Clone, Copy)]
struct Row {
    step: u64,
    loss: f64,
    param_loss: f64,
    kp3d_loss: f64,
    lr: f64,
    samples_per_s: f64,
    elapsed_s: f64,
    validation_loss: Option<f64>,
}

const CSV_HEADER: &str = "step,loss,param_loss,kp3d_loss,lr,samples_per_s,elapsed_s,validation_loss";

/// Cosine decay from the peak learning rate to 1 % of it over the run.
pub fn learning_rate(peak: f64, step: u64, steps: u64) -> f64 {
    let t = step as f64 / steps.max(1) as f64;
    let floor = 0.01 * peak;
    floor + (peak - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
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
        fs::create_dir_all(&self.out_dir).map_err(io_error(&self.out_dir))?;
        let checkpoints = CheckpointDir::new(&self.out_dir);
        let training = &self.spec.network.training;
        let same_run = |saved: &InterpreterSpec, now: &InterpreterSpec| {
            &InterpreterSpec { steps: now.steps, ..saved.clone() } == now
        };
        let super::Resume { mut model, mut optimizer, start, elapsed_before, resumed_from } =
            super::resume(&checkpoints, self.new_model(device), &self.spec, same_run)?;
        let csv_path = self.out_dir.join("metrics.csv");
        let mut rows = read_csv(&csv_path, start)?;
        let mut csv = rewrite_csv(&csv_path, &rows)?;

        let validation = self.validation_batch()?;
        let decoder = ParamDecoder::new(&self.codec, device);
        let projection = ProjectionLayer::new(&self.skeleton, device);
        let weights = tensor_from(self.codec.loss_weight.clone(), [1, self.codec.len()], device);
        let progress = self.progress_bar(start);
        let session = Instant::now();
        let mut last_loss = f64::NAN;
        let mut validation_loss = f64::NAN;
        for step in start..self.spec.steps {
            let t = Instant::now();
            let batch = synth_batch(&self.generator, &self.codec, &self.plan(step, self.spec.seed))?;
            let lr = learning_rate(training.learning_rate, step, self.spec.steps);
            let (loss, param, kp3d) = self.losses(&model, &batch, &decoder, &projection, &weights, device);
            let (total, param_loss, kp3d_loss) =
                (loss.clone().into_scalar_f64(), param.into_scalar_f64(), kp3d.into_scalar_f64());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optimizer.step(lr, model, grads);
            if !total.is_finite() {
                return Err(ModelError::NonFinite { name: format!("training loss at step {step}"), value: total });
            }
            last_loss = total;
            let done = step + 1;
            let at_checkpoint = done % self.spec.checkpoint_every == 0 || done == self.spec.steps;
            if at_checkpoint {
                validation_loss = self.validation_loss(&model, &validation, device);
            }
            let row = Row {
                step: done,
                loss: total,
                param_loss,
                kp3d_loss,
                lr,
                samples_per_s: batch.size as f64 / t.elapsed().as_secs_f64(),
                elapsed_s: elapsed_before + session.elapsed().as_secs_f64(),
                validation_loss: at_checkpoint.then_some(validation_loss),
            };
            writeln!(csv, "{}", csv_line(&row)).map_err(io_error(&csv_path))?;
            rows.push(row);
            if at_checkpoint {
                csv.flush().map_err(io_error(&csv_path))?;
                let state = CheckpointState { step: done, elapsed_s: row.elapsed_s, spec: self.spec.clone() };
                checkpoints.save(&model, &optimizer, &state)?;
            }
            progress.set_message(format!("loss {total:.4} val {validation_loss:.4} lr {lr:.1e}"));
            progress.inc(1);
        }
        progress.finish();
        let wall_time_s = elapsed_before + session.elapsed().as_secs_f64();
        let model = model.valid();
        model.clone().into_record().save(self.out_dir.join("interpreter.bpk")).map_err(|e| ModelError::Checkpoint {
            path: self.out_dir.join("interpreter.bpk"),
            reason: e.to_string(),
        })?;
        write_loss_plot(&self.out_dir.join("loss.png"), &self.skeleton.category, &rows)?;
        let report = InterpreterReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from,
            wall_time_s,
            final_train_loss: last_loss,
            final_validation_loss: validation_loss,
            parameters: model.num_params(),
        };
        let json = serde_json::to_string_pretty(&report).expect("report serialises");
        let path = self.out_dir.join("training.json");
        fs::write(&path, json).map_err(io_error(&path))?;
        Ok((model, report))
    }

    /// Total, parameter and 3D keypoint losses of one batch.
    fn losses(
        &self,
        model: &Interpreter,
        batch: &SynthBatch,
        decoder: &ParamDecoder,
        projection: &ProjectionLayer,
        weights: &Tensor<2>,
        device: &Device,
    ) -> (Tensor<1>, Tensor<1>, Tensor<1>) {
        let g = self.generator.geometry();
        let (b, n, p) = (batch.size, self.skeleton.num_keypoints(), self.codec.len());
        let input = tensor_from(batch.heatmaps.clone(), [b, n, g.height, g.width], device);
        let target = tensor_from(batch.targets.clone(), [b, p], device);
        let predicted = model.forward(input);
        let param = parameter_loss(predicted.clone(), target, weights.clone());
        let alpha = decoder.forward(predicted).narrow(1, 0, self.skeleton.num_bases());
        let shapes = tensor_from(batch.shapes.clone(), [b, 3, n], device);
        let diag = tensor_from(batch.diagonal_sq.clone(), [b, 1], device);
        let kp3d = keypoint_3d_loss(projection.shape(alpha), shapes, diag);
        let total = param.clone() + kp3d.clone() * self.spec.network.training.keypoint_3d_weight;
        (total, param, kp3d)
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
        let model = model.valid();
        let decoder = ParamDecoder::new(&self.codec, &inference);
        let projection = ProjectionLayer::new(&self.skeleton, &inference);
        let weights = tensor_from(self.codec.loss_weight.clone(), [1, self.codec.len()], &inference);
        let (total, _, _) = self.losses(&model, batch, &decoder, &projection, &weights, &inference);
        total.into_scalar_f64()
    }

    fn progress_bar(&self, start: u64) -> ProgressBar {
        super::progress_bar(
            self.show_progress,
            self.spec.steps,
            start,
            format!("interpreter {}", self.skeleton.category),
        )
    }
}

/// Scalar of a one-element tensor.
trait IntoScalarF64 {
    fn into_scalar_f64(self) -> f64;
}

impl IntoScalarF64 for Tensor<1> {
    fn into_scalar_f64(self) -> f64 {
        tensor_values(self)[0] as f64
    }
}

fn csv_line(r: &Row) -> String {
    let val = r.validation_loss.map_or(String::new(), |v| format!("{v:.6}"));
    format!(
        "{},{:.6},{:.6},{:.6},{:.3e},{:.1},{:.2},{}",
        r.step, r.loss, r.param_loss, r.kp3d_loss, r.lr, r.samples_per_s, r.elapsed_s, val
    )
}

/// Rows of an existing `metrics.csv` up to and including `step` (a resumed run drops the
/// rows written after its checkpoint).
fn read_csv(path: &Path, up_to: u64) -> Result<Vec<Row>> {
    if up_to == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    let text = fs::read_to_string(path).map_err(io_error(path))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok());
        let (Some(step), Some(loss)) = (f.first().and_then(|s| s.parse::<u64>().ok()), num(1)) else { continue };
        if step > up_to {
            break;
        }
        rows.push(Row {
            step,
            loss,
            param_loss: num(2).unwrap_or(f64::NAN),
            kp3d_loss: num(3).unwrap_or(f64::NAN),
            lr: num(4).unwrap_or(f64::NAN),
            samples_per_s: num(5).unwrap_or(f64::NAN),
            elapsed_s: num(6).unwrap_or(f64::NAN),
            validation_loss: num(7),
        });
    }
    Ok(rows)
}

fn rewrite_csv(path: &Path, rows: &[Row]) -> Result<std::io::BufWriter<fs::File>> {
    let mut out = std::io::BufWriter::new(fs::File::create(path).map_err(io_error(path))?);
    writeln!(out, "{CSV_HEADER}").map_err(io_error(path))?;
    for r in rows {
        writeln!(out, "{}", csv_line(r)).map_err(io_error(path))?;
    }
    Ok(out)
}

/// Training loss (smoothed over 1 % of the run) and validation loss against the step.
fn write_loss_plot(path: &Path, category: &str, rows: &[Row]) -> Result<()> {
    let window = (rows.len() / 100).max(1);
    let train: Vec<(f64, f64)> = rows
        .chunks(window)
        .map(|c| (c[c.len() - 1].step as f64, c.iter().map(|r| r.loss).sum::<f64>() / c.len() as f64))
        .collect();
    let val: Vec<(f64, f64)> = rows.iter().filter_map(|r| r.validation_loss.map(|v| (r.step as f64, v))).collect();
    let series =
        [Series { name: "train (smoothed)".into(), points: train }, Series { name: "validation".into(), points: val }];
    let title = format!("3D interpreter, {category}: stage-2 loss");
    LinePlot {
        title: &title,
        x_label: "step",
        y_label: "loss (parameters + 3D keypoints)",
        log_y: false,
        series: &series,
    }
    .write_png(path)
}
