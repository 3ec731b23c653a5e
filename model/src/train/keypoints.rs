//! Training stage 1 (paper, "Training Strategy"): the keypoint estimator on rendered images
//! (`render`) with Gaussian heatmap targets, L2 loss on the initial and the refined heatmaps.
//! Same run layout as stage 2: resumable checkpoints, metrics.csv, loss.png, training.json.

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
use super::learning_rate;
use crate::error::{ModelError, Result, io_error};
use crate::export::import::keypoint_net_warm_start;
use crate::heatmap::{self, HeatmapGeometry};
use crate::metrics;
use crate::nn::keypoint_net::heatmap_loss;
use crate::nn::{KeypointNet, NetworkConfig, tensor_from, tensor_values};
use crate::plot::{LinePlot, Series};
use crate::render::{RenderConfig, RenderedSample, Renderer, render_batch};
use crate::skeleton::Skeleton;
use crate::synth::SynthConfig;

/// Everything that determines a stage-1 run (a resume must present the same, except `steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointSpec {
    pub network: NetworkConfig,
    pub synth: SynthConfig,
    pub render: RenderConfig,
    pub steps: u64,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Distinct rendered training images (`None`: a fresh one for every sample).
    pub train_set: Option<u64>,
    pub seed: u64,
    pub checkpoint_every: u64,
    /// Held-out renders (seed `seed + 1`) for validation loss and PCK@0.1 at every checkpoint.
    pub validation_samples: usize,
    /// A `keypoints.onnx` the estimator starts from instead of a random initialisation (its
    /// trunk, and every head layer whose shape matches: `export::import::keypoint_net_warm_start`).
    #[serde(default)]
    pub init_estimator: Option<PathBuf>,
}

/// What a finished run reports (also written to `training.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KeypointReport {
    pub spec: KeypointSpec,
    pub steps_done: u64,
    pub resumed_from: Option<u64>,
    pub wall_time_s: f64,
    pub final_train_loss: f64,
    pub final_validation_loss: f64,
    /// PCK@0.1 (of the keypoints' bounding box) of the refined heatmaps decoded as the estimator's
    /// answers are (`heatmap::decode`), held-out renders.
    pub final_validation_pck: f64,
    pub parameters: usize,
}

const CSV_HEADER: &str = "step,loss,lr,samples_per_s,elapsed_s,validation_loss,validation_pck";

/// A rendered batch as tensors' buffers.
struct ImageBatch {
    size: usize,
    images: Vec<f32>,
    heatmaps: Vec<f32>,
    samples: Vec<RenderedSample>,
}

pub struct KeypointTrainer {
    pub spec: KeypointSpec,
    pub out_dir: PathBuf,
    pub show_progress: bool,
    renderer: Renderer,
}

impl KeypointTrainer {
    pub fn new(spec: KeypointSpec, skeleton: Skeleton, out_dir: &Path) -> Result<KeypointTrainer> {
        if spec.steps == 0 || spec.checkpoint_every == 0 || spec.batch_size == 0 {
            return Err(ModelError::InvalidConfig("steps, batch_size and checkpoint_every must be positive".into()));
        }
        let [w, h] = spec.network.keypoints.input_size;
        let [pw, ph] = skeleton.image_size;
        if w == 0 || !(pw as usize).is_multiple_of(w) || (pw as usize / w) * h != ph as usize {
            return Err(ModelError::InvalidConfig(format!(
                "keypoint input {w}x{h} must be the skeleton's input plane {pw}x{ph} shrunk by an integer factor"
            )));
        }
        let renderer = Renderer::new(skeleton, spec.synth.clone(), spec.render.clone(), spec.seed)?;
        Ok(KeypointTrainer { spec, out_dir: out_dir.to_path_buf(), show_progress: true, renderer })
    }

    pub fn skeleton(&self) -> &Skeleton {
        self.renderer.skeleton()
    }

    pub fn geometry(&self) -> HeatmapGeometry {
        self.renderer.generator.geometry()
    }

    /// A random initialisation, or the warm start of `spec.init_estimator`.
    pub fn new_model(&self, device: &Device) -> Result<KeypointNet> {
        device.seed(self.spec.seed);
        let mut model = KeypointNet::new(&self.spec.network.keypoints, self.skeleton().num_keypoints(), device);
        if let Some(path) = &self.spec.init_estimator {
            let onnx = fs::read(path).map_err(io_error(path))?;
            let copied = keypoint_net_warm_start(&onnx, &mut model, device)?;
            tracing::info!(from = %path.display(), layers = copied.join(" "), "stage 1 starts from another estimator");
        }
        Ok(model)
    }

