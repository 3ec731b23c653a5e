//! `inn3d train`: the three stages, the scratch ablation and stage 3 on real labels.

use anyhow::{Result, bail};
use clap::Args;
use inn3d_model::lift::BoxRule;
use inn3d_model::nn::NetworkConfig;
use inn3d_model::train::{self, Overrides, Preset};
use std::path::PathBuf;

use super::args::{RenderArgs, command_line};

/// A training stage (`inn3d train --stage`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Stage {
    /// Stage 1: the keypoint estimator on rendered images (`--backbone`: the head on the
    /// pretrained backbone).
    Keypoints,
    /// Stage 2: the interpreter on synthetic heatmaps.
    Interpreter,
    /// Stage 3: the interpreter through the projection layer on 2D labels of renders.
    Finetune,
    /// The paper's ablation: stage 3 from a random interpreter.
    Scratch,
    /// Stage 3 of the interpreter for labels on real 2D labels (--labels, --validation-labels).
    Labels,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use clap::ValueEnum;
        f.write_str(self.to_possible_value().expect("no skipped variants").get_name())
    }
}

#[derive(Args, Clone)]
pub struct TrainArgs {
    /// Optimisation steps (default: the preset's).
    #[arg(long)]
    steps: Option<u64>,
    /// Distinct synthetic training objects (default: the preset's).
    #[arg(long)]
    train: Option<u64>,
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Network and training config TOML (default: model/configs/<category>.toml, built in).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Stage 1: start from another model directory's keypoint estimator (e.g. models/chair for a
    /// new category): its convolution trunk, and the head layers whose shapes match.
    #[arg(long)]
    init_estimator: Option<PathBuf>,
    /// Stage 1 on the pretrained backbone: a fully convolutional heatmap head on the frozen
    /// EfficientNet-Lite0 of these weights (`scripts/fetch-backbone`; bare flag: its default path).
    #[arg(long, num_args = 0..=1, default_missing_value = inn3d_model::backbone::DEFAULT_WEIGHTS, value_name = "WEIGHTS")]
    backbone: Option<PathBuf>,
    /// Stage 1 on the backbone: fine-tune the backbone's blocks from this index on (of 0..16;
    /// 8: the last three stages, strides 16 and 32) together with the head.
    #[arg(long, requires = "backbone")]
    tune_from: Option<usize>,
    /// Stage 1 on the backbone: start the head from an earlier `--backbone` run's checkpoint
    /// (its run directory).
    #[arg(long, requires = "backbone")]
    init_head: Option<PathBuf>,
    /// Stage 1 on the backbone: the crop WxH the backbone sees (default: the config's
    /// `keypoints.input_size`); the heatmaps are its quarter.
    #[arg(long, requires = "backbone", value_parser = super::args::parse_size, value_name = "WxH")]
    input_size: Option<[usize; 2]>,
    /// Stage 1 on the backbone: train and validate the head without joining an interpreter (no
    /// `OUT/model`; the validation PCK is in `OUT/training.json`). For crop sizes whose heatmap
    /// grid no interpreter reads.
    #[arg(long, requires = "backbone")]
    head_only: bool,
    /// Stage 1 on the backbone: held-out renders validated on (default: the preset's).
    #[arg(long, requires = "backbone")]
    validation: Option<usize>,
    /// Adam's peak learning rate (default: the config's `training.learning_rate`, for stage 3
    /// its `training.finetune_learning_rate` when set).
    #[arg(long)]
    learning_rate: Option<f64>,
    /// Stage `labels`: COCO keypoint files of real 2D labels to train on and to select on.
    #[arg(long, requires = "validation_labels")]
    labels: Option<PathBuf>,
    #[arg(long, requires = "labels")]
    validation_labels: Option<PathBuf>,
    /// Stage `labels`: what the files' boxes are (tight, loose, keypoints; see `inn3d lift --box`).
    #[arg(long = "box", default_value = "loose")]
    box_rule: BoxRule,
    /// Stage `labels`: weight of the synthetic 3D-supervised batch beside the labels (default 0.01).
    #[arg(long)]
    synthetic_weight: Option<f64>,
    /// Stage `labels`: deviation in plane pixels of the noise the labels' heatmaps are drawn with
    /// (default 4).
    #[arg(long)]
    label_jitter: Option<f64>,
    /// How the training renders of stages 1 and 3 are drawn.
    #[command(flatten)]
    render: RenderArgs,
}

impl TrainArgs {
    fn overrides(&self) -> Result<Overrides> {
        let network = self.config.as_deref().map(NetworkConfig::from_file).transpose()?;
        Ok(Overrides {
            steps: self.steps,
            train_set: self.train,
            seed: self.seed,
            checkpoint_every: self.checkpoint_every,
            network,
            init_estimator: self.init_estimator.clone(),
            render: self.render.changes(),
            learning_rate: self.learning_rate,
            synthetic_weight: self.synthetic_weight,
            label_jitter: self.label_jitter,
            tune_from: self.tune_from,
            init_head: self.init_head.clone(),
            input_size: self.input_size,
            validation_samples: self.validation,
        })
    }
}

