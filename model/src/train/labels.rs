//! Stage 3 on real 2D labels (the paper's own use of Keypoint-5: "fine-tune the network on real
//! images with only 2D keypoint labels", through the projection layer): the interpreter for
//! labels learns from heatmaps drawn from human keypoint labels of real photos (a COCO file),
//! its loss the distance between the labels and the projection (Eq. 2, 3) of the skeleton it
//! predicts. Each step also takes a batch of synthetic heatmaps with their 3D truth and stage
//! 2's loss, so the interpreter keeps its 3D prior while it learns real shapes, viewpoints and
//! crops (2D labels alone say nothing about depth). The run keeps the interpreter with the best
//! reprojected PCK@0.1 on the validation labels.
//!
//! What it trains is `interpreter_labels.onnx`: what `inn3d lift` runs on labels. The image
//! path keeps the interpreter fitted to the estimator's heatmaps (`--stage finetune`).

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use nalgebra::Matrix2xX;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::Reprojection;
use super::interpreter::Stage2Loss;
use super::learner::{self, Keep, Metric, Stage, StepLoss, Validation};
use super::synth_batch::{BatchPlan, synth_batch};
use crate::coco::CocoFile;
use crate::contract::model_json::GraphIo;
use crate::contract::{LABELS_INTERPRETER_FILE, MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result, io_error};
use crate::export::import::interpreter_from_onnx;
use crate::heatmap::{self, HeatmapGeometry};
use crate::lift::{self, BoxRule, LiftOptions, Prepared};
use crate::nn::projection::reprojection_loss;
use crate::nn::{Interpreter, NetworkConfig, tensor_from, tensor_values};
use crate::skeleton::Skeleton;
use crate::synth::{Generator, SynthConfig};

/// Everything that determines a run (a resume must present the same, except `steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelsSpec {
    /// The model directory whose interpreter for labels (else its interpreter) starts the run.
    pub from: PathBuf,
    /// COCO keypoint files: training labels and the validation labels the run selects on.
    pub train_labels: PathBuf,
    pub validation_labels: PathBuf,
    /// What the files' boxes are (how crops are made of them).
    pub box_rule: BoxRule,
    pub steps: u64,
    /// Annotations per step, and synthetic samples per step beside them.
    pub batch_size: usize,
    pub synthetic_batch_size: usize,
    /// Weight of the synthetic batch's stage-2 loss against the labels' reprojection loss.
    pub synthetic_weight: f64,
    pub learning_rate: f64,
    /// Deviation (plane pixels) of Gaussian noise added to the labels before their heatmaps are
    /// drawn (the loss still compares with the labels): heatmaps placed the way an estimator errs.
    pub label_jitter: f64,
    pub seed: u64,
    pub checkpoint_every: u64,
}

learner::run_spec!(LabelsSpec);

/// What a finished run reports (also `training.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LabelsReport {
    pub spec: LabelsSpec,
    pub steps_done: u64,
    pub resumed_from: Option<u64>,
    pub wall_time_s: f64,
    pub train_annotations: usize,
    pub validation_annotations: usize,
    /// The training file's own description (COCO `info.description`).
    pub labels_source: String,
    pub final_train_loss: f64,
    /// Reprojected PCK@0.1 of the interpreter (no refinement) on the validation labels: at the
    /// start, at the end, and the best, which the exported interpreter is.
    pub initial_validation_pck: f64,
    pub final_validation_pck: f64,
    pub best_validation_pck: f64,
    pub best_step: u64,
}

/// Labelled annotations as the interpreter sees them.
struct LabelSet {
    /// What the file says of itself (COCO's `info.description`), for model.json.
    source: String,
    placed: Vec<Prepared>,
    /// Labels in plane pixels, per annotation.
    plane: Vec<Matrix2xX<f64>>,
}

impl LabelSet {
    fn read(path: &Path, model: &ModelJson, skeleton: &Skeleton, box_rule: BoxRule) -> Result<LabelSet> {
        let text = fs::read_to_string(path).map_err(io_error(path))?;
        let coco = CocoFile::parse(&text, &path.display().to_string())?;
        let options = LiftOptions { box_rule, ..LiftOptions::default() };
        let placement = lift::place(model, skeleton, &coco, &options)?;
        if placement.placed.is_empty() {
            return Err(ModelError::InvalidInput(format!("{}: no annotation could be placed", path.display())));
        }
        let plane = placement.placed.iter().map(Prepared::plane_labels).collect();
        let source = coco.info.as_ref().and_then(|i| i["description"].as_str()).unwrap_or("").to_string();
        Ok(LabelSet { source, placed: placement.placed, plane })
    }