    fn batch(&self, renderer: &Renderer, indices: &[u64]) -> Result<ImageBatch> {
        let samples = render_batch(renderer, indices)?;
        let mut images = Vec::new();
        let mut heatmaps = Vec::new();
        let [iw, _] = self.spec.network.keypoints.input_size;
        for s in &samples {
            images.extend(s.network_input(iw));
            heatmaps.extend_from_slice(&s.sample.heatmaps);
        }
        Ok(ImageBatch { size: samples.len(), images, heatmaps, samples })
    }

    fn training_indices(&self, step: u64) -> Vec<u64> {
        let b = self.spec.batch_size as u64;
        (0..b).map(|i| self.spec.train_set.map_or(step * b + i, |n| (step * b + i) % n)).collect()
    }

    fn forward_loss(&self, model: &KeypointNet, batch: &ImageBatch, device: &Device) -> (Tensor<1>, Tensor<4>) {
        let g = self.geometry();
        let [w, h] = self.spec.network.keypoints.input_size;
        let k = self.skeleton().num_keypoints();
        let images = tensor_from(batch.images.clone(), [batch.size, 3, h, w], device);
        let target = tensor_from(batch.heatmaps.clone(), [batch.size, k, g.height, g.width], device);
        let out = model.forward(images);
        (heatmap_loss(&out, target), out.refined)
    }

    /// Trains to `spec.steps`, resuming from `out_dir/checkpoint` when it exists.
    pub fn run(&self, device: &Device) -> Result<(KeypointNet, KeypointReport)> {
        fs::create_dir_all(&self.out_dir).map_err(io_error(&self.out_dir))?;
        let checkpoints = CheckpointDir::new(&self.out_dir);
        let same_run =
            |saved: &KeypointSpec, now: &KeypointSpec| &KeypointSpec { steps: now.steps, ..saved.clone() } == now;
        let super::Resume { mut model, mut optimizer, start, elapsed_before, resumed_from } =
            super::resume(&checkpoints, self.new_model(device)?, &self.spec, same_run)?;
        let csv_path = self.out_dir.join("metrics.csv");
        let mut lines = super::csv_lines_up_to(&csv_path, start)?;
        let mut csv = std::io::BufWriter::new(fs::File::create(&csv_path).map_err(io_error(&csv_path))?);
        writeln!(csv, "{CSV_HEADER}").map_err(io_error(&csv_path))?;
        for l in &lines {
            writeln!(csv, "{l}").map_err(io_error(&csv_path))?;
        }
        let validation_renderer = Renderer::new(
            self.skeleton().clone(),
            self.spec.synth.clone(),
            self.spec.render.clone(),
            self.spec.seed + 1,
        )?;
        let validation_indices: Vec<u64> = (0..self.spec.validation_samples.max(1) as u64).collect();
        let validation = self.batch(&validation_renderer, &validation_indices)?;
        let progress = self.progress_bar(start);
        let session = Instant::now();
        let (mut last_loss, mut val_loss, mut val_pck) = (f64::NAN, f64::NAN, f64::NAN);
        for step in start..self.spec.steps {
            let t = Instant::now();
            let batch = self.batch(&self.renderer, &self.training_indices(step))?;
            let lr = learning_rate(self.spec.learning_rate, step, self.spec.steps);
            let (loss, _) = self.forward_loss(&model, &batch, device);
            let total = tensor_values(loss.clone())[0] as f64;
            if !total.is_finite() {
                return Err(ModelError::NonFinite { name: format!("stage-1 loss at step {step}"), value: total });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optimizer.step(lr, model, grads);
            last_loss = total;
            let done = step + 1;
            let at_checkpoint = done % self.spec.checkpoint_every == 0 || done == self.spec.steps;
            if at_checkpoint {
                (val_loss, val_pck) = self.validate(&model, &validation, device);
            }
            let elapsed = elapsed_before + session.elapsed().as_secs_f64();
            let (vl, vp) =
                if at_checkpoint { (format!("{val_loss:.6}"), format!("{val_pck:.4}")) } else { Default::default() };
            let line = format!(
                "{done},{total:.6},{lr:.3e},{:.1},{elapsed:.2},{vl},{vp}",
                batch.size as f64 / t.elapsed().as_secs_f64()
            );
            writeln!(csv, "{line}").map_err(io_error(&csv_path))?;
            lines.push(line);
            if at_checkpoint {
                csv.flush().map_err(io_error(&csv_path))?;
                let state = CheckpointState { step: done, elapsed_s: elapsed, spec: self.spec.clone() };
                checkpoints.save(&model, &optimizer, &state)?;
            }
            progress.set_message(format!("loss {total:.5} val {val_loss:.5} PCK {:.1}% lr {lr:.1e}", 100.0 * val_pck));
            progress.inc(1);
        }
        progress.finish();
        if val_loss.is_nan() {
            // Nothing left to train (resumed at the last step): measure the checkpoint.
            (val_loss, val_pck) = self.validate(&model, &validation, device);
            last_loss = lines.last().and_then(|l| l.split(',').nth(1)?.parse().ok()).unwrap_or(f64::NAN);
        }
        let wall_time_s = elapsed_before + session.elapsed().as_secs_f64();
        let model = model.valid();
        write_loss_plot(&self.out_dir.join("loss.png"), &self.skeleton().category, &lines)?;
        let report = KeypointReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from,
            wall_time_s,
            final_train_loss: last_loss,
            final_validation_loss: val_loss,
            final_validation_pck: val_pck,
            parameters: model.num_params(),
        };
        let path = self.out_dir.join("training.json");
        fs::write(&path, serde_json::to_string_pretty(&report).expect("report serialises")).map_err(io_error(&path))?;
        Ok((model, report))
    }