#[derive(Args)]
pub struct TrainCommand {
    #[arg(long)]
    category: String,
    /// Which stage.
    #[arg(long, value_enum, default_value_t = Stage::Interpreter)]
    stage: Stage,
    /// Stage 1: the model directory whose interpreter the keypoint estimator joins; stage 3 and
    /// scratch: the model directory fine-tuned (default models/<category>).
    #[arg(long, alias = "from")]
    interpreter: Option<PathBuf>,
    /// `smoke` (seconds, for CI) or `full` (the README's numbers).
    #[arg(long, default_value = "full")]
    preset: Preset,
    /// Run directory (default: runs/<category>-<stage>-<preset>).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    overrides: TrainArgs,
}

impl TrainCommand {
    pub fn run(self) -> Result<()> {
        let TrainCommand { category, stage, preset, out, interpreter, overrides } = self;
        let preset_name = format!("{preset:?}").to_lowercase();
        let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/{category}-{stage}-{preset_name}")));
        match stage {
            Stage::Interpreter => {
                let spec = train::interpreter_spec(&category, preset, &overrides.overrides()?)?;
                let (_, report, _) = train::train_interpreter_and_export(spec, &out, &command_line(), true)?;
                println!(
                    "trained {category} interpreter: {} steps in {:.0} s, train loss {:.4}, validation loss {:.4}; model in {}",
                    report.steps_done,
                    report.wall_time_s,
                    report.final_train_loss,
                    report.final_validation_loss,
                    out.join("model").display()
                );
            }
            Stage::Keypoints if overrides.backbone.is_some() => {
                let backbone = overrides.backbone.as_deref().expect("checked");
                let spec = train::head_spec(&category, preset, &overrides.overrides()?, backbone)?;
                let [w, h] = spec.network.keypoints.input_size;
                // `--head-only`: a crop whose grid no interpreter reads; only the run's report.
                let (report, written) = if overrides.head_only {
                    let report = train::train_head(spec, &out, true)?;
                    (report, format!("not joined to an interpreter, report in {}", out.join("training.json").display()))
                } else {
                    let interpreter = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                    let (report, _) = train::train_head_and_export(spec, &out, &interpreter, &command_line(), true)?;
                    (report, format!("model in {}", out.join("model").display()))
                };
                println!(
                    "trained {category} heatmap head on the backbone at {w}x{h}: {} steps in {:.0} s ({:.0} s of features), train loss {:.5}, validation loss {:.5}, validation PCK@0.1 {:.1} %; {written}",
                    report.steps_done,
                    report.wall_time_s,
                    report.feature_time_s,
                    report.final_train_loss,
                    report.final_validation_loss,
                    100.0 * report.final_validation_pck,
                );
            }
            Stage::Keypoints => {
                let spec = train::keypoint_spec(&category, preset, &overrides.overrides()?)?;
                let interpreter = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                let (report, _) = train::train_keypoints_and_export(spec, &out, &interpreter, &command_line(), true)?;
                println!(
                    "trained {category} keypoint estimator: {} steps in {:.0} s, train loss {:.5}, validation loss {:.5}, validation PCK@0.1 {:.1} %; model in {}",
                    report.steps_done,
                    report.wall_time_s,
                    report.final_train_loss,
                    report.final_validation_loss,
                    100.0 * report.final_validation_pck,
                    out.join("model").display()
                );
            }
            Stage::Finetune | Stage::Scratch => {
                let from = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                let spec =
                    train::finetune_spec(&category, &from, stage == Stage::Scratch, preset, &overrides.overrides()?)?;
                let (report, _) = train::finetune_and_export(spec, &out, &command_line(), true)?;
                println!(
                    "{stage} {category}: {} steps in {:.0} s, validation loss {:.5}, reprojected PCK@0.1 {:.1} % -> {:.1} %; model in {}",
                    report.steps_done,
                    report.wall_time_s,
                    report.final_validation_loss,
                    100.0 * report.initial_validation_pck,
                    100.0 * report.final_validation_pck,
                    out.join("model").display()
                );
            }
            Stage::Labels => {
                let from = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                let (Some(labels), Some(validation)) = (&overrides.labels, &overrides.validation_labels) else {
                    bail!("stage labels needs --labels TRAIN.json --validation-labels VAL.json (COCO keypoint files)");
                };
                let files = [labels.as_path(), validation.as_path()];
                let o = overrides.overrides()?;
                let spec = train::labels_spec(&category, &from, files, overrides.box_rule, preset, &o)?;
                let (report, _) = train::train_labels_and_export(spec, &out, &command_line(), true)?;
                println!(
                    "labels {category}: {} steps in {:.0} s on {} annotations, validation reprojected PCK@0.1 {:.1} % -> best {:.1} % (step {}); model in {}",
                    report.steps_done,
                    report.wall_time_s,
                    report.train_annotations,
                    100.0 * report.initial_validation_pck,
                    100.0 * report.best_validation_pck,
                    report.best_step,
                    out.join("model").display()
                );
            }
        }
        Ok(())
    }
}
