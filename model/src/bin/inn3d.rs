//! `inn3d`: the command line of the 3D-INN model core.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use inn3d_model::baseline::BaselineConfig;
use inn3d_model::eval::synthetic::{self, Comparison};
use inn3d_model::export::{INTERPRETER_FILE, MODEL_JSON, ModelJson};
use inn3d_model::infer::{self, Backend};
use inn3d_model::nn::NetworkConfig;
use inn3d_model::render::{self, RenderConfig, Renderer};
use inn3d_model::skeleton::{Skeleton, cad_cars, keypointnet, validation};
use inn3d_model::synth::{Generator, SynthConfig, SynthTensors, write_safetensors};
use inn3d_model::train::{self, Overrides, Preset};
use inn3d_model::{draw, eval};
use rayon::prelude::*;

#[derive(Parser)]
#[command(
    name = "inn3d",
    version,
    about = "3D Interpreter Networks: skeletons, synthetic data, baseline and evaluation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Draw a category's mean shape and each base's deformation from three viewpoints.
    Skeleton {
        #[arg(long)]
        category: String,
        #[arg(long)]
        out: PathBuf,
        /// Also write the skeleton in the canonical JSON form.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Generate synthetic 3D objects with keypoint heatmaps into a safetensors file.
    Synth {
        #[arg(long)]
        category: String,
        #[arg(long, default_value_t = 1000)]
        count: usize,
        /// Salt-and-pepper noise level on the heatmaps.
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        synth: SynthArgs,
    },
    /// Render training images (stage-1 data) and write a contact sheet with their keypoint labels.
    Render {
        #[arg(long)]
        category: String,
        #[arg(long, default_value_t = 16)]
        count: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Contact sheet PNG.
        #[arg(long)]
        out: PathBuf,
    },
    /// Evaluations.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Store a model directory's large weights as float16 (half the file size; the graphs still
    /// compute in float32) and say so in its model.json.
    Fp16 {
        #[arg(long)]
        model: PathBuf,
    },
    /// Build or check the skeleton assets.
    #[command(subcommand)]
    Assets(AssetsCommand),
    /// Train a network (resumes from OUT/checkpoint when it exists) and export it to OUT/model.
    Train {
        #[arg(long)]
        category: String,
        /// Which stage: `keypoints` (stage 1, rendered images) or `interpreter` (stage 2, synthetic heatmaps).
        #[arg(long, default_value = "interpreter")]
        stage: String,
        /// Stage 1: the model directory whose interpreter the keypoint estimator joins (default models/<category>).
        #[arg(long)]
        interpreter: Option<PathBuf>,
        /// `smoke` (seconds, for CI) or `full` (the README's numbers).
        #[arg(long, default_value = "full")]
        preset: Preset,
        /// Run directory (default: runs/<category>-<stage>-<preset>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        overrides: TrainArgs,
    },
}

#[derive(Args, Clone)]
struct TrainArgs {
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
        })
    }
}

#[derive(Subcommand)]
enum EvalCommand {
    /// Zhou-perp on synthetic heatmaps at several noise levels: 3D RMSE, azimuth error, ms per sample.
    Baseline {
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
    },
    /// The paper's comparison: the 3D interpreter (trained here, or loaded with --model) against
    /// Zhou-perp on the same noisy perspective heatmaps.
    Synthetic {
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
    },
}

