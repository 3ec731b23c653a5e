//! Named training recipes (`inn3d train --preset`), and a stage-2 run that ends in an exported
//! model directory.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::finetune::FinetuneSpec;
use super::head::{HeadReport, HeadSpec, HeadTrainer};
use super::interpreter::{InterpreterReport, InterpreterSpec, InterpreterTrainer};
use super::joined_model::{JoinedEstimator, check_heatmaps, write_joined_model};
use super::keypoints::{KeypointReport, KeypointSpec, KeypointTrainer};
use crate::contract::{KEYPOINTS_FILE, MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result};
use crate::export::heatmap_head::{BACKBONE_NORMALIZATION, backbone_keypoints_onnx};
use crate::export::keypoint_net::CNN_NORMALIZATION;
use crate::export::{ModelExport, keypoint_net_onnx};
use crate::nn::{Interpreter, NetworkConfig, cpu_training_device};
use crate::render::{RenderChanges, RenderConfig};
use crate::skeleton::Skeleton;
use crate::synth::SynthConfig;

/// `smoke`: a couple of minutes on a laptop, for CI; `full`: what the README's numbers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Smoke,
    Full,
}

impl std::str::FromStr for Preset {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Preset> {
        match s {
            "smoke" => Ok(Preset::Smoke),
            "full" => Ok(Preset::Full),
            other => Err(ModelError::InvalidConfig(format!("preset {other:?}: expected smoke or full"))),
        }
    }
}

/// Overrides of a preset from the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub steps: Option<u64>,
    pub train_set: Option<u64>,
    pub seed: Option<u64>,
    pub checkpoint_every: Option<u64>,
    /// A network/training config instead of `model/configs/<category>.toml`.
    pub network: Option<NetworkConfig>,
    /// Stage 1: start from this model directory's (or file's) `keypoints.onnx`.
    pub init_estimator: Option<std::path::PathBuf>,
    /// Changes to the preset's training renders of stages 1 and 3.
    pub render: RenderChanges,
    /// Adam's peak learning rate (default: the config's, for stage 3 the preset's).
    pub learning_rate: Option<f64>,
    /// Stage 3 on labels: weight of the synthetic batch's 3D loss, and the labels' jitter (px).
    pub synthetic_weight: Option<f64>,
    pub label_jitter: Option<f64>,
    /// Stage 1 on the backbone: fine-tune its blocks from this index on, and start the head
    /// from this earlier run.
    pub tune_from: Option<usize>,
    pub init_head: Option<std::path::PathBuf>,
    /// Stage 1 on the backbone: the crop (width, height) the backbone sees instead of the
    /// config's `keypoints.input_size` (a crop-size study), and the held-out renders validated on.
    pub input_size: Option<[usize; 2]>,
    pub validation_samples: Option<usize>,
}

/// Stage-2 spec of a preset for a category (network from `model/configs/<category>.toml`).
pub fn interpreter_spec(category: &str, preset: Preset, o: &Overrides) -> Result<InterpreterSpec> {
    let mut network = network_config(category, o)?;
    if let Some(rate) = o.learning_rate {
        network.training.learning_rate = rate;
    }
    let (steps, train_set, checkpoint_every, validation_samples) = match preset {
        Preset::Smoke => (40, 2_000, 20, 64),
        Preset::Full => (24_000, 30_000, 500, 512),
    };
    if preset == Preset::Smoke {
        network.training.batch_size = network.training.batch_size.min(32);
    }
    Ok(InterpreterSpec {
        network,
        synth: SynthConfig::default(),
        steps: o.steps.unwrap_or(steps),
        train_set: Some(o.train_set.unwrap_or(train_set)),
        seed: o.seed.unwrap_or(7),
        checkpoint_every: o.checkpoint_every.unwrap_or(checkpoint_every),
        validation_samples,
    })
}

