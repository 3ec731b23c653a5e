//! Training stage 3 (paper, "Training Strategy", third step): the network fine-tuned end-to-end
//! through the projection layer with 2D keypoint labels only — the loss is the distance between
//! the labels and the projection (Eq. 2, 3) of the skeleton the interpreter predicts from the
//! keypoint estimator's heatmaps of labelled images (renders here). The paper's ablation
//! `scratch` trains the same way from a random interpreter instead of the stage-2 one.
//!
//! CPU budget: the keypoint estimator is frozen (its heatmaps of the training renders are
//! computed once by the exported graph) and only the interpreter learns, so a run takes minutes;
//! the paper updates both. Our `scratch` keeps the stage-1 estimator (the paper's has no
//! pre-training at all); what it isolates is the 3D knowledge stage 2 brings.

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::Reprojection;
use super::learner::{self, Metric, Stage, StepLoss, Validation};
use crate::contract::model_json::{GraphIo, KeypointNaming};
use crate::contract::{INTERPRETER_FILE, LABELS_INTERPRETER_FILE, MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result, io_error};
use crate::export::import::interpreter_from_onnx;
use crate::infer::Backend;
use crate::nn::projection::reprojection_loss;
use crate::nn::{Interpreter, NetworkConfig, tensor_from, tensor_values};
use crate::predict::Predictor;
use crate::render::{RenderConfig, Renderer, render_batch};
use crate::skeleton::Skeleton;
use crate::synth::SynthConfig;

/// Everything that determines a stage-3 run (a resume must present the same, except `steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinetuneSpec {
    /// The model directory fine-tuned (its estimator makes the heatmaps; its interpreter is the
    /// starting point unless `scratch`).
    pub from: PathBuf,
    /// Start from a random interpreter (the paper's ablation) instead of the stage-2 one.
    pub scratch: bool,
    pub steps: u64,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Labelled training renders (stream seed `seed`) and held-out ones (seed `seed + 1`).
    pub train_images: usize,
    pub validation_images: usize,
    pub seed: u64,
    pub checkpoint_every: u64,
    pub render: RenderConfig,
}

learner::run_spec!(FinetuneSpec);

/// What a finished run reports (also `training.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinetuneReport {
    pub spec: FinetuneSpec,
    pub steps_done: u64,
    pub resumed_from: Option<u64>,
    pub wall_time_s: f64,
    pub final_train_loss: f64,
    pub final_validation_loss: f64,
    /// PCK@0.1 of the reprojected skeleton on the held-out renders, before and after.
    pub initial_validation_pck: f64,
    pub final_validation_pck: f64,
}

/// Heatmaps of labelled images and their labels (plane pixels about the principal point).
struct LabelledHeatmaps {
    heatmaps: Vec<f32>,
    /// `[count, 2, K]`.
    targets: Vec<f32>,
    /// Labels in plane pixels, for PCK.
    labels: Vec<nalgebra::Matrix2xX<f64>>,
}

/// The stage-3 trainer of one model directory.
pub struct FinetuneTrainer {
    pub spec: FinetuneSpec,
    pub out_dir: PathBuf,
    pub show_progress: bool,
    model_json: ModelJson,
    skeleton: Skeleton,
    network: NetworkConfig,
}

impl LabelledHeatmaps {
    fn count(&self) -> usize {
        self.labels.len()
    }
}

impl FinetuneTrainer {
    pub fn new(spec: FinetuneSpec, out_dir: &Path) -> Result<FinetuneTrainer> {
        if spec.steps == 0 || spec.checkpoint_every == 0 || spec.batch_size == 0 || spec.train_images == 0 {
            return Err(ModelError::InvalidConfig(
                "steps, checkpoint_every, batch size and images must be positive".into(),
            ));
        }
        let model_json = ModelJson::read(&spec.from.join(MODEL_JSON))?;
        let skeleton = model_json.skeleton();
        let network = NetworkConfig::builtin(&model_json.category)?;
        Ok(FinetuneTrainer { spec, out_dir: out_dir.to_path_buf(), show_progress: true, model_json, skeleton, network })
    }

    fn cells(&self) -> usize {
        self.model_json.heatmap.width * self.model_json.heatmap.height
    }

    /// The interpreter to start from: the model directory's (stage 2), or a random one.
    fn initial_model(&self, device: &Device) -> Result<Interpreter> {
        let (k, cells, p) =
            (self.skeleton.num_keypoints(), self.cells(), self.model_json.parameters.normalization.len());
        device.seed(self.spec.seed);
        if self.spec.scratch {
            return Ok(Interpreter::new(&self.network.interpreter, k, cells, p, device));
        }
        let path = self.spec.from.join(&self.model_json.graphs.interpreter.file);
        let bytes = fs::read(&path).map_err(io_error(&path))?;
        interpreter_from_onnx(&bytes, &self.network.interpreter, k, cells, p, device)
    }