#[derive(Subcommand)]
enum AssetsCommand {
    /// Learn the chair basis by PCA from KeypointNet's four-legged chairs and compare it with the paper's.
    KeypointnetPca {
        /// KeypointNet `annotations/chair.json` (default: the reduced copy shipped in model/assets).
        #[arg(long)]
        annotations: Option<PathBuf>,
        #[arg(long, default_value_t = 4)]
        deformations: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Report how well the car bases reconstruct the Occlusion-Net CAD cars (least squares, per keypoint).
    CheckCar {
        /// Path to Occlusion-Net's `pca_3d_cad.npy` (research use only; not shipped).
        #[arg(long)]
        cad: PathBuf,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Args, Clone)]
struct SynthArgs {
    /// Parallel projection (1/f = 0) instead of the category's focal range.
    #[arg(long)]
    weak: bool,
    /// Heatmap size WxH in cells (default: input size / 8).
    #[arg(long, value_parser = parse_size)]
    heatmap: Option<[usize; 2]>,
    /// Standard deviation of the 3D perturbation as a fraction of the diagonal.
    #[arg(long, default_value_t = 0.01)]
    perturbation: f64,
    /// Elevation range in degrees, LO,HI (default: the category's).
    #[arg(long, value_parser = parse_range_deg)]
    elevation: Option<[f64; 2]>,
    /// In-plane rotation range in degrees, LO,HI (default: the category's).
    #[arg(long, value_parser = parse_range_deg)]
    roll: Option<[f64; 2]>,
}

impl SynthArgs {
    fn config(&self, noise: f64) -> SynthConfig {
        SynthConfig {
            heatmap_size: self.heatmap,
            perturbation: self.perturbation,
            salt_pepper: noise,
            perspective: !self.weak,
            elevation: self.elevation,
            roll: self.roll,
            ..SynthConfig::default()
        }
    }
}

fn parse_size(s: &str) -> std::result::Result<[usize; 2], String> {
    let (w, h) = s.split_once('x').ok_or("expected WxH, e.g. 40x30")?;
    Ok([w.parse().map_err(|e| format!("{e}"))?, h.parse().map_err(|e| format!("{e}"))?])
}

fn parse_range_deg(s: &str) -> std::result::Result<[f64; 2], String> {
    let (a, b) = s.split_once(',').ok_or("expected LO,HI in degrees")?;
    let p = |v: &str| v.trim().parse::<f64>().map(f64::to_radians).map_err(|e| format!("{v:?}: {e}"));
    Ok([p(a)?, p(b)?])
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({per_sec}, ETA {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// The command as typed, with the program named `inn3d` wherever its binary lives.
fn command_line() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "inn3d".into();
    }
    args.join(" ")
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Fp16 { model } => {
            let json_path = model.join(MODEL_JSON);
            let mut json = ModelJson::read(&json_path)?;
            let files = std::iter::once(&json.graphs.interpreter).chain(&json.graphs.keypoints);
            for file in files.map(|g| g.file.clone()).collect::<Vec<_>>() {
                let path = model.join(&file);
                let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
                let (converted, report) = inn3d_model::export::fp16::weights_to_fp16(&bytes)?;
                std::fs::write(&path, converted).with_context(|| format!("writing {}", path.display()))?;
                let mb = |b: usize| b as f64 / 1e6;
                println!(
                    "{file}: {} tensors to float16, {:.2} MB -> {:.2} MB",
                    report.converted,
                    mb(report.bytes_before),
                    mb(report.bytes_after)
                );
            }
            json.weights = "float16".into();
            json.write(&json_path)?;
        }
        Command::Train { category, stage, preset, out, interpreter, overrides } => {
            let preset_name = format!("{preset:?}").to_lowercase();
            let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/{category}-{stage}-{preset_name}")));
            match stage.as_str() {
                "interpreter" => {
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
                "keypoints" => {
                    let spec = train::keypoint_spec(&category, preset, &overrides.overrides()?)?;
                    let interpreter = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                    let (report, _) =
                        train::train_keypoints_and_export(spec, &out, &interpreter, &command_line(), true)?;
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
                other => bail!("stage {other:?}: expected `keypoints` (stage 1) or `interpreter` (stage 2)"),
            }
        }
        Command::Eval(EvalCommand::Synthetic {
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
        }) => {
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
                let row = eval::baseline_row(&s, &geometry, &baseline_cfg, &samples, level, test, &|| bar.inc(1));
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
        }
        Command::Render { category, count, seed, out } => {
            let renderer =
                Renderer::new(Skeleton::builtin(&category)?, SynthConfig::default(), RenderConfig::default(), seed)?;
            let indices: Vec<u64> = (0..count as u64).collect();
            let samples = render::render_batch(&renderer, &indices)?;
            let tiles: Vec<_> =
                samples.iter().map(|s| (s.rgb.as_slice(), s.sample.keypoints_2d.clone(), s.visible.clone())).collect();
            let size = [samples[0].width as u32, samples[0].height as u32];
            draw::contact_sheet(&tiles, size, &renderer.skeleton().edges, 8, &out)?;
            let hidden: usize = samples.iter().map(|s| s.visible.iter().filter(|v| !**v).count()).sum();
            println!(
                "{count} {category} renders ({} x {}), {hidden} hidden keypoints -> {}",
                size[0],
                size[1],
                out.display()
            );
        }
        Command::Skeleton { category, out, json } => {
            let s = Skeleton::builtin(&category)?;
            draw::base_shape_figure(&s, &out)?;
            println!("{}: {} keypoints, {} bases -> {}", s.category, s.num_keypoints(), s.num_bases(), out.display());
            if let Some(j) = json {
                std::fs::write(&j, s.to_file().to_json()).with_context(|| format!("writing {}", j.display()))?;
            }
        }
        Command::Synth { category, count, noise, seed, out, synth } => {
            let s = Skeleton::builtin(&category)?;
            let config = synth.config(noise);
            let generator = Generator::new(s, config.clone(), seed)?;
            let bar = progress(count as u64, "synth");
            let samples = (0..count as u64)
                .into_par_iter()
                .map(|i| {
                    let r = generator.sample(i);
                    bar.inc(1);
                    r
                })
                .collect::<inn3d_model::Result<Vec<_>>>()?;
            bar.finish();
            let g = generator.geometry();
            let tensors = SynthTensors::from_samples(&category, seed, &config, [g.width, g.height], &samples);
            write_safetensors(&tensors, &out)?;
            println!("wrote {count} {category} samples ({}x{} heatmaps) to {}", g.width, g.height, out.display());
        }
        Command::Eval(EvalCommand::Baseline {
            category,
            count,
            noise,
            seed,
            json,
            synth,
            no_refine,
            shape_prior,
            matched_filter,
        }) => {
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
            let rows = eval::baseline_table(&s, &synth.config(0.0), &cfg, seed, count, &noise, &|| bar.inc(1))?;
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
        }
        Command::Assets(AssetsCommand::KeypointnetPca { annotations, deformations, out }) => {
            let text = match &annotations {
                Some(p) => std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
                None => keypointnet::CHAIRS_JSON.to_string(),
            };
            let (chairs, rejected) = keypointnet::read_chairs(&text)?;
            let splits = keypointnet::splits()?;
            let in_split = |ids: &[String]| -> Vec<keypointnet::AnnotatedChair> {
                chairs.iter().filter(|c| ids.contains(&c.model_id)).cloned().collect()
            };
            let (train, test) = (in_split(&splits.train), in_split(&splits.test));
            if train.is_empty() {
                bail!("no KeypointNet training chairs found");
            }
            let paper = Skeleton::builtin("chair")?;
            let learned = keypointnet::pca_chair(&train, deformations, &paper)?;
            std::fs::write(&out, learned.to_file().to_json()).with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{} chairs named ({} left out as ambiguous); PCA on {} train chairs -> {}",
                chairs.len(),
                rejected.len(),
                train.len(),
                out.display()
            );
            let test_shapes: Vec<_> = test.iter().map(|c| c.keypoints.clone()).collect();
            println!(
                "reconstruction of the {} KeypointNet test chairs (least squares, / diagonal):",
                test_shapes.len()
            );
            for s in [validation::mean_only(&paper), paper.clone(), learned] {
                print_report(&validation::reconstruction_report(&s, &test_shapes)?);
            }
        }
        Command::Assets(AssetsCommand::CheckCar { cad, json }) => {
            let car = Skeleton::builtin("car")?;
            let (cars, rejected) = cad_cars::read_occlusion_net(&cad, &car)?;
            println!("{} CAD cars named ({} left out as ambiguous)", cars.len(), rejected);
            let reports = [validation::mean_only(&car), car.clone()]
                .iter()
                .map(|s| validation::reconstruction_report(s, &cars))
                .collect::<inn3d_model::Result<Vec<_>>>()?;
            reports.iter().for_each(print_report);
            if let Some(j) = json {
                std::fs::write(&j, serde_json::to_string_pretty(&reports)?)?;
            }
        }
    }
    Ok(())
}

fn print_report(r: &validation::ReconstructionReport) {
    println!("  {:<28} mean RMSE {:.4}  median {:.4}  p95 {:.4}", r.skeleton, r.mean_rmse, r.median_rmse, r.p95_rmse);
    let per: Vec<String> = r.per_keypoint.iter().map(|(n, v)| format!("{n} {v:.3}")).collect();
    println!("    per keypoint: {}", per.join(", "));
}
