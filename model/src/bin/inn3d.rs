//! `inn3d`: the command line of the 3D-INN model core.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use inn3d_model::baseline::BaselineConfig;
use inn3d_model::coco::CocoFile;
use inn3d_model::eval::synthetic::{self, Comparison};
use inn3d_model::export::{INTERPRETER_FILE, MODEL_JSON, ModelJson};
use inn3d_model::image_objects::{self, ObjectReport};
use inn3d_model::infer::{self, Backend};
use inn3d_model::lift::{self, BoxRule, LiftOptions};
use inn3d_model::meshes::{self, MeshLibrary, MeshSplit};
use inn3d_model::nn::NetworkConfig;
use inn3d_model::predict::{Inference, Interpreter, Predictor};
use inn3d_model::refine::Refinement;
use inn3d_model::render::{self, RenderConfig, Renderer};
use inn3d_model::retrieve::{self, RetrieveBy};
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
// Parsed once per run: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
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
        /// Also write every render as IMAGES/NNNN.png with IMAGES/annotations.json: their labels in
        /// COCO keypoint format (and the 3D truth), for `inn3d predict`, `lift` and `retrieve`.
        #[arg(long)]
        images: Option<PathBuf>,
        #[command(flatten)]
        render: RenderArgs,
    },
    /// Evaluations.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Real furniture meshes for the renderer (`--meshes`).
    #[command(subcommand)]
    Meshes(MeshesCommand),
    /// Store a model directory's large weights as float16 (half the file size; the graphs still
    /// compute in float32) and say so in its model.json.
    Fp16 {
        #[arg(long)]
        model: PathBuf,
    },
    /// Run a model on an image: 2D keypoints, 3D skeleton, viewpoint. Writes OUT/<image>_overlay.png
    /// (keypoints and the projected wireframe), OUT/<image>_3d.png (the skeleton from other
    /// viewpoints) and OUT/<image>.json (2D, 3D, alpha, pose, 1/f).
    Predict {
        /// Model directory (models/<category>) with a keypoint estimator.
        #[arg(long)]
        model: PathBuf,
        /// PNG or JPEG.
        image: PathBuf,
        /// Object box X,Y,W,H in image pixels (top-left corner); repeat for several objects
        /// (default: the whole image is one object's crop).
        #[arg(long, value_parser = parse_box)]
        bbox: Vec<[f64; 4]>,
        /// Grow each box by this factor (default: 1 for the whole image; for given boxes, the margin
        /// that makes a box tight around the object frame it like the training crops).
        #[arg(long)]
        margin: Option<f64>,
        /// Output directory.
        #[arg(long, default_value = ".")]
        out: PathBuf,
        /// Inference backend: ort, tract or auto.
        #[arg(long, default_value = "auto")]
        backend: Backend,
        /// Average the estimator's heatmaps with those of the mirrored crop (twice its time).
        #[arg(long)]
        mirror_averaging: bool,
        /// Refine each object's parameters after the interpreter: a few Levenberg–Marquardt steps
        /// fitting its projection to the decoded keypoints, weighted by their scores.
        #[arg(long)]
        refine: bool,
    },
    /// Lift 2D keypoint labels in COCO keypoint format to 3D skeletons with a model's interpreter.
    Lift {
        /// Model directory (models/<category>); only its interpreter for labels is used.
        #[arg(long)]
        model: PathBuf,
        /// COCO keypoint annotations (categories with `keypoints` names, annotations with x,y,v triples and bbox).
        #[arg(long)]
        coco: PathBuf,
        /// Output JSON: per annotation 3D keypoints, parameters, reprojection error; a summary.
        #[arg(long)]
        json: PathBuf,
        /// Map a COCO keypoint name to a model name, COCO=MODEL (repeatable).
        #[arg(long, value_parser = parse_rename)]
        rename: Vec<(String, String)>,
        /// Lift only this COCO category id.
        #[arg(long)]
        category_id: Option<i64>,
        /// What the annotations' boxes are: `tight` (a detector's box around the object, COCO's
        /// convention: grown by the tight-box margin), `loose` (hand-drawn with room around the
        /// object, as Keypoint-5's), `keypoints` (ignore the box: the labels' own tight box).
        #[arg(long = "box", default_value = "tight")]
        box_rule: BoxRule,
        /// Grow each box by this factor instead of the box rule's margin.
        #[arg(long)]
        margin: Option<f64>,
        /// Report the interpreter's skeletons as they are, without the refinement after it (the
        /// summary's rows give both either way).
        #[arg(long)]
        no_refine: bool,
        #[command(flatten)]
        refinement: RefineArgs,
        /// Also write a figure of the first --sheet-count lifted annotations: labels and
        /// reprojection, then the 3D skeleton from two other viewpoints (depth flips show there).
        #[arg(long)]
        sheet: Option<PathBuf>,
        #[arg(long, default_value_t = 12)]
        sheet_count: usize,
        #[arg(long, default_value = "auto")]
        backend: Backend,
    },
    /// Rank the images of a folder by similarity to a query image in 3D structure or viewpoint (the
    /// paper's image retrieval) and write a contact sheet.
    Retrieve {
        #[arg(long)]
        model: PathBuf,
        /// `structure` (shape coefficients alpha) or `viewpoint` (rotation R).
        #[arg(long)]
        by: RetrieveBy,
        /// The query image (one object, the whole image as its crop).
        #[arg(long)]
        query: PathBuf,
        /// Folder of PNG/JPEG images to rank.
        dir: PathBuf,
        /// Results shown on the contact sheet.
        #[arg(long, default_value_t = 11)]
        top: usize,
        /// Contact sheet PNG: the query, then the results nearest first (bar: distance).
        #[arg(long, default_value = "retrieval.png")]
        sheet: PathBuf,
        /// The whole ranking as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        #[arg(long, default_value = "auto")]
        backend: Backend,
    },
    /// Build or check the skeleton assets.
    #[command(subcommand)]
    Assets(AssetsCommand),
    /// Train a network (resumes from OUT/checkpoint when it exists) and export it to OUT/model.
    Train {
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
    },
}