    fn len(&self) -> usize {
        self.placed.len()
    }
}

/// The trainer of one model directory's interpreter for labels.
pub struct LabelsTrainer {
    pub spec: LabelsSpec,
    pub out_dir: PathBuf,
    pub show_progress: bool,
    model_json: ModelJson,
    skeleton: Skeleton,
    network: NetworkConfig,
    geometry: HeatmapGeometry,
}

impl LabelsTrainer {
    pub fn new(spec: LabelsSpec, out_dir: &Path) -> Result<LabelsTrainer> {
        if spec.steps == 0 || spec.checkpoint_every == 0 || spec.batch_size == 0 {
            return Err(ModelError::InvalidConfig("steps, checkpoint_every and batch size must be positive".into()));
        }
        if !(spec.label_jitter >= 0.0 && spec.synthetic_weight >= 0.0) {
            return Err(ModelError::InvalidConfig("label jitter and synthetic weight must be ≥ 0".into()));
        }
        let model_json = ModelJson::read(&spec.from.join(MODEL_JSON))?;
        let skeleton = model_json.skeleton();
        let network = NetworkConfig::builtin(&model_json.category)?;
        let [pw, ph] = model_json.plane_size();
        let geometry = HeatmapGeometry {
            width: model_json.heatmap.width,
            height: model_json.heatmap.height,
            input_size: [pw as u32, ph as u32],
        };
        Ok(LabelsTrainer {
            spec,
            out_dir: out_dir.to_path_buf(),
            show_progress: true,
            model_json,
            skeleton,
            network,
            geometry,
        })
    }

    fn labels_graph(&self) -> &GraphIo {
        self.model_json.graphs.labels_interpreter.as_ref().unwrap_or(&self.model_json.graphs.interpreter)
    }

    fn initial_model(&self, device: &Device) -> Result<Interpreter> {
        let (k, p) = (self.skeleton.num_keypoints(), self.model_json.parameters.normalization.len());
        let path = self.spec.from.join(&self.labels_graph().file);
        let bytes = fs::read(&path).map_err(io_error(&path))?;
        interpreter_from_onnx(&bytes, &self.network.interpreter, k, self.geometry.cells(), p, device)
    }

    /// Heatmaps drawn from the labels of `indices` (moved by Gaussian noise of deviation
    /// `jitter` plane pixels, seeded by `(seed, step)`) and their targets about the principal
    /// point, `[B, 2, K]`, with the mask of labelled keypoints.
    fn label_batch(&self, set: &LabelSet, indices: &[usize], step: u64, jitter: f64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let k = self.skeleton.num_keypoints();
        let centre = self.model_json.crop.principal_point;
        let mut rng = ChaCha8Rng::seed_from_u64(self.spec.seed ^ 0x1abe1);
        rng.set_stream(step);
        let noise = Normal::new(0.0, jitter.max(1e-12)).expect("positive deviation");
        let (mut maps, mut targets, mut mask) = (Vec::new(), Vec::new(), Vec::new());
        for &i in indices {
            let labels = &set.plane[i];
            let present = &set.placed[i].present;
            let mut drawn = labels.clone();
            if jitter > 0.0 {
                drawn.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
            }
            maps.extend(heatmap::render_present(&drawn, present, &self.geometry, self.model_json.heatmap.sigma));
            for (row, c) in [(0, centre[0]), (1, centre[1])] {
                targets.extend(labels.row(row).iter().map(|v| (v - c) as f32));
            }
            mask.extend(present.iter().map(|&p| if p { 1.0f32 } else { 0.0 }));
        }
        debug_assert_eq!(mask.len(), indices.len() * k);
        (maps, targets, mask)
    }

    /// The projection (`[B, 2, K]`, plane pixels about the principal point) of what `model`
    /// predicts from `heatmaps`.
    fn project(
        &self,
        model: &Interpreter,
        heatmaps: Vec<f32>,
        b: usize,
        reprojection: &Reprojection,
        device: &Device,
    ) -> Tensor<3> {
        let k = self.skeleton.num_keypoints();
        let input = tensor_from(heatmaps, [b, k, self.geometry.height, self.geometry.width], device);
        reprojection.forward(model.forward(input))
    }

    fn reprojection(&self, device: &Device) -> Reprojection {
        Reprojection::new(&self.model_json.parameters.normalization, &self.skeleton, device)
    }