/// Trains (or resumes) into `run_dir` and exports the model into `run_dir/model`.
pub fn train_interpreter_and_export(
    spec: InterpreterSpec,
    run_dir: &Path,
    command: &str,
    show_progress: bool,
) -> Result<(Interpreter, InterpreterReport, ModelJson)> {
    let skeleton = Skeleton::builtin(&spec.network.category)?;
    let mut trainer = InterpreterTrainer::new(spec, skeleton.clone(), run_dir)?;
    trainer.show_progress = show_progress;
    let (model, report) = trainer.run(&cpu_training_device())?;
    let training = serde_json::json!({
        "stage": "interpreter (stage 2: synthetic heatmaps)",
        "command": command,
        "seed": report.spec.seed,
        "steps": report.steps_done,
        "batch_size": report.spec.network.training.batch_size,
        "train_set": report.spec.train_set,
        "data": "model::synth, perspective, 1% keypoint perturbation, salt-and-pepper U[0, salt_pepper_max]",
        "network": report.spec.network,
        "wall_time_s": report.wall_time_s,
        "final_train_loss": report.final_train_loss,
        "final_validation_loss": report.final_validation_loss,
        "parameters": report.parameters,
    });
    let export = ModelExport {
        skeleton: &skeleton,
        network: &report.spec.network,
        interpreter: &model,
        keypoint_net: None,
        heatmap_sigma: report.spec.synth.heatmap_sigma,
        training,
        metrics: serde_json::Value::Null,
    };
    let json = export.write(&run_dir.join("model"))?;
    Ok((model, report, json))
}

/// Stage-1 spec of a preset for a category (network from `model/configs/<category>.toml`; a
/// config with `warm_start_from` starts a `full` run from that category's shipped estimator).
pub fn keypoint_spec(category: &str, preset: Preset, o: &Overrides) -> Result<KeypointSpec> {
    let network = network_config(category, o)?;
    let init_estimator = match (&o.init_estimator, &network.keypoints.warm_start_from, preset) {
        (Some(path), _, _) => Some(keypoints_file(path)),
        (None, Some(from), Preset::Full) => Some(Path::new("models").join(from).join(KEYPOINTS_FILE)),
        _ => None,
    };
    // Warm-started, the sofa's validation PCK@0.1 was 71.7 % at 500 steps and 73.1 % at 800.
    let full_steps = if init_estimator.is_some() { 800 } else { 3_000 };
    let (steps, batch_size, train_set, checkpoint_every, validation_samples) = match preset {
        Preset::Smoke => (30, 8, 2_000, 15, 32),
        Preset::Full => (full_steps, 16, 60_000, 250, 256),
    };
    Ok(KeypointSpec {
        learning_rate: o.learning_rate.unwrap_or(network.training.learning_rate),
        render: training_renders(&network, preset, o)?,
        network,
        synth: SynthConfig::default(),
        steps: o.steps.unwrap_or(steps),
        batch_size,
        train_set: Some(o.train_set.unwrap_or(train_set)),
        seed: o.seed.unwrap_or(11),
        checkpoint_every: o.checkpoint_every.unwrap_or(checkpoint_every),
        validation_samples,
        init_estimator,
    })
}