/// A training stage (`inn3d train --stage`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Stage {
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
    /// Stage 1: start from another model directory's keypoint estimator (e.g. models/chair for a
    /// new category): its convolution trunk, and the head layers whose shapes match.
    #[arg(long)]
    init_estimator: Option<PathBuf>,
    /// Stage 1 on the pretrained backbone: a fully convolutional heatmap head on the frozen
    /// EfficientNet-Lite0 of these weights (`scripts/fetch-backbone`; bare flag: its default path).
    #[arg(long, num_args = 0..=1, default_missing_value = inn3d_model::backbone::DEFAULT_WEIGHTS, value_name = "WEIGHTS")]
    backbone: Option<PathBuf>,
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

/// Settings of the refinement after the interpreter (default: `Refinement::default()`).
#[derive(Args, Clone)]
struct RefineArgs {
    /// Levenberg–Marquardt steps at most.
    #[arg(long)]
    refine_iterations: Option<usize>,
    /// Weight of the prior towards the interpreter's answer (px² per squared deviation).
    #[arg(long)]
    refine_prior_weight: Option<f64>,
    /// Let the parameters leave the category's ranges.
    #[arg(long)]
    refine_unbounded: bool,
}

impl RefineArgs {
    fn refinement(&self) -> Refinement {
        let d = Refinement::default();
        Refinement {
            iterations: self.refine_iterations.unwrap_or(d.iterations),
            prior_weight: self.refine_prior_weight.unwrap_or(d.prior_weight),
            bounded: !self.refine_unbounded,
            ..d
        }
    }
}

