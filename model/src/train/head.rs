//! Stage 1 on the pretrained backbone (issue 18): the fully convolutional heatmap head
//! (`nn::heatmap_head`) trained on the frozen EfficientNet-Lite0's feature pyramid of rendered
//! images. The backbone runs once per training render through ONNX Runtime and its features
//! are kept in memory (float16), so a step costs only the head's forward and backward pass.
//! Same run layout as the other stages: resumable checkpoints, metrics.csv, loss.png,
//! training.json.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::prelude::*;
use half::f16;
use nalgebra::Matrix2xX;
use serde::{Deserialize, Serialize};

use super::keypoints::heatmap_loss_plot;
use super::learner::{self, LossPlot, Metric, Stage, StepLoss, Validation};
use crate::backbone::EfficientNetLite0;
use crate::backbone::efficientnet::blocks;
use crate::error::{ModelError, Result};
use crate::heatmap::{self, HeatmapGeometry};
use crate::infer::{Graph, OrtGraph, Threads};
use crate::metrics::pck_of_box;
use crate::nn::backbone_tail::BackboneTail;
use crate::nn::keypoint_net::weighted_heatmap_l2;
use crate::nn::{HeatmapHead, HeatmapHeadConfig, NetworkConfig, tensor_from, tensor_values};
use crate::render::{RenderConfig, Renderer, render_batch};
use crate::skeleton::Skeleton;
use crate::synth::SynthConfig;

/// Everything that determines a run on the backbone (a resume must present the same, except `steps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadSpec {
    /// The category's config: its `keypoints.input_size` is the crop the backbone sees.
    pub network: NetworkConfig,
    pub head: HeatmapHeadConfig,
    /// The converted backbone weights (`scripts/fetch-backbone`).
    pub backbone: PathBuf,
    pub synth: SynthConfig,
    pub render: RenderConfig,
    pub steps: u64,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Distinct training renders whose features are cached (seed `seed`, indices `0..train_set`).
    pub train_set: u64,
    pub seed: u64,
    pub checkpoint_every: u64,
    /// Held-out renders (seed `seed + 1`) for validation loss and PCK@0.1 at every checkpoint.
    pub validation_samples: usize,
    /// Fine-tune the backbone's blocks from this index on with the head (`None`: all frozen).
    #[serde(default)]
    pub tune_from: Option<usize>,
    /// Start the head from this earlier run's checkpoint (`RUN/checkpoint`).
    #[serde(default)]
    pub init_head: Option<PathBuf>,
}

learner::run_spec!(HeadSpec);

/// What stage 1 on the backbone trains: the heatmap head, and the backbone's last blocks when
/// they are fine-tuned.
#[derive(Module, Debug)]
pub struct BackboneHead {
    pub tail: Option<BackboneTail>,
    pub head: HeatmapHead,
}

impl BackboneHead {
    /// The frozen features (the pyramid levels, then the tail's input when there is a tail) →
    /// heatmaps.
    pub fn forward(&self, mut frozen: Vec<Tensor<4>>) -> Tensor<4> {
        if let Some(tail) = &self.tail {
            let input = frozen.pop().expect("the tail's input");
            frozen.extend(tail.forward(input));
        }
        self.head.forward(frozen)
    }

    pub fn output_hw(&self) -> [usize; 2] {
        self.head.output_hw()
    }

    /// The backbone as trained: `backbone` with the fine-tuned blocks' weights in place.
    pub fn tuned_backbone(&self, backbone: &EfficientNetLite0) -> Result<EfficientNetLite0> {
        match &self.tail {
            Some(tail) => backbone.clone().with_tuned(tail.folded()),
            None => Ok(backbone.clone()),
        }
    }
}

/// What a finished run reports (also written to `training.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HeadReport {
    pub spec: HeadSpec,
    pub steps_done: u64,
    pub resumed_from: Option<u64>,
    /// Seconds spent rendering and running the backbone for the caches (this session).
    pub feature_time_s: f64,
    pub wall_time_s: f64,
    pub final_train_loss: f64,
    pub final_validation_loss: f64,
    /// PCK@0.1 of the decoded heatmaps (`heatmap::decode`) on the held-out renders.
    pub final_validation_pck: f64,
    /// Trainable parameters (the head's, and the fine-tuned blocks').
    pub parameters: usize,
}