    fn labels_loss(
        &self,
        model: &Interpreter,
        set: &LabelSet,
        indices: &[usize],
        step: u64,
        reprojection: &Reprojection,
        device: &Device,
    ) -> Tensor<1> {
        let k = self.skeleton.num_keypoints();
        let b = indices.len();
        let (maps, targets, mask) = self.label_batch(set, indices, step, self.spec.label_jitter);
        let projected = self.project(model, maps, b, reprojection, device);
        reprojection_loss(
            projected,
            tensor_from(targets, [b, 2, k], device),
            tensor_from(mask, [b, k], device),
            self.skeleton.image_size[0] as f32,
        )
    }

    /// Stage 2's loss on the synthetic batch of `step`.
    fn synthetic_loss(
        &self,
        model: &Interpreter,
        generator: &Generator,
        step: u64,
        loss: &Stage2Loss,
        device: &Device,
    ) -> Result<Tensor<1>> {
        let plan = BatchPlan {
            step,
            batch_size: self.spec.synthetic_batch_size,
            train_set: None,
            salt_pepper_max: self.network.training.salt_pepper_max,
            noise_seed: self.spec.seed,
        };
        let batch = synth_batch(generator, &self.model_json.parameters.normalization, &plan)?;
        Ok(loss.of(model, &batch, device).0)
    }

    /// The stage-2 loss of the synthetic batches (its reprojection serves the labels' loss too).
    fn stage2_loss(&self, device: &Device) -> Stage2Loss {
        let codec = &self.model_json.parameters.normalization;
        let weight = self.network.training.keypoint_3d_weight;
        Stage2Loss::new(codec, &self.skeleton, self.geometry, weight, device)
    }

    /// Reprojected PCK@0.1 (image pixels, 0.1 × the box's larger side) on `set`, no autodiff.
    fn validate(&self, model: &Interpreter, set: &LabelSet, device: &Device) -> f64 {
        let inference = device.clone().inner();
        let model = model.valid();
        let reprojection = self.reprojection(&inference);
        let k = self.skeleton.num_keypoints();
        let centre = self.model_json.crop.principal_point;
        let (mut hits, mut labels) = (0.0, 0usize);
        let all: Vec<usize> = (0..set.len()).collect();
        for chunk in all.chunks(64) {
            let maps = self.label_batch(set, chunk, 0, 0.0).0;
            let projected = tensor_values(self.project(&model, maps, chunk.len(), &reprojection, &inference));
            for (j, &i) in chunk.iter().enumerate() {
                let x = Matrix2xX::from_fn(k, |r, c| projected[j * 2 * k + r * k + c] as f64 + centre[r]);
                let p = &set.placed[i];
                hits += p.pck(&p.window.plane_to_image(&x)) * p.given() as f64;
                labels += p.given();
            }
        }
        hits / labels.max(1) as f64
    }

    /// Trains to `spec.steps`, resuming from `out_dir/checkpoint`; returns the interpreter with
    /// the best validation PCK and the report.
    pub fn run(&self, device: &Device) -> Result<(Interpreter, LabelsReport)> {
        let rule = self.spec.box_rule;
        let train = LabelSet::read(&self.spec.train_labels, &self.model_json, &self.skeleton, rule)?;
        let validation = LabelSet::read(&self.spec.validation_labels, &self.model_json, &self.skeleton, rule)?;
        let generator = Generator::new(
            self.skeleton.clone(),
            SynthConfig { salt_pepper: 0.0, ..SynthConfig::default() },
            self.spec.seed,
        )?;
        let initial = self.initial_model(device)?;
        let order = shuffled(train.len(), self.spec.seed);
        let loss = self.stage2_loss(device);
        let stage = LabelsStage { trainer: self, train, validation, generator, order, loss };
        let fitted = learner::fit(&stage, initial, &self.out_dir, self.show_progress, device)?;
        let report = LabelsReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from: fitted.resumed_from,
            wall_time_s: fitted.wall_time_s,
            train_annotations: stage.train.len(),
            labels_source: stage.train.source.clone(),
            validation_annotations: stage.validation.len(),
            final_train_loss: fitted.final_train_loss,
            initial_validation_pck: fitted.initial.pck,
            final_validation_pck: fitted.last.pck,
            best_validation_pck: fitted.best_pck,
            best_step: fitted.best_step,
        };
        learner::write_training_json(&self.out_dir, &report)?;
        Ok((fitted.model, report))
    }
}

/// Stage 3 on labels as the learner runs it: each step a batch of labelled annotations (in a
/// fixed shuffled order) and a synthetic batch, the reprojected PCK of the validation labels at
/// every checkpoint, the best of them kept.
struct LabelsStage<'a> {
    trainer: &'a LabelsTrainer,
    train: LabelSet,
    validation: LabelSet,
    generator: Generator,
    order: Vec<usize>,
    loss: Stage2Loss,
}

