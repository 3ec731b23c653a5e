//! Training stage 1 (paper, "Training Strategy"): the keypoint estimator on rendered images
//! (`render`) with Gaussian heatmap targets, L2 loss on the initial and the refined heatmaps.
//! Same run layout as stage 2: resumable checkpoints, metrics.csv, loss.png, training.json.

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::learner::{self, LossPlot, Metric, Stage, StepLoss, Validation};
use crate::error::{ModelError, Result, io_error};
use crate::export::import::keypoint_net_warm_start;
use crate::heatmap::{self, HeatmapGeometry};
use crate::metrics;
use crate::nn::keypoint_net::heatmap_loss;
use crate::nn::{KeypointNet, NetworkConfig, tensor_from, tensor_values};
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

learner::run_spec!(KeypointSpec);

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
        let initial = self.new_model(device)?;
        let validation_renderer = Renderer::new(
            self.skeleton().clone(),
            self.spec.synth.clone(),
            self.spec.render.clone(),
            self.spec.seed + 1,
        )?;
        let validation_indices: Vec<u64> = (0..self.spec.validation_samples.max(1) as u64).collect();
        let stage = Stage1 { trainer: self, validation: self.batch(&validation_renderer, &validation_indices)? };
        let fitted = learner::fit(&stage, initial, &self.out_dir, self.show_progress, device)?;
        let report = KeypointReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from: fitted.resumed_from,
            wall_time_s: fitted.wall_time_s,
            final_train_loss: fitted.final_train_loss,
            final_validation_loss: fitted.last.loss,
            final_validation_pck: fitted.last.pck,
            parameters: fitted.model.num_params(),
        };
        learner::write_training_json(&self.out_dir, &report)?;
        Ok((fitted.model, report))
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
}

/// Stage 1 as the learner runs it: a batch of renders per step, the loss and PCK of held-out
/// renders at every checkpoint.
struct Stage1<'a> {
    trainer: &'a KeypointTrainer,
    validation: ImageBatch,
}

impl Stage for Stage1<'_> {
    type Model = KeypointNet;
    type Spec = KeypointSpec;
    const VALIDATES: &'static [Metric] = &[Metric::Loss, Metric::Pck];
    const LOSS_NAME: &'static str = "stage-1";

    fn spec(&self) -> &KeypointSpec {
        &self.trainer.spec
    }

    fn step_loss(&self, model: &KeypointNet, step: u64, device: &Device) -> Result<StepLoss> {
        let t = self.trainer;
        let batch = t.batch(&t.renderer, &t.training_indices(step))?;
        let (loss, _) = t.forward_loss(model, &batch, device);
        Ok(StepLoss { loss, parts: Vec::new(), samples: batch.size })
    }

    fn validate(&self, model: &KeypointNet, device: &Device) -> Result<Validation> {
        let (loss, pck) = self.trainer.validate(model, &self.validation, device);
        Ok(Validation { loss, pck })
    }

    fn label(&self) -> String {
        format!("keypoints {}", self.trainer.skeleton().category)
    }

    fn loss_plot(&self) -> Option<LossPlot> {
        Some(heatmap_loss_plot(&self.trainer.skeleton().category))
    }
}

/// The loss plot of a stage-1 run (here and on the backbone).
pub(crate) fn heatmap_loss_plot(category: &str) -> LossPlot {
    LossPlot {
        title: format!("keypoint estimator, {category}: stage-1 heatmap loss"),
        y_label: "heatmap L2 loss",
        log_y: true,
    }
}