/// Stage-1 spec on the pretrained backbone (`train --stage keypoints --backbone PATH`): the
/// heatmap head trained on the frozen backbone's cached features of `train_set` renders.
pub fn head_spec(category: &str, preset: Preset, o: &Overrides, backbone: &Path) -> Result<HeadSpec> {
    let mut network = network_config(category, o)?;
    if let Some(size) = o.input_size {
        network.keypoints.input_size = size;
    }
    let [w, h] = network.keypoints.input_size;
    if w == 0 || h == 0 || !w.is_multiple_of(4) || !h.is_multiple_of(4) {
        return Err(ModelError::InvalidConfig(format!(
            "the backbone's input {w}x{h} must be a positive multiple of 4 on both sides (the heatmaps are its stride-4 grid)"
        )));
    }
    let (steps, batch_size, train_set, checkpoint_every, validation_samples) = match preset {
        Preset::Smoke => (6, 8, 24, 3, 16),
        Preset::Full => (3_000, 32, 16_000, 250, 256),
    };
    // The head writes the backbone's stride-4 grid, and the labels' heatmaps are drawn on it
    // (at 120x160 the 30x40 grid that the interpreters read).
    let grid = [w / 4, h / 4];
    Ok(HeadSpec {
        head: network.keypoints.head.unwrap_or_default(),
        learning_rate: o.learning_rate.unwrap_or(network.training.learning_rate),
        render: training_renders(&network, preset, o)?,
        network,
        backbone: backbone.to_path_buf(),
        synth: SynthConfig { heatmap_size: Some(grid), ..SynthConfig::default() },
        steps: o.steps.unwrap_or(steps),
        batch_size,
        train_set: o.train_set.unwrap_or(train_set),
        seed: o.seed.unwrap_or(11),
        checkpoint_every: o.checkpoint_every.unwrap_or(checkpoint_every),
        validation_samples: o.validation_samples.unwrap_or(validation_samples),
        tune_from: o.tune_from,
        init_head: o.init_head.clone(),
    })
}

/// Trains the heatmap head on the backbone (or resumes) into `run_dir` and joins it to no
/// interpreter: `run_dir` gets the checkpoint, metrics and `training.json` with the validation
/// PCK (a crop-size study, whose other grids no interpreter reads).
pub fn train_head(spec: HeadSpec, run_dir: &Path, show_progress: bool) -> Result<HeadReport> {
    let skeleton = Skeleton::builtin(&spec.network.category)?;
    let mut trainer = HeadTrainer::new(spec, skeleton, run_dir)?;
    trainer.show_progress = show_progress;
    let (_, report) = trainer.run(&cpu_training_device())?;
    Ok(report)
}

/// Trains the heatmap head on the backbone (or resumes) into `run_dir`, then writes
/// `run_dir/model`: the interpreter model directory `interpreter_dir` with the backbone's
/// `keypoints.onnx` added to it.
pub fn train_head_and_export(
    spec: HeadSpec,
    run_dir: &Path,
    interpreter_dir: &Path,
    command: &str,
    show_progress: bool,
) -> Result<(HeadReport, ModelJson)> {
    let skeleton = Skeleton::builtin(&spec.network.category)?;
    let json = model_json_of(interpreter_dir, &skeleton.category)?;
    let mut trainer = HeadTrainer::new(spec, skeleton, run_dir)?;
    let grid = trainer.geometry();
    check_heatmaps(&json, interpreter_dir, [grid.width, grid.height])?;
    trainer.show_progress = show_progress;
    let (model, report) = trainer.run(&cpu_training_device())?;
    let input_size = report.spec.network.keypoints.input_size;
    let backbone = model.tuned_backbone(trainer.backbone())?;
    let onnx = backbone_keypoints_onnx(&backbone, &model.head, input_size, trainer.skeleton().num_keypoints())?;
    let stage = match report.spec.tune_from {
        None => "keypoint estimator (stage 1: rendered images, heatmap L2): a fully convolutional head on the frozen, ImageNet-pretrained EfficientNet-Lite0".to_string(),
        Some(from) => format!(
            "keypoint estimator (stage 1: rendered images, heatmap L2): a fully convolutional head on the ImageNet-pretrained EfficientNet-Lite0, its blocks {from}..16 fine-tuned with the head"
        ),
    };
    // The run the head started from, as its own model directory recorded it.
    let init_head_training = report.spec.init_head.as_ref().and_then(|run| {
        let json = ModelJson::read(&run.join("model").join(crate::contract::MODEL_JSON)).ok()?;
        json.training.get("keypoints").cloned()
    });
    let record = serde_json::json!({
        "stage": stage,
        "init_head_training": init_head_training,
        "command": command,
        "backbone": trainer.backbone().provenance,
        "head": report.spec.head,
        "fine_tuned_blocks_from": report.spec.tune_from,
        "init_head": report.spec.init_head,
        "seed": report.spec.seed,
        "steps": report.steps_done,
        "batch_size": report.spec.batch_size,
        "train_set": report.spec.train_set,
        "data": RENDER_DATA,
        "render": report.spec.render,
        "feature_time_s": report.feature_time_s,
        "wall_time_s": report.wall_time_s,
        "final_train_loss": report.final_train_loss,
        "final_validation_loss": report.final_validation_loss,
        "final_validation_pck": report.final_validation_pck,
        "parameters": report.parameters,
    });
    let joined = JoinedEstimator { onnx, input_size, normalization: BACKBONE_NORMALIZATION, record };
    let json = write_joined_model(json, trainer.skeleton(), interpreter_dir, &run_dir.join("model"), joined)?;
    Ok((report, json))
}