/// How renders are drawn (`render`, `train` stages 1 and 3, `eval rendered`): changes to the
/// default renders (stick figures, exact crops: what every estimator but the mesh-trained ones
/// saw), or for `train --preset full` to the category config's `[renders]`.
#[derive(Args, Clone)]
struct RenderArgs {
    /// Probability of solid panels (seat, back, table top, car body) between the keypoints.
    #[arg(long)]
    panels: Option<f64>,
    /// Crops like a detector's boxes: objects shifted, scaled, some cut at the frame
    /// (`--detector-boxes false` turns off what a category config's `[renders]` turned on).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    detector_boxes: Option<bool>,
    /// A mesh library (`inn3d meshes import`): real furniture meshes in place of the stick figure.
    #[arg(long)]
    meshes: Option<PathBuf>,
    /// Which of the library's meshes: train (default), or the held-out test meshes.
    #[arg(long)]
    mesh_split: Option<MeshSplit>,
    /// Probability that a render is one of the meshes (default 1 with --meshes; 0: none).
    #[arg(long)]
    mesh_probability: Option<f64>,
    /// A folder of real photos (PNG/JPEG) drawn behind the objects (`scripts/fetch-backgrounds`);
    /// a folder that is missing or holds none falls back to procedural backgrounds, with a warning.
    #[arg(long)]
    background_photos: Option<PathBuf>,
    /// Probability that a render's background is one of the photos (default 0.5; 0: none).
    #[arg(long)]
    background_photo_probability: Option<f64>,
}

impl RenderArgs {
    fn changes(&self) -> render::RenderChanges {
        render::RenderChanges {
            panel_probability: self.panels,
            detector_boxes: self.detector_boxes,
            meshes: self.meshes.clone(),
            mesh_split: self.mesh_split,
            mesh_probability: self.mesh_probability,
            background_photos: self.background_photos.clone(),
            background_photo_probability: self.background_photo_probability,
        }
    }

    /// The default render config with these changes.
    fn config(&self) -> Result<RenderConfig> {
        Ok(self.changes().apply(RenderConfig::default())?)
    }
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
        })
    }
}