/// Renders per backbone call while the caches fill.
const FEATURE_CHUNK: usize = 32;

/// The backbone's pyramid of some renders (float16, per level `[n, C, H, W]`), their target
/// heatmaps and true 2D keypoints.
struct FeatureCache {
    shapes: Vec<[usize; 3]>,
    levels: Vec<Vec<f16>>,
    heatmaps: Vec<f32>,
    keypoints: Vec<Matrix2xX<f64>>,
}

impl FeatureCache {
    fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// Samples `indices` as the head's inputs and the targets `[n, K, h, w]`.
    fn batch(&self, indices: &[usize], k: usize, hw: [usize; 2], device: &Device) -> (Vec<Tensor<4>>, Tensor<4>) {
        let n = indices.len();
        let inputs = self
            .levels
            .iter()
            .zip(&self.shapes)
            .map(|(level, &[c, h, w])| {
                let per = c * h * w;
                let values =
                    indices.iter().flat_map(|&i| level[i * per..(i + 1) * per].iter().map(|v| v.to_f32())).collect();
                tensor_from(values, [n, c, h, w], device)
            })
            .collect();
        let cells = k * hw[0] * hw[1];
        let targets = indices.iter().flat_map(|&i| self.heatmaps[i * cells..(i + 1) * cells].iter().copied()).collect();
        (inputs, tensor_from(targets, [n, k, hw[0], hw[1]], device))
    }
}

/// A pyramid level's (channels, stride).
type Level = (usize, usize);

pub struct HeadTrainer {
    pub spec: HeadSpec,
    pub out_dir: PathBuf,
    pub show_progress: bool,
    backbone: EfficientNetLite0,
    renderer: Renderer,
}

impl HeadTrainer {
    pub fn new(spec: HeadSpec, skeleton: Skeleton, out_dir: &Path) -> Result<HeadTrainer> {
        if spec.steps == 0 || spec.checkpoint_every == 0 || spec.batch_size == 0 || spec.train_set == 0 {
            return Err(ModelError::InvalidConfig(
                "steps, batch_size, train_set and checkpoint_every must be positive".into(),
            ));
        }
        if spec.head.channels == 0 {
            return Err(ModelError::InvalidConfig("keypoints.head.channels must be positive".into()));
        }
        let backbone = EfficientNetLite0::load(&spec.backbone)?;
        let renderer = Renderer::new(skeleton, spec.synth.clone(), spec.render.clone(), spec.seed)?;
        Ok(HeadTrainer { spec, out_dir: out_dir.to_path_buf(), show_progress: true, backbone, renderer })
    }

    pub fn skeleton(&self) -> &Skeleton {
        self.renderer.skeleton()
    }

    pub fn backbone(&self) -> &EfficientNetLite0 {
        &self.backbone
    }

    /// The heatmap grid of the renders' labels, which the head writes.
    pub fn geometry(&self) -> HeatmapGeometry {
        self.renderer.generator.geometry()
    }

    /// The graph of the frozen features for the spec's input (the whole pyramid, or with
    /// fine-tuned blocks the levels before them and their input), those outputs' `[C, H, W]`,
    /// and the whole pyramid's (channels, stride) that the head reads.
    fn feature_graph(&self) -> Result<(OrtGraph, Vec<Level>, Vec<[usize; 3]>)> {
        let [w, h] = self.spec.network.keypoints.input_size;
        // Without fine-tuned blocks the frozen part is the whole trunk: the full pyramid.
        let frozen_until = self.spec.tune_from.unwrap_or(blocks().len());
        let (onnx, outputs) = self.backbone.frozen_features_onnx([h, w], frozen_until)?;
        let graph = OrtGraph::from_bytes(&onnx, Threads::from(0), "backbone features")?;
        let channels_strides = blocks().iter().filter_map(|b| Some((b.out_channels, b.ends_level()?))).collect();
        let shapes = outputs.iter().map(|l| [l.channels, l.height, l.width]).collect();
        Ok((graph, channels_strides, shapes))
    }