    /// Loss and PCK@0.1 on the held-out renders, without autodiff.
    fn validate(&self, model: &KeypointNet, batch: &ImageBatch, device: &Device) -> (f64, f64) {
        let inference = device.clone().inner();
        let model = model.valid();
        let mut losses = Vec::new();
        let mut pcks = Vec::new();
        let k = self.skeleton().num_keypoints();
        let g = self.geometry();
        let cells = k * g.cells();
        let chunk = self.spec.batch_size.max(1);
        let [iw, ih] = self.spec.network.keypoints.input_size;
        let image_len = iw * ih;
        for (c, samples) in batch.samples.chunks(chunk).enumerate() {
            let n = samples.len();
            let sub = ImageBatch {
                size: n,
                images: batch.images[c * chunk * 3 * image_len..][..n * 3 * image_len].to_vec(),
                heatmaps: batch.heatmaps[c * chunk * cells..][..n * cells].to_vec(),
                samples: Vec::new(),
            };
            let (loss, refined) = self.forward_loss(&model, &sub, &inference);
            losses.push(tensor_values(loss)[0] as f64 * n as f64);
            let values = tensor_values(refined);
            for (i, s) in samples.iter().enumerate() {
                let maps = &values[i * cells..(i + 1) * cells];
                let (points, _) = heatmap::decode(maps, k, &g, self.spec.synth.heatmap_sigma);
                pcks.push(metrics::pck_of_box(&points, &s.sample.keypoints_2d));
            }
        }
        let n = batch.size as f64;
        (losses.iter().sum::<f64>() / n, pcks.iter().sum::<f64>() / n)
    }

    fn progress_bar(&self, start: u64) -> ProgressBar {
        super::progress_bar(
            self.show_progress,
            self.spec.steps,
            start,
            format!("keypoints {}", self.skeleton().category),
        )
    }
}

/// Training loss (smoothed) and validation loss against the step, from the CSV lines.
pub(crate) fn write_loss_plot(path: &Path, category: &str, lines: &[String]) -> Result<()> {
    let rows: Vec<Vec<&str>> = lines.iter().map(|l| l.split(',').collect()).collect();
    let num = |r: &Vec<&str>, i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok());
    let window = (rows.len() / 100).max(1);
    let train: Vec<(f64, f64)> = rows
        .chunks(window)
        .filter_map(|c| {
            let step = num(&c[c.len() - 1], 0)?;
            let mean = c.iter().filter_map(|r| num(r, 1)).sum::<f64>() / c.len() as f64;
            Some((step, mean))
        })
        .collect();
    let val: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((num(r, 0)?, num(r, 5)?))).collect();
    let series =
        [Series { name: "train (smoothed)".into(), points: train }, Series { name: "validation".into(), points: val }];
    let title = format!("keypoint estimator, {category}: stage-1 heatmap loss");
    LinePlot { title: &title, x_label: "step", y_label: "heatmap L2 loss", log_y: true, series: &series }
        .write_png(path)
}