    /// Renders `count` labelled images of stream `seed` and runs the frozen estimator on them.
    fn labelled(&self, predictor: &mut Predictor, seed: u64, count: usize) -> Result<LabelledHeatmaps> {
        let renderer = Renderer::new(self.skeleton.clone(), SynthConfig::default(), self.spec.render.clone(), seed)?;
        let [iw, _] = predictor.input_size();
        let centre = self.model_json.crop.principal_point;
        let bar = super::progress_bar(self.show_progress, count as u64, 0, "estimator heatmaps".into());
        let mut data = LabelledHeatmaps { heatmaps: Vec::new(), targets: Vec::new(), labels: Vec::new() };
        for chunk in (0..count as u64).collect::<Vec<_>>().chunks(32) {
            let renders = render_batch(&renderer, chunk)?;
            let crops: Vec<f32> = renders.iter().flat_map(|s| s.network_input(iw)).collect();
            data.heatmaps.extend_from_slice(predictor.heatmaps(&crops, renders.len())?);
            for s in renders {
                let x = &s.sample.keypoints_2d;
                for (row, c) in [(0, centre[0]), (1, centre[1])] {
                    data.targets.extend(x.row(row).iter().map(|v| (v - c) as f32));
                }
                data.labels.push(s.sample.keypoints_2d);
            }
            bar.inc(chunk.len() as u64);
        }
        bar.finish_and_clear();
        Ok(data)
    }

    /// Trains to `spec.steps`, resuming from `out_dir/checkpoint` when it exists.
    pub fn run(&self, device: &Device) -> Result<(Interpreter, FinetuneReport)> {
        let mut predictor = Predictor::load(&self.spec.from, Backend::Auto, 0)?;
        let train = self.labelled(&mut predictor, self.spec.seed, self.spec.train_images)?;
        let validation = self.labelled(&mut predictor, self.spec.seed + 1, self.spec.validation_images)?;
        let initial = self.initial_model(device)?;
        let reprojection = self.reprojection(device);
        let stage = Stage3 { trainer: self, train, validation, reprojection };
        let fitted = learner::fit(&stage, initial, &self.out_dir, self.show_progress, device)?;
        let report = FinetuneReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from: fitted.resumed_from,
            wall_time_s: fitted.wall_time_s,
            final_train_loss: fitted.final_train_loss,
            final_validation_loss: fitted.last.loss,
            initial_validation_pck: fitted.initial.pck,
            final_validation_pck: fitted.last.pck,
        };
        learner::write_training_json(&self.out_dir, &report)?;
        Ok((fitted.model, report))
    }

    fn reprojection(&self, device: &Device) -> Reprojection {
        Reprojection::new(&self.model_json.parameters.normalization, &self.skeleton, device)
    }

    /// The skeletons the interpreter predicts for the samples `indices`, projected (`[B, 2, K]`,
    /// plane pixels about the principal point), and their labels.
    fn project(
        &self,
        model: &Interpreter,
        data: &LabelledHeatmaps,
        indices: &[usize],
        reprojection: &Reprojection,
        device: &Device,
    ) -> (Tensor<3>, Tensor<3>) {
        let (k, cells) = (self.skeleton.num_keypoints(), self.cells());
        let (w, h) = (self.model_json.heatmap.width, self.model_json.heatmap.height);
        let b = indices.len();
        let mut heatmaps = Vec::with_capacity(b * k * cells);
        let mut targets = Vec::with_capacity(b * 2 * k);
        for &i in indices {
            heatmaps.extend_from_slice(&data.heatmaps[i * k * cells..][..k * cells]);
            targets.extend_from_slice(&data.targets[i * 2 * k..][..2 * k]);
        }
        let input = tensor_from(heatmaps, [b, k, h, w], device);
        (reprojection.forward(model.forward(input)), tensor_from(targets, [b, 2, k], device))
    }

    fn reprojection_loss(&self, projected: Tensor<3>, target: Tensor<3>, device: &Device) -> Tensor<1> {
        // Keypoint-5 labels every keypoint, the hidden ones too; so do the renders.
        let [b, _, k] = projected.dims();
        reprojection_loss(projected, target, Tensor::ones([b, k], device), self.skeleton.image_size[0] as f32)
    }

    /// Loss and reprojected PCK@0.1 on held-out renders, without autodiff.
    fn validate(&self, model: &Interpreter, data: &LabelledHeatmaps, device: &Device) -> (f64, f64) {
        let inference = device.clone().inner();
        let model = model.valid();
        let reprojection = self.reprojection(&inference);
        let k = self.skeleton.num_keypoints();
        let centre = self.model_json.crop.principal_point;
        let (mut loss, mut pck) = (0.0, 0.0);
        let all: Vec<usize> = (0..data.count()).collect();
        for chunk in all.chunks(64) {
            let (projected, target) = self.project(&model, data, chunk, &reprojection, &inference);
            let l = self.reprojection_loss(projected.clone(), target, &inference);
            loss += tensor_values(l)[0] as f64 * chunk.len() as f64;
            let projected = tensor_values(projected);
            for (j, &i) in chunk.iter().enumerate() {
                let x = nalgebra::Matrix2xX::from_fn(k, |r, c| projected[j * 2 * k + r * k + c] as f64 + centre[r]);
                pck += super::pck_of_box(&x, &data.labels[i]);
            }
        }
        let n = data.count().max(1) as f64;
        (loss / n, pck / n)
    }
}