    fn new_model(&self, levels: &[(usize, usize)], device: &Device) -> Result<BackboneHead> {
        let g = self.geometry();
        let [w, h] = self.spec.network.keypoints.input_size;
        if levels[0].1 * g.width != w || levels[0].1 * g.height != h {
            return Err(ModelError::InvalidConfig(format!(
                "the backbone's finest level (stride {}) of a {w}x{h} input is not the {}x{} heatmap grid",
                levels[0].1, g.width, g.height
            )));
        }
        device.seed(self.spec.seed);
        let k = self.skeleton().num_keypoints();
        let head = HeatmapHead::new(&self.spec.head, levels, [g.height, g.width], k, device);
        let tail =
            self.spec.tune_from.map(|from| BackboneTail::new(&self.backbone, from, [h, w], device)).transpose()?;
        let model = BackboneHead { tail, head };
        match &self.spec.init_head {
            Some(run) => load_init(model, run),
            None => Ok(model),
        }
    }

    /// Renders `count` images with `renderer` and runs `graph` (the feature pyramid, levels of
    /// `shapes` `[C, H, W]`) on them.
    fn features(
        &self,
        renderer: &Renderer,
        graph: &mut OrtGraph,
        shapes: &[[usize; 3]],
        count: u64,
        what: &str,
    ) -> Result<FeatureCache> {
        let [input_width, _] = self.spec.network.keypoints.input_size;
        let mut cache = FeatureCache {
            shapes: shapes.to_vec(),
            levels: vec![Vec::new(); shapes.len()],
            heatmaps: Vec::new(),
            keypoints: Vec::new(),
        };
        let bar = super::progress_bar(self.show_progress, count, 0, format!("backbone features, {what}"));
        let mut outputs = vec![Vec::new(); shapes.len()];
        let mut first = 0u64;
        while first < count {
            let indices: Vec<u64> = (first..count.min(first + FEATURE_CHUNK as u64)).collect();
            let samples = render_batch(renderer, &indices)?;
            let images: Vec<f32> = samples.iter().flat_map(|s| s.network_input(input_width)).collect();
            graph.run(&images, samples.len(), &mut outputs)?;
            for (level, values) in cache.levels.iter_mut().zip(&outputs) {
                level.extend(values.iter().map(|&v| f16::from_f32(v)));
            }
            for s in samples {
                cache.heatmaps.extend_from_slice(&s.sample.heatmaps);
                cache.keypoints.push(s.sample.keypoints_2d);
            }
            bar.inc(indices.len() as u64);
            first += indices.len() as u64;
        }
        bar.finish_and_clear();
        Ok(cache)
    }

    /// Trains to `spec.steps`, resuming from `out_dir/checkpoint` when it exists.
    pub fn run(&self, device: &Device) -> Result<(BackboneHead, HeadReport)> {
        let (mut graph, levels, shapes) = self.feature_graph()?;
        let initial = self.new_model(&levels, device)?;
        let features_started = Instant::now();
        let train = self.features(&self.renderer, &mut graph, &shapes, self.spec.train_set, "training")?;
        let validation_renderer = Renderer::new(
            self.skeleton().clone(),
            self.spec.synth.clone(),
            self.spec.render.clone(),
            self.spec.seed + 1,
        )?;
        let validation_count = self.spec.validation_samples.max(1) as u64;
        let validation = self.features(&validation_renderer, &mut graph, &shapes, validation_count, "validation")?;
        let feature_time_s = features_started.elapsed().as_secs_f64();
        tracing::info!(train = train.len(), validation = validation.len(), seconds = feature_time_s, "feature caches");
        let stage = HeadStage { trainer: self, train, validation };
        let fitted = learner::fit(&stage, initial, &self.out_dir, self.show_progress, device)?;
        let report = HeadReport {
            spec: self.spec.clone(),
            steps_done: self.spec.steps,
            resumed_from: fitted.resumed_from,
            feature_time_s,
            wall_time_s: fitted.wall_time_s + feature_time_s,
            final_train_loss: fitted.final_train_loss,
            final_validation_loss: fitted.last.loss,
            final_validation_pck: fitted.last.pck,
            parameters: fitted.model.num_params(),
        };
        learner::write_training_json(&self.out_dir, &report)?;
        Ok((fitted.model, report))
    }

