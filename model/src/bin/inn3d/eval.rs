//! `inn3d eval`: Zhou-perp on synthetic heatmaps, the held-out rendered test set, the paper's synthetic comparison.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use inn3d_model::baseline::BaselineConfig;
use inn3d_model::contract::{INTERPRETER_FILE, MODEL_JSON, ModelJson};
use inn3d_model::eval;
use inn3d_model::eval::synthetic::{self, Comparison};
use inn3d_model::infer::{self, Backend};
use inn3d_model::predict::Inference;
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::{Generator, SynthConfig};
use inn3d_model::train::{self, Overrides, Preset};
use std::path::PathBuf;

use super::args::{EstimatorArgs, RefineArgs, RenderArgs, SynthArgs, command_line, parse_rename, progress};

#[derive(Subcommand)]
pub enum EvalCommand {
    /// Zhou-perp on synthetic heatmaps at several noise levels: 3D RMSE, azimuth error, ms per sample.
    Baseline(BaselineCommand),
    /// The held-out rendered test set: the model's estimator on renders of an unused seed, its
    /// heatmaps lifted by its interpreter, Zhou-perp and any --also models; the paper's IKEA table.
    Rendered(RenderedCommand),
    /// The paper's comparison: the 3D interpreter (trained here, or loaded with --model) against
    /// Zhou-perp on the same noisy perspective heatmaps.
    Synthetic(SyntheticCommand),
}

impl EvalCommand {
    pub fn run(self) -> Result<()> {
        match self {
            EvalCommand::Baseline(c) => c.run(),
            EvalCommand::Rendered(c) => c.run(),
            EvalCommand::Synthetic(c) => c.run(),
        }
    }
}

#[derive(Args)]
pub struct BaselineCommand {
    #[arg(long)]
    category: String,
    #[arg(long, default_value_t = 1000)]
    count: usize,
    /// Comma-separated salt-and-pepper levels.
    #[arg(long, value_delimiter = ',', default_value = "0,0.05,0.1,0.2")]
    noise: Vec<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: Option<PathBuf>,
    #[command(flatten)]
    synth: SynthArgs,
    /// Stop at the weak-perspective solution (no perspective refinement).
    #[arg(long)]
    no_refine: bool,
    /// Weight of the ridge prior on the shape coefficients (0 = none; default 0.1 for heatmaps).
    #[arg(long)]
    shape_prior: Option<f64>,
    /// Deviation in cells of the matched filter before argmax (0 = the paper's plain argmax).
    #[arg(long)]
    matched_filter: Option<f64>,
}