/// Stage 3 as the learner runs it: batches of the frozen estimator's heatmaps of labelled
/// renders, the reprojection loss and PCK of held-out ones at every checkpoint.
struct Stage3<'a> {
    trainer: &'a FinetuneTrainer,
    train: LabelledHeatmaps,
    validation: LabelledHeatmaps,
    reprojection: Reprojection,
}

impl Stage for Stage3<'_> {
    type Model = Interpreter;
    type Spec = FinetuneSpec;
    const VALIDATES: &'static [Metric] = &[Metric::Loss, Metric::Pck];
    const VALIDATES_INITIAL: bool = true;
    const LOSS_NAME: &'static str = "stage-3";

    fn spec(&self) -> &FinetuneSpec {
        &self.trainer.spec
    }

    fn step_loss(&self, model: &Interpreter, step: u64, device: &Device) -> Result<StepLoss> {
        let b = self.trainer.spec.batch_size;
        let indices: Vec<usize> = (0..b).map(|i| (step as usize * b + i) % self.train.count()).collect();
        let (projected, target) = self.trainer.project(model, &self.train, &indices, &self.reprojection, device);
        Ok(StepLoss { loss: self.trainer.reprojection_loss(projected, target, device), parts: Vec::new(), samples: b })
    }

    fn validate(&self, model: &Interpreter, device: &Device) -> Result<Validation> {
        let (loss, pck) = self.trainer.validate(model, &self.validation, device);
        Ok(Validation { loss, pck })
    }

    fn label(&self) -> String {
        let t = self.trainer;
        format!("stage 3 {}{}", t.skeleton.category, if t.spec.scratch { " (scratch)" } else { "" })
    }
}

/// Fine-tunes (or resumes) into `run_dir` and writes `run_dir/model`: the source directory with
/// the new interpreter (float16 when the source is), the estimator copied, and model.json's
/// `training.finetune`; its metrics are cleared until they are measured again.
pub fn finetune_and_export(
    spec: FinetuneSpec,
    run_dir: &Path,
    command: &str,
    show_progress: bool,
) -> Result<(FinetuneReport, ModelJson)> {
    let mut trainer = FinetuneTrainer::new(spec, run_dir)?;
    trainer.show_progress = show_progress;
    let (model, report) = trainer.run(&crate::nn::cpu_training_device())?;
    let out = run_dir.join("model");
    fs::create_dir_all(&out).map_err(io_error(&out))?;
    let mut json = trainer.model_json.clone();
    super::write_interpreter(&model, &json, trainer.skeleton.num_keypoints(), &out.join(INTERPRETER_FILE))?;
    if let Some(keypoints) = &json.graphs.keypoints {
        keypoints.copy(&report.spec.from, &out)?;
    }
    json.graphs.interpreter.file = INTERPRETER_FILE.into();
    // A source exported before model.json named keypoints for COCO files gains the names.
    json.keypoint_naming.get_or_insert_with(|| KeypointNaming::for_skeleton(&trainer.skeleton));
    // Lifting labels wants the interpreter that learnt from drawn heatmaps: keep the source's.
    let labels =
        json.graphs.labels_interpreter.clone().unwrap_or_else(|| trainer.model_json.graphs.interpreter.clone());
    let from = report.spec.from.join(&labels.file);
    fs::copy(&from, out.join(LABELS_INTERPRETER_FILE)).map_err(io_error(&from))?;
    json.graphs.labels_interpreter = Some(GraphIo { file: LABELS_INTERPRETER_FILE.into(), ..labels });
    let record = serde_json::json!({
        "stage": if report.spec.scratch {
            "scratch (the paper's ablation): a random interpreter trained only through the projection layer on 2D labels"
        } else {
            "stage 3: the stage-2 interpreter fine-tuned through the projection layer on 2D labels (estimator frozen)"
        },
        "command": command,
        "from": report.spec.from,
        "steps": report.steps_done,
        "batch_size": report.spec.batch_size,
        "learning_rate": report.spec.learning_rate,
        "train_images": report.spec.train_images,
        "seed": report.spec.seed,
        "wall_time_s": report.wall_time_s,
        "final_train_loss": report.final_train_loss,
        "final_validation_loss": report.final_validation_loss,
        "initial_validation_reprojected_pck": report.initial_validation_pck,
        "final_validation_reprojected_pck": report.final_validation_pck,
    });
    super::record_training(&mut json, "finetune", record);
    json.metrics = serde_json::Value::Null;
    json.write(&out.join(MODEL_JSON))?;
    Ok((report, json))
}