#[derive(Subcommand)]
enum MeshesCommand {
    /// Places keypoints on the tables, chairs, sofas and beds of unpacked Sweet Home 3D catalogues
    /// (`scripts/fetch-sweethome3d DIR`) and writes a mesh library (OUT/library.json, the OBJ/MTL
    /// files, a quarter of each category held out for the test set: model/assets/heldout_meshes.txt,
    /// else every fourth by id; refused meshes with why).
    Import {
        /// Directory holding the catalogues (each with PluginFurnitureCatalog.properties).
        #[arg(long, required_unless_present = "keypointnet")]
        sweethome3d: Option<PathBuf>,
        /// KeypointNet's annotations/chair.json: add the annotated ShapeNet chairs found under
        /// --shapenet (ShapeNetCore.v2: 03001627/<id>/models/model_normalized.obj).
        #[arg(long, requires = "shapenet")]
        keypointnet: Option<PathBuf>,
        #[arg(long, requires = "keypointnet")]
        shapenet: Option<PathBuf>,
        /// The library directory (created, or added to).
        #[arg(long)]
        out: PathBuf,
    },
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
    /// The held-out rendered test set: the model's estimator on renders of an unused seed, its
    /// heatmaps lifted by its interpreter, Zhou-perp and any --also models; the paper's IKEA table.
    Rendered {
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
        /// Settings of the main model's "3D-INN + refinement" row.
        #[command(flatten)]
        refinement: RefineArgs,
        /// Write the evaluation as JSON, and STEM_recall.png (RMSE–recall) and STEM_azimuth.png
        /// (azimuth-error recall) next to it.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Store the table as `metrics.rendered_test_set` of the model directory's model.json
        /// (`metrics.rendered_test_meshes` with --meshes).
        #[arg(long)]
        record_metrics: bool,
        #[command(flatten)]
        render: RenderArgs,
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

fn parse_box(s: &str) -> std::result::Result<[f64; 4], String> {
    let v: Vec<f64> =
        s.split(',').map(|t| t.trim().parse::<f64>().map_err(|e| format!("{t:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, w, h] if w > 0.0 && h > 0.0 => Ok([x, y, w, h]),
        [_, _, _, _] => Err("width and height must be positive".into()),
        _ => Err("expected X,Y,W,H (top-left corner, pixels)".into()),
    }
}

fn parse_rename(s: &str) -> std::result::Result<(String, String), String> {
    let (from, to) = s.split_once('=').ok_or("expected NAME=VALUE")?;
    Ok((from.trim().to_string(), to.trim().to_string()))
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
        Command::Predict { model, image, bbox, margin, out, backend, mirror_averaging, refine } => {
            let refinement = refine.then(Refinement::default);
            predict_image(&model, &image, &bbox, margin, &out, Inference { backend, mirror_averaging, refinement })?
        }
        Command::Lift {
            model,
            coco,
            json,
            rename,
            category_id,
            box_rule,
            margin,
            no_refine,
            refinement,
            sheet,
            sheet_count,
            backend,
        } => {
            let mut interpreter = Interpreter::load_for_labels(&model, backend, 0)?;
            let text = std::fs::read_to_string(&coco).with_context(|| format!("reading {}", coco.display()))?;
            let file = CocoFile::parse(&text, &coco.display().to_string())?;
            let options = LiftOptions {
                box_rule,
                margin,
                refinement: (!no_refine).then(|| refinement.refinement()),
                renames: rename.into_iter().collect(),
                category_id,
                ..LiftOptions::default()
            };
            let placement = lift::place(&interpreter.model, &interpreter.skeleton, &file, &options)?;
            let report = lift::lift_placed(&mut interpreter, &file, &placement, &options)?;
            for c in &report.categories {
                println!(
                    "category {} {:?}: {} of {} keypoints matched{}",
                    c.id,
                    c.name,
                    c.matched.len(),
                    interpreter.skeleton.num_keypoints(),
                    if c.unmatched.is_empty() { String::new() } else { format!(", ignored {:?}", c.unmatched) }
                );
            }
            let s = &report.summary;
            println!(
                "lifted {} of {} annotations ({} skipped), {} labelled keypoints: PCK@0.1 of the reprojected skeleton {:.1} %, mean reprojection error {:.2} px (box {}, margin {:.3}{})",
                s.lifted,
                s.annotations,
                s.skipped,
                s.keypoints_given,
                100.0 * s.pck,
                s.mean_reprojection_error_px,
                s.box_rule.as_str(),
                s.margin,
                if s.refined { ", refined" } else { "" }
            );
            println!(
                "| method | answered | reprojected PCK@0.1 % | mean reprojection error px | azimuth within 30° of the interpreter's % | median azimuth difference ° | seen from above % |\n|---|---|---|---|---|---|---|"
            );
            for m in &s.methods {
                println!(
                    "| {} | {} | {:.1} | {:.2} | {:.1} | {:.1} | {:.1} |",
                    m.method,
                    m.answered,
                    100.0 * m.pck,
                    m.mean_reprojection_error_px,
                    100.0 * m.azimuth_within_30_of_interpreter,
                    m.azimuth_vs_interpreter_median_deg,
                    100.0 * m.from_above
                );
            }
            for k in report.skipped.iter().take(5) {
                println!("  skipped annotation {}: {}", k.id, k.reason);
            }
            if let Some(path) = &sheet {
                let figure = lift::sheet(&report, &placement, &interpreter.skeleton, &file, sheet_count)?;
                inn3d_model::draw::save_png(&figure, path)?;
            }
            let mut value = serde_json::to_value(&report)?;
            value["command"] = serde_json::Value::String(command_line());
            std::fs::write(&json, serde_json::to_string_pretty(&value)?)
                .with_context(|| format!("writing {}", json.display()))?;
        }
        Command::Retrieve { model, by, query, dir, top, sheet, json, backend } => {
            retrieve_images(&model, by, &query, &dir, top, &sheet, json.as_deref(), backend)?
        }
        Command::Fp16 { model } => {
            let json_path = model.join(MODEL_JSON);
            let mut json = ModelJson::read(&json_path)?;
            let g = &json.graphs;
            let files = std::iter::once(&g.interpreter).chain(&g.keypoints).chain(&g.labels_interpreter);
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
                    let interpreter = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                    let (report, _) = train::train_head_and_export(spec, &out, &interpreter, &command_line(), true)?;
                    println!(
                        "trained {category} heatmap head on the backbone: {} steps in {:.0} s ({:.0} s of features), train loss {:.5}, validation loss {:.5}, validation PCK@0.1 {:.1} %; model in {}",
                        report.steps_done,
                        report.wall_time_s,
                        report.feature_time_s,
                        report.final_train_loss,
                        report.final_validation_loss,
                        100.0 * report.final_validation_pck,
                        out.join("model").display()
                    );
                }
                Stage::Keypoints => {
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
                Stage::Finetune | Stage::Scratch => {
                    let from = interpreter.unwrap_or_else(|| PathBuf::from(format!("models/{category}")));
                    let spec = train::finetune_spec(
                        &category,
                        &from,
                        stage == Stage::Scratch,
                        preset,
                        &overrides.overrides()?,
                    )?;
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
                        bail!(
                            "stage labels needs --labels TRAIN.json --validation-labels VAL.json (COCO keypoint files)"
                        );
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
        }
        Command::Eval(EvalCommand::Rendered {
            model,
            also,
            count,
            seed,
            backend,
            mirror_averaging,
            refinement,
            json,
            record_metrics,
            render,
        }) => {
            let others: Vec<(String, PathBuf)> = also.into_iter().map(|(n, d)| (n, PathBuf::from(d))).collect();
            let bar = progress(count as u64, "rendered test set");
            let render = render.config()?;
            let inference = Inference { backend, mirror_averaging, refinement: Some(refinement.refinement()) };
            let evaluation =
                eval::rendered::evaluate(&model, &others, count, seed, &render, inference, &|n| bar.inc(n))?;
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
        Command::Render { category, count, seed, out, images, render: render_args } => {
            let config = render_args.config()?;
            let renderer = Renderer::new(Skeleton::builtin(&category)?, SynthConfig::default(), config, seed)?;
            let indices: Vec<u64> = (0..count as u64).collect();
            let samples = render::render_batch(&renderer, &indices)?;
            let tiles: Vec<_> =
                samples.iter().map(|s| (s.rgb.as_slice(), s.sample.keypoints_2d.clone(), s.visible.clone())).collect();
            let size = [samples[0].width as u32, samples[0].height as u32];
            draw::contact_sheet(&tiles, size, &renderer.skeleton().edges, 8, &out)?;
            if let Some(dir) = images {
                std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                let names: Vec<String> = (0..samples.len()).map(|i| format!("{i:04}.png")).collect();
                for (s, name) in samples.iter().zip(&names) {
                    let image = image_objects::RgbImage { width: s.width, height: s.height, rgb: s.rgb.clone() };
                    image.write_png(&dir.join(name))?;
                }
                CocoFile::for_renders(renderer.skeleton(), &samples, &names).write(&dir.join("annotations.json"))?;
                println!("{count} images and annotations.json (COCO keypoints) -> {}", dir.display());
            }
            let hidden: usize = samples.iter().map(|s| s.visible.iter().filter(|v| !**v).count()).sum();
            println!(
                "{count} {category} renders ({} x {}), {hidden} hidden keypoints -> {}",
                size[0],
                size[1],
                out.display()
            );
        }
        Command::Meshes(MeshesCommand::Import { sweethome3d, keypointnet, shapenet, out }) => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let mut library = MeshLibrary::read_or_new(&out, "")?;
            if let Some(root) = sweethome3d {
                let bar = ProgressBar::new_spinner();
                library = meshes::sweethome3d::import(&root, &out, |id| {
                    bar.set_message(id.to_string());
                    bar.inc(1);
                })?;
                bar.finish_and_clear();
            }
            if let (Some(annotations), Some(shapenet)) = (keypointnet, shapenet) {
                let missing;
                (library, missing) = meshes::keypointnet::import(&annotations, &shapenet, &out)?;
                for m in library.meshes.iter().filter(|m| m.annotated) {
                    let error = m
                        .placement_error
                        .map_or("refused by the procedure".into(), |e| format!("{e:.3} of the diagonal"));
                    println!("{} ({:?}): the placement against the annotation: {error}", m.id, m.split);
                }
                println!("{missing} annotated chairs without a mesh under {}", shapenet.display());
            }
            for r in &library.refused {
                println!("refused {} ({}): {}", r.id, r.category, r.reason);
            }
            for category in meshes::sweethome3d::CATEGORIES {
                let of = |split| library.meshes.iter().filter(|m| m.category == category && m.split == split).count();
                let refused = library.refused.iter().filter(|r| r.category == category).count();
                println!(
                    "{category}: {} train + {} test meshes, {refused} refused",
                    of(MeshSplit::Train),
                    of(MeshSplit::Test)
                );
            }
            println!("library -> {}", out.join(meshes::library::LIBRARY_FILE).display());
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

/// `inn3d predict`: one image, its boxes, three files out.
fn predict_image(
    model: &Path,
    image: &Path,
    boxes: &[[f64; 4]],
    margin: Option<f64>,
    out: &Path,
    inference: Inference,
) -> Result<()> {
    let mut predictor = Predictor::open(model, inference, 0)?;
    let boxes: Vec<_> = boxes.iter().map(|b| image_objects::box_from_corner(*b)).collect();
    let (picture, margin, results) = image_objects::predict_file(&mut predictor, image, &boxes, margin)?;
    let skeleton = predictor.skeleton().clone();
    let (mut objects, mut reports) = (Vec::new(), Vec::new());
    for (i, result) in results.into_iter().enumerate() {
        match result {
            Ok(o) => {
                let r = ObjectReport::new(&skeleton, &o);
                println!(
                    "object {i}: confidence {:.2}, azimuth {:.1}°, camera {:.1}° above the horizon, reprojection error {:.1} px",
                    r.confidence,
                    r.skeleton.pose.azimuth_deg,
                    r.skeleton.pose.above_horizon_deg,
                    r.reprojection_error_px
                );
                reports.push(serde_json::to_value(&r)?);
                objects.push(o);
            }
            Err(e) => {
                println!("object {i}: skipped: {e}");
                reports.push(serde_json::json!({ "error": e.to_string() }));
            }
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stem = image.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    let overlay = out.join(format!("{stem}_overlay.png"));
    draw::save_png(&draw::prediction_overlay(&picture, &objects, &skeleton.edges)?, &overlay)?;
    let views: Vec<_> = objects.iter().map(|o| (&o.prediction.shape, o.prediction.params.angles)).collect();
    let view_png = out.join(format!("{stem}_3d.png"));
    draw::save_png(&draw::skeleton_views(&views, &skeleton.edges)?, &view_png)?;
    let json = out.join(format!("{stem}.json"));
    let report = serde_json::json!({
        "command": command_line(), "image": image, "width": picture.width, "height": picture.height,
        "model": model, "category": skeleton.category, "backend": predictor.backend(), "margin": margin,
        "units": "2D: image pixels; 3D: object frame (y up, z front, x the object's left), model units; T and 1/f: input-plane pixels",
        "edges": skeleton.edges, "objects": reports,
    });
    std::fs::write(&json, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("-> {}, {}, {}", overlay.display(), view_png.display(), json.display());
    if objects.is_empty() {
        bail!("no object of {} could be predicted", image.display());
    }
    Ok(())
}

/// `inn3d retrieve`: every image of `dir` ranked by distance to the query in the chosen space.
#[allow(clippy::too_many_arguments)]
fn retrieve_images(
    model: &Path,
    by: RetrieveBy,
    query: &Path,
    dir: &Path,
    top: usize,
    sheet: &Path,
    json: Option<&Path>,
    backend: Backend,
) -> Result<()> {
    let mut predictor = Predictor::load(model, backend, 0)?;
    let skeleton = predictor.skeleton().clone();
    let mut one = |path: &Path| -> Result<(image_objects::RgbImage, image_objects::ImageObject)> {
        let (picture, _, mut objects) = image_objects::predict_file(&mut predictor, path, &[], None)?;
        Ok((picture, objects.remove(0)?))
    };
    let (query_image, query_object) = one(query)?;
    let files = image_objects::image_files(dir).with_context(|| format!("reading {}", dir.display()))?;
    if files.is_empty() {
        bail!("{}: no .png, .jpg or .jpeg files", dir.display());
    }
    let bar = progress(files.len() as u64, "retrieve");
    let mut items = Vec::new();
    for path in files {
        match one(&path) {
            Ok(item) => items.push((path, item)),
            Err(e) => tracing::warn!(file = %path.display(), error = %e, "skipped"),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let features = |o: &image_objects::ImageObject| retrieve::features(&skeleton, &o.prediction.params, by);
    let ranked =
        retrieve::rank(&features(&query_object), &items.iter().map(|(_, (_, o))| features(o)).collect::<Vec<_>>());
    let overlay = |image: &image_objects::RgbImage, o: &image_objects::ImageObject| {
        draw::prediction_overlay(image, std::slice::from_ref(o), &skeleton.edges)
    };
    let tiles = ranked
        .iter()
        .take(top)
        .map(|&(i, d)| Ok((overlay(&items[i].1.0, &items[i].1.1)?, d)))
        .collect::<Result<Vec<_>>>()?;
    draw::save_png(&draw::retrieval_sheet(&overlay(&query_image, &query_object)?, &tiles, 160, 6)?, sheet)?;
    let rows: Vec<serde_json::Value> = ranked
        .iter()
        .enumerate()
        .map(|(rank, &(i, d))| {
            let (path, (_, o)) = &items[i];
            let a = o.prediction.params.angles;
            serde_json::json!({
                "rank": rank + 1, "file": path, "distance": d,
                "viewpoint_angle_deg": retrieve::viewpoint_angle_deg(&query_object.prediction.params, &o.prediction.params),
                "azimuth_deg": a.azimuth.to_degrees(), "elevation_deg": a.elevation.to_degrees(),
                "alpha": o.prediction.params.alpha.as_slice(),
            })
        })
        .collect();
    println!("{:>4}  {:>9}  {:>9}  file", "rank", "distance", "angle °");
    for r in rows.iter().take(top) {
        println!(
            "{:>4}  {:>9.4}  {:>9.1}  {}",
            r["rank"].as_u64().unwrap_or_default(),
            r["distance"].as_f64().unwrap_or(f64::NAN),
            r["viewpoint_angle_deg"].as_f64().unwrap_or(f64::NAN),
            r["file"].as_str().unwrap_or_default()
        );
    }
    println!("{} images ranked by {by:?} -> {}", rows.len(), sheet.display());
    if let Some(j) = json {
        let report = serde_json::json!({ "command": command_line(), "query": query, "by": format!("{by:?}").to_lowercase(), "ranking": rows });
        std::fs::write(j, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", j.display()))?;
    }
    Ok(())
}

fn print_report(r: &validation::ReconstructionReport) {
    println!("  {:<28} mean RMSE {:.4}  median {:.4}  p95 {:.4}", r.skeleton, r.mean_rmse, r.median_rmse, r.p95_rmse);
    let per: Vec<String> = r.per_keypoint.iter().map(|(n, v)| format!("{n} {v:.3}")).collect();
    println!("    per keypoint: {}", per.join(", "));
}
