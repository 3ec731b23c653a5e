//! `inn3d`: the command line of the 3D-INN model core. One file per command group; the work itself is in the library.

mod apps;
mod args;
mod assets;
mod eval;
mod retrieve;
mod train;

use anyhow::Result;
use clap::{Parser, Subcommand};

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
    Skeleton(assets::SkeletonCommand),
    /// Generate synthetic 3D objects with keypoint heatmaps into a safetensors file.
    Synth(assets::SynthCommand),
    /// Render training images (stage-1 data) and write a contact sheet with their keypoint labels.
    Render(assets::RenderCommand),
    /// Store a model directory's large weights as float16 (half the file size; the graphs still
    /// compute in float32) and say so in its model.json.
    Fp16(assets::Fp16Command),
    /// Run a model on an image: 2D keypoints, 3D skeleton, viewpoint. Writes OUT/<image>_overlay.png
    /// (keypoints and the projected wireframe), OUT/<image>_3d.png (the skeleton from other
    /// viewpoints) and OUT/<image>.json (2D, 3D, alpha, pose, 1/f).
    Predict(apps::PredictCommand),
    /// Find chairs, sofas, beds, tables and cars (or any COCO class) in images with the COCO
    /// detector and write the boxes as JSON.
    Detect(apps::DetectCommand),
    /// Lift 2D keypoint labels in COCO keypoint format to 3D skeletons with a model's interpreter.
    Lift(apps::LiftCommand),
    /// Rank the images of a folder by similarity to a query image in 3D structure or viewpoint (the
    /// paper's image retrieval) and write a contact sheet.
    Retrieve(retrieve::RetrieveCommand),
    /// Train a network (resumes from OUT/checkpoint when it exists) and export it to OUT/model.
    Train(train::TrainCommand),
    /// Evaluations.
    #[command(subcommand)]
    Eval(eval::EvalCommand),
    /// Real furniture meshes for the renderer (`--meshes`).
    #[command(subcommand)]
    Meshes(assets::MeshesCommand),
    /// Build or check the skeleton assets.
    #[command(subcommand)]
    Assets(assets::AssetsCommand),
    /// Regenerate the results pages' tables in docs/ from the measured JSON beside them
    /// (`--check`: only say which pages are not current, and fail if any).
    Report(assets::ReportCommand),
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Skeleton(c) => c.run(),
        Command::Synth(c) => c.run(),
        Command::Render(c) => c.run(),
        Command::Fp16(c) => c.run(),
        Command::Predict(c) => c.run(),
        Command::Detect(c) => c.run(),
        Command::Lift(c) => c.run(),
        Command::Retrieve(c) => c.run(),
        Command::Train(c) => c.run(),
        Command::Eval(c) => c.run(),
        Command::Meshes(c) => c.run(),
        Command::Assets(c) => c.run(),
        Command::Report(c) => c.run(),
    }
}