impl BaselineCommand {
    pub fn run(self) -> Result<()> {
        let BaselineCommand { category, count, noise, seed, json, synth, no_refine, shape_prior, matched_filter } =
            self;
        let s = Skeleton::builtin(&category)?;
        let mut cfg = BaselineConfig::for_heatmaps();
        if let Some(v) = shape_prior {
            cfg.shape_prior = v;
        }
        if let Some(v) = matched_filter {
            cfg.matched_filter_sigma = v;
        }
        if no_refine {
            cfg.lm_iterations = 0;
        }
        let bar = progress((count * noise.len()) as u64, "baseline");
        let baseline = eval::Baseline { skeleton: &s, config: &cfg };
        let rows = baseline.table(&synth.config(0.0), seed, count, &noise, &|| bar.inc(1))?;
        bar.finish_and_clear();
        print!("{}", eval::format_baseline_table(&category, &rows));
        if let Some(j) = json {
            let report = serde_json::json!({
                "category": category, "seed": seed, "count": count,
                "synth": synth.config(0.0), "baseline": cfg, "rows": rows,
                "rmse_thresholds": "0..0.5 of the diagonal, 101 points",
            });
            std::fs::write(&j, serde_json::to_string_pretty(&report)?)
                .with_context(|| format!("writing {}", j.display()))?;
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct RenderedCommand {
    #[arg(long)]
    model: PathBuf,
    /// A further row, NAME=MODEL_DIR (e.g. "3D-INN without fine-tuning=runs/…/model"); repeatable.
    #[arg(long, value_parser = parse_rename)]
    also: Vec<(String, String)>,
    #[arg(long, default_value_t = 300)]
    count: usize,
    #[arg(long, default_value_t = inn3d_model::eval::rendered::TEST_SEED)]
    seed: u64,
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// Every estimator's heatmaps averaged with those of the mirrored crop (twice its time).
    #[arg(long)]
    mirror_averaging: bool,
    #[command(flatten)]
    estimator: EstimatorArgs,
    /// Settings of the main model's "3D-INN + refinement" row.
    #[command(flatten)]
    refinement: RefineArgs,
    /// Write the evaluation as JSON (with the azimuth confusion of the model's rows), STEM_confusion.png
    /// (the 3D-INN row's), and STEM_recall.png (RMSE–recall) and STEM_azimuth.png
    /// (azimuth-error recall) next to it.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Store the table as `metrics.rendered_test_set` of the model directory's model.json
    /// (`metrics.rendered_test_meshes` with --meshes).
    #[arg(long)]
    record_metrics: bool,
    #[command(flatten)]
    render: RenderArgs,
}

impl RenderedCommand {
    pub fn run(self) -> Result<()> {
        let RenderedCommand {
            model,
            also,
            count,
            seed,
            backend,
            mirror_averaging,
            estimator,
            refinement,
            json,
            record_metrics,
            render,
        } = self;
        let others: Vec<(String, PathBuf)> = also.into_iter().map(|(n, d)| (n, PathBuf::from(d))).collect();
        let bar = progress(count as u64, "rendered test set");
        let render = render.config()?;
        let inference = Inference {
            backend,
            int8_estimator: estimator.mode(),
            mirror_averaging,
            refinement: Some(refinement.refinement()),
            view_hypotheses: None,
        };
        let renders = eval::rendered::TestRenders { count, seed, render: &render };
        let evaluation = eval::rendered::evaluate(&model, &others, &renders, inference, &|n| bar.inc(n))?;
        bar.finish_and_clear();
        print!("{}", eval::rendered::format_table(&evaluation));
        let report = serde_json::json!({ "command": command_line(), "evaluation": evaluation });
        if record_metrics {
            let path = model.join(MODEL_JSON);
            let mut contract = ModelJson::read(&path)?;
            if !contract.metrics.is_object() {
                contract.metrics = serde_json::json!({});
            }
            // Renders of held-out meshes are their own table, beside the stick-figure one.
            let key = if render.meshes.is_some() { "rendered_test_meshes" } else { "rendered_test_set" };
            contract.metrics[key] = report.clone();
            contract.write(&path)?;
        }
        if let Some(j) = json {
            std::fs::write(&j, serde_json::to_string_pretty(&report)?)
                .with_context(|| format!("writing {}", j.display()))?;
            let png = |suffix: &str| PathBuf::from(format!("{}_{suffix}.png", j.with_extension("").display()));
            eval::rendered::write_recall_plots(&evaluation, &png("recall"), &png("azimuth"))?;
            if let Some(confusion) = evaluation.azimuth_confusion.first() {
                confusion.write_png(&png("confusion"))?;
            }
        }
        for confusion in &evaluation.azimuth_confusion {
            print!("\n{}", confusion.format_table());
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct SyntheticCommand {
    #[arg(long)]
    category: String,
    /// Distinct synthetic objects to train the interpreter on (when it is trained here).
    #[arg(long, default_value_t = 30_000)]
    train: u64,
    /// Test samples per noise level.
    #[arg(long, default_value_t = 1000)]
    test: usize,
    #[arg(long, value_delimiter = ',', default_value = "0,0.05,0.1,0.2,0.3")]
    noise: Vec<f64>,
    /// An exported model directory to evaluate instead of training one.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Training preset when training here.
    #[arg(long, default_value = "full")]
    preset: Preset,
    /// Training steps (default: the preset's).
    #[arg(long)]
    steps: Option<u64>,
    /// Inference backend: ort, tract or auto.
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// Interpreter batch size at test time.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run directory for training (default: runs/synthetic-<category>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the comparison as JSON, and PLOT_rmse.png / PLOT_azimuth.png next to it.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Store the interpreter's rows as the `metrics` of the model directory's model.json.
    #[arg(long)]
    record_metrics: bool,
}

impl SyntheticCommand {
    pub fn run(self) -> Result<()> {
        let SyntheticCommand {
            category,
            train: train_set,
            test,
            noise,
            model,
            preset,
            steps,
            backend,
            batch,
            seed,
            out,
            json,
            record_metrics,
        } = self;
        let s = Skeleton::builtin(&category)?;
        let model_dir = match model {
            Some(dir) => dir,
            None => {
                let o = Overrides { steps, train_set: Some(train_set), ..Overrides::default() };
                let spec = train::interpreter_spec(&category, preset, &o)?;
                let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/synthetic-{category}")));
                train::train_interpreter_and_export(spec, &out, &command_line(), true)?;
                out.join("model")
            }
        };
        let contract = ModelJson::read(&model_dir.join(MODEL_JSON))?;
        if contract.category != category {
            bail!("{} is a {} model, not {category}", model_dir.display(), contract.category);
        }
        let mut graph = infer::load(&model_dir.join(INTERPRETER_FILE), backend, 0)?;
        let synth_config = SynthConfig::default();
        let baseline_cfg = BaselineConfig::for_heatmaps();
        let bar = progress((test * noise.len() * 2) as u64, "interpreter + baseline");
        let mut comparison = Comparison {
            category: category.clone(),
            test_seed: seed,
            interpreter_backend: graph.backend().to_string(),
            interpreter_batch: batch,
            interpreter: Vec::new(),
            baseline: Vec::new(),
        };
        let geometry = Generator::new(s.clone(), synth_config.clone(), seed)?.geometry();
        for &level in &noise {
            // Both methods on the very same samples.
            let samples = synthetic::test_samples(&s, &synth_config, seed, test, level)?;
            comparison.interpreter.push(synthetic::interpreter_row(&s, graph.as_mut(), &samples, level, batch)?);
            bar.inc(test as u64);
            let baseline = eval::Baseline { skeleton: &s, config: &baseline_cfg };
            let row = baseline.row(&geometry, &samples, level, test, &|| bar.inc(1));
            comparison.baseline.push(row);
        }
        bar.finish_and_clear();
        print!("{}", synthetic::format_comparison(&comparison));
        if record_metrics {
            let mut updated = contract.clone();
            updated.metrics = serde_json::json!({
                "synthetic_heatmaps": {
                    "command": command_line(),
                    "test_samples_per_level": test, "test_seed": seed,
                    "backend": comparison.interpreter_backend, "batch": batch,
                    "interpreter": comparison.interpreter, "zhou_perp": comparison.baseline,
                }
            });
            updated.write(&model_dir.join(MODEL_JSON))?;
        }
        if let Some(j) = json {
            let report = serde_json::json!({
                "command": command_line(), "model": model_dir, "training": contract.training,
                "synth": synth_config, "baseline": baseline_cfg, "comparison": comparison,
            });
            std::fs::write(&j, serde_json::to_string_pretty(&report)?)
                .with_context(|| format!("writing {}", j.display()))?;
            let stem = j.with_extension("");
            let png = |suffix: &str| PathBuf::from(format!("{}_{suffix}.png", stem.display()));
            synthetic::write_comparison_plots(&comparison, &png("rmse"), &png("azimuth"))?;
        }
        Ok(())
    }
}