/// `DIR/keypoints.onnx` for a model directory, the path itself for a file.
fn keypoints_file(path: &Path) -> std::path::PathBuf {
    if path.is_dir() { path.join(KEYPOINTS_FILE) } else { path.to_path_buf() }
}

/// Trains the keypoint estimator (or resumes) into `run_dir`, then writes `run_dir/model`: the
/// interpreter model directory `interpreter_dir` with `keypoints.onnx` added to it.
pub fn train_keypoints_and_export(
    spec: KeypointSpec,
    run_dir: &Path,
    interpreter_dir: &Path,
    command: &str,
    show_progress: bool,
) -> Result<(KeypointReport, ModelJson)> {
    let skeleton = Skeleton::builtin(&spec.network.category)?;
    let json = model_json_of(interpreter_dir, &skeleton.category)?;
    check_heatmaps(&json, interpreter_dir, spec.network.keypoints.heatmap_size())?;
    let mut trainer = KeypointTrainer::new(spec, skeleton, run_dir)?;
    trainer.show_progress = show_progress;
    let (model, report) = trainer.run(&cpu_training_device())?;
    let record = serde_json::json!({
        "stage": "keypoint estimator (stage 1: rendered images, heatmap L2)",
        "command": command,
        "seed": report.spec.seed,
        "steps": report.steps_done,
        "batch_size": report.spec.batch_size,
        "train_set": report.spec.train_set,
        "init_estimator": report.spec.init_estimator,
        "data": RENDER_DATA,
        "network": report.spec.network.keypoints,
        "render": report.spec.render,
        "wall_time_s": report.wall_time_s,
        "final_train_loss": report.final_train_loss,
        "final_validation_loss": report.final_validation_loss,
        "final_validation_pck": report.final_validation_pck,
        "parameters": report.parameters,
    });
    let joined = JoinedEstimator {
        onnx: keypoint_net_onnx(&model, &report.spec.network.keypoints),
        input_size: report.spec.network.keypoints.input_size,
        normalization: CNN_NORMALIZATION,
        record,
    };
    let json = write_joined_model(json, trainer.skeleton(), interpreter_dir, &run_dir.join("model"), joined)?;
    Ok((report, json))
}

/// What stage 1's training renders are, for the training record.
const RENDER_DATA: &str = "model::render: procedural solids from model::synth objects, randomised backgrounds, distractors, occluders, blur, gain, noise";