impl Stage for LabelsStage<'_> {
    type Model = Interpreter;
    type Spec = LabelsSpec;
    const PARTS: &'static [&'static str] = &["labels_loss", "synthetic_loss"];
    const VALIDATES: &'static [Metric] = &[Metric::Pck];
    const KEEP: Keep = Keep::BestPck;
    const VALIDATES_INITIAL: bool = true;
    const LOSS_NAME: &'static str = "labels stage";

    fn spec(&self) -> &LabelsSpec {
        &self.trainer.spec
    }

    fn step_loss(&self, model: &Interpreter, step: u64, device: &Device) -> Result<StepLoss> {
        let (t, b) = (self.trainer, self.trainer.spec.batch_size);
        let indices: Vec<usize> = (0..b).map(|i| self.order[(step as usize * b + i) % self.train.len()]).collect();
        let labels = t.labels_loss(model, &self.train, &indices, step, &self.loss.reprojection, device);
        let labels_value = tensor_values(labels.clone())[0] as f64;
        if t.spec.synthetic_batch_size == 0 || t.spec.synthetic_weight <= 0.0 {
            return Ok(StepLoss { loss: labels, parts: vec![labels_value, 0.0], samples: b });
        }
        let synthetic = t.synthetic_loss(model, &self.generator, step, &self.loss, device)?;
        let synthetic_value = tensor_values(synthetic.clone())[0] as f64;
        let loss = labels + synthetic * t.spec.synthetic_weight;
        Ok(StepLoss { loss, parts: vec![labels_value, synthetic_value], samples: b })
    }

    fn validate(&self, model: &Interpreter, device: &Device) -> Result<Validation> {
        Ok(Validation { pck: self.trainer.validate(model, &self.validation, device), ..Validation::NONE })
    }

    fn label(&self) -> String {
        format!("stage 3 on labels {}", self.trainer.skeleton.category)
    }
}

/// `0..n` in an order fixed by `seed` (an epoch visits every annotation once).
fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    use rand::seq::SliceRandom;
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    order
}

/// Trains (or resumes) into `run_dir` and writes `run_dir/model`: the source directory with the
/// new `interpreter_labels.onnx` (float16 when the source is) and model.json's `training.labels`.
pub fn train_labels_and_export(
    spec: LabelsSpec,
    run_dir: &Path,
    command: &str,
    show_progress: bool,
) -> Result<(LabelsReport, ModelJson)> {
    let mut trainer = LabelsTrainer::new(spec, run_dir)?;
    trainer.show_progress = show_progress;
    let (model, report) = trainer.run(&crate::nn::cpu_training_device())?;
    let out = run_dir.join("model");
    fs::create_dir_all(&out).map_err(io_error(&out))?;
    let mut json = trainer.model_json.clone();
    let from = &report.spec.from;
    for graph in std::iter::once(&json.graphs.interpreter).chain(&json.graphs.keypoints) {
        graph.copy(from, &out)?;
    }
    super::write_interpreter(&model, &json, trainer.skeleton.num_keypoints(), &out.join(LABELS_INTERPRETER_FILE))?;
    json.graphs.labels_interpreter =
        Some(GraphIo { file: LABELS_INTERPRETER_FILE.into(), ..trainer.labels_graph().clone() });
    let record = serde_json::json!({
        "stage": "stage 3 on real 2D labels: the interpreter for labels fine-tuned through the projection layer on heatmaps drawn from human keypoint labels, with synthetic 3D-supervised batches beside them; the best validation step kept",
        "command": command,
        "from": report.spec.from,
        "train_labels": report.spec.train_labels,
        "validation_labels": report.spec.validation_labels,
        "labels_source": report.labels_source,
        "box_rule": report.spec.box_rule.as_str(),
        "train_annotations": report.train_annotations,
        "validation_annotations": report.validation_annotations,
        "steps": report.steps_done,
        "best_step": report.best_step,
        "batch_size": report.spec.batch_size,
        "synthetic_batch_size": report.spec.synthetic_batch_size,
        "synthetic_weight": report.spec.synthetic_weight,
        "learning_rate": report.spec.learning_rate,
        "label_jitter": report.spec.label_jitter,
        "seed": report.spec.seed,
        "wall_time_s": report.wall_time_s,
        "initial_validation_reprojected_pck": report.initial_validation_pck,
        "best_validation_reprojected_pck": report.best_validation_pck,
    });
    super::record_training(&mut json, "labels", record);
    json.write(&out.join(MODEL_JSON))?;
    Ok((report, json))
}