    /// Loss and PCK@0.1 on the held-out renders, without autodiff.
    fn validate(&self, model: &BackboneHead, cache: &FeatureCache, device: &Device) -> (f64, f64) {
        let inference = device.clone().inner();
        let model = model.valid();
        let k = self.skeleton().num_keypoints();
        let g = self.geometry();
        let hw = model.output_hw();
        let cells = k * g.cells();
        let (mut loss_sum, mut pck_sum) = (0.0, 0.0);
        let all: Vec<usize> = (0..cache.len()).collect();
        for chunk in all.chunks(self.spec.batch_size.max(1)) {
            let (inputs, target) = cache.batch(chunk, k, hw, &inference);
            let out = model.forward(inputs);
            loss_sum += tensor_values(weighted_heatmap_l2(out.clone(), target))[0] as f64 * chunk.len() as f64;
            let values = tensor_values(out);
            for (j, &i) in chunk.iter().enumerate() {
                let (points, _) =
                    heatmap::decode(&values[j * cells..(j + 1) * cells], k, &g, self.spec.synth.heatmap_sigma);
                pck_sum += pck_of_box(&points, &cache.keypoints[i]);
            }
        }
        let n = cache.len() as f64;
        (loss_sum / n, pck_sum / n)
    }
}

/// Stage 1 on the backbone as the learner runs it: cached features per step, the loss and PCK of
/// held-out renders at every checkpoint.
struct HeadStage<'a> {
    trainer: &'a HeadTrainer,
    train: FeatureCache,
    validation: FeatureCache,
}

impl Stage for HeadStage<'_> {
    type Model = BackboneHead;
    type Spec = HeadSpec;
    const VALIDATES: &'static [Metric] = &[Metric::Loss, Metric::Pck];
    const LOSS_NAME: &'static str = "head";

    fn spec(&self) -> &HeadSpec {
        &self.trainer.spec
    }

    fn step_loss(&self, model: &BackboneHead, step: u64, device: &Device) -> Result<StepLoss> {
        let b = self.trainer.spec.batch_size;
        let indices: Vec<usize> = (0..b).map(|i| (step as usize * b + i) % self.train.len()).collect();
        let k = self.trainer.skeleton().num_keypoints();
        let (inputs, target) = self.train.batch(&indices, k, model.output_hw(), device);
        Ok(StepLoss { loss: weighted_heatmap_l2(model.forward(inputs), target), parts: Vec::new(), samples: b })
    }

    fn validate(&self, model: &BackboneHead, device: &Device) -> Result<Validation> {
        let (loss, pck) = self.trainer.validate(model, &self.validation, device);
        Ok(Validation { loss, pck })
    }

    fn label(&self) -> String {
        format!("keypoint head {}", self.trainer.skeleton().category)
    }

    fn loss_plot(&self) -> Option<LossPlot> {
        Some(heatmap_loss_plot(&self.trainer.skeleton().category))
    }
}

/// `model` started from an earlier run's checkpoint (`run/checkpoint/model.bpk`). A fine-tuning
/// run that tuned the same blocks gives the blocks and the head (a second fine-tuning on other
/// renders continues the first); otherwise only the head is taken, from a frozen-backbone run (a
/// bare head) or a fine-tuning one (its `head`), and the blocks start from the backbone.
fn load_init(model: BackboneHead, run: &Path) -> Result<BackboneHead> {
    let path = run.join("checkpoint").join("model.bpk");
    let bad = |reason: String| ModelError::Checkpoint { path: path.clone(), reason };
    let record = burn::store::ModuleRecord::load(&path).map_err(|e| bad(e.to_string()))?;
    if model.tail.is_some()
        && let Ok(whole) = model.clone().try_load_record(record.clone())
    {
        tracing::info!(run = %run.display(), "fine-tuned blocks and head from an earlier fine-tuning run");
        return Ok(whole);
    }
    let BackboneHead { tail, head } = model;
    let head = match head.clone().try_load_record(record.clone()) {
        Ok(head) => head,
        Err(bare) => {
            let whole = BackboneHead { tail: None, head };
            whole.try_load_record(record).map(|m| m.head).map_err(|e| bad(format!("not a head: {bare}; {e}")))?
        }
    };
    Ok(BackboneHead { tail, head })
}