/// Stage-3 spec of a preset: fine-tune `from` (or, with `scratch`, train its interpreter anew)
/// through the projection layer on labelled renders, drawn as the category's stage 1 draws them.
pub fn finetune_spec(
    category: &str,
    from: &Path,
    scratch: bool,
    preset: Preset,
    o: &Overrides,
) -> Result<FinetuneSpec> {
    let network = network_config(category, o)?;
    model_json_of(from, category)?;
    let (steps, batch_size, train_images, validation_images, checkpoint_every) = match preset {
        Preset::Smoke => (20, 16, 64, 32, 10),
        // 40,000 labelled renders for 12,000 steps: on the chair, against 20,000 for 6,000, the
        // held-out reprojected PCK@0.1 went 68.1 -> 73.3 % (the smaller set overfits: training
        // loss 0.007 against validation 0.0135).
        Preset::Full => (12_000, 64, 40_000, 500, 500),
    };
    Ok(FinetuneSpec {
        from: from.to_path_buf(),
        scratch,
        steps: o.steps.unwrap_or(steps),
        batch_size,
        // Stage 3 and scratch both at stage 2's rate unless the config says otherwise: at a
        // tenth of it, every category fine-tuned worse than at it (README).
        learning_rate: o.learning_rate.unwrap_or(match scratch {
            true => network.training.learning_rate,
            false => network.training.finetune_learning_rate.unwrap_or(network.training.learning_rate),
        }),
        train_images: o.train_set.map_or(train_images, |n| n as usize),
        validation_images,
        seed: o.seed.unwrap_or(13),
        checkpoint_every: o.checkpoint_every.unwrap_or(checkpoint_every),
        render: training_renders(&network, preset, o)?,
    })
}

/// Stage 3 on real labels (`train --stage labels`) of a preset, from the model directory `from`.
pub fn labels_spec(
    category: &str,
    from: &Path,
    files: [&Path; 2],
    box_rule: crate::lift::BoxRule,
    preset: Preset,
    o: &Overrides,
) -> Result<super::LabelsSpec> {
    let network = network_config(category, o)?;
    model_json_of(from, category)?;
    // Chair, Keypoint-5 labels (docs/results/keypoint5_lift.md): validation PCK flattens after
    // ~1,000 steps (2 min here); synthetic weight 0.01 kept the 3D prior (stage-2 loss back to
    // ~3 from 21) and scored best on renders lifted from true keypoints against 0.002 and 0.05;
    // label jitter 0 / 4 / 8 px: best validation PCK 98.64 / 98.66 / 98.66 %, renders lifted
    // from true keypoints 77.3 / 79.3 / 80.1 % (docs/results/keypoint5_lift.md).
    let (steps, batch_size, checkpoint_every) = match preset {
        Preset::Smoke => (6, 8, 3),
        Preset::Full => (1_500, 64, 100),
    };
    Ok(super::LabelsSpec {
        from: from.to_path_buf(),
        train_labels: files[0].to_path_buf(),
        validation_labels: files[1].to_path_buf(),
        box_rule,
        steps: o.steps.unwrap_or(steps),
        batch_size,
        synthetic_batch_size: batch_size,
        synthetic_weight: o.synthetic_weight.unwrap_or(0.01),
        learning_rate: o
            .learning_rate
            .unwrap_or(network.training.finetune_learning_rate.unwrap_or(network.training.learning_rate)),
        label_jitter: o.label_jitter.unwrap_or(4.0),
        seed: o.seed.unwrap_or(17),
        checkpoint_every: o.checkpoint_every.unwrap_or(checkpoint_every),
    })
}

/// The training renders of stages 1 and 3: a `full` preset's are the category config's
/// `[renders]`, a smoke run's the default ones; then the command line's changes.
fn training_renders(network: &NetworkConfig, preset: Preset, o: &Overrides) -> Result<RenderConfig> {
    let preset_renders = match preset {
        Preset::Full => network.renders.apply(RenderConfig::default())?,
        Preset::Smoke => RenderConfig::default(),
    };
    o.render.apply(preset_renders)
}

/// The model.json of the model directory `dir`, refused when it holds another category.
fn model_json_of(dir: &Path, category: &str) -> Result<ModelJson> {
    let json = ModelJson::read(&dir.join(MODEL_JSON))?;
    if json.category != category {
        return Err(ModelError::InvalidConfig(format!(
            "{} holds a {} model, not {category}",
            dir.display(),
            json.category
        )));
    }
    Ok(json)
}

fn network_config(category: &str, o: &Overrides) -> Result<NetworkConfig> {
    match &o.network {
        Some(n) if n.category != category => {
            Err(ModelError::InvalidConfig(format!("config is for {}, not {category}", n.category)))
        }
        Some(n) => Ok(n.clone()),
        None => NetworkConfig::builtin(category),
    }
}
