//! `inn3d_bag`: rosbag2 bags (MCAP or sqlite3) with inn3d.
//!
//! `inn3d_bag eval BAG [--model-dir models/chair] [--json report.json]`: replays the bag through
//! the node's pipeline and scores the answers against the bag's ground truth topics.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use clap::{Parser, Subcommand};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_node::bag::Bag;
use inn3d_node::bag_eval::{EvalTopics, evaluate};
use inn3d_node::config::NodeConfig;
use inn3d_node::pipeline::Pipeline;
use inn3d_node::resolve_model_dir;

#[derive(Parser)]
#[command(name = "inn3d_bag", version, about = "rosbag2 bags (MCAP, sqlite3) with inn3d")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Replay a bag through the node's pipeline and score it against its ground truth topics.
    Eval {
        /// A bag directory (metadata.yaml) or a .mcap / .db3 file.
        bag: PathBuf,
        /// Exported model directory (default: the bundled chair model).
        #[arg(long)]
        model_dir: Option<PathBuf>,
        /// Write the report (metrics, skipped messages by reason, every frame's answers) here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// The node's parameters (a ROS 2 params file), e.g. launch_cfg/params/inn3d.yaml.
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// Treat each whole image as one object instead of reading detections.
        #[arg(long)]
        no_detections: bool,
        #[arg(long, default_value = "/image")]
        image_topic: String,
        #[arg(long, default_value = "/detections")]
        detections_topic: String,
        #[arg(long, default_value = "/camera_info")]
        camera_info_topic: String,
        #[arg(long, default_value = "/ground_truth")]
        ground_truth_prefix: String,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn,inn3d_node=info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Eval {
            bag,
            model_dir,
            json,
            params_file,
            no_detections,
            image_topic,
            detections_topic,
            camera_info_topic,
            ground_truth_prefix,
        } => {
            let mut ros_args = vec!["--ros-args".to_string()];
            if let Some(file) = &params_file {
                ros_args.extend(["--params-file".into(), file.display().to_string()]);
            }
            let args = RosArgs::parse(ros_args)?;
            let mut params = args.resolve_parameters("/inn3d_node", NodeConfig::defaults())?;
            if let Some(dir) = &model_dir {
                params.insert("model_dir".into(), ParamValue::String(dir.display().to_string()));
            }
            let config = NodeConfig::from_params(&params)?;
            let model_dir = resolve_model_dir(config.model_dir.as_deref());
            let mut pipeline = Pipeline::new(&model_dir, config.clone())
                .with_context(|| format!("loading the model from {}", model_dir.display()))?;
            let opened = Bag::open(&bag)?;
            let topics = EvalTopics {
                image: image_topic,
                detections: detections_topic,
                camera_info: camera_info_topic,
                truth_keypoints: format!("{ground_truth_prefix}/keypoints"),
                truth_skeletons: format!("{ground_truth_prefix}/skeletons"),
            };
            let bar = match opened.message_count() {
                Some(n) => indicatif::ProgressBar::new(n),
                None => indicatif::ProgressBar::new_spinner(),
            };
            bar.set_style(
                indicatif::ProgressStyle::with_template("eval [{bar:30}] {pos}/{len} messages, {elapsed} {msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            let use_detections = config.use_detections && !no_detections;
            let name = bag.display().to_string();
            let report = evaluate(&opened, &name, &mut pipeline, &topics, use_detections, |n| bar.inc(n))?;
            bar.finish_and_clear();
            let m = &report.metrics;
            let show = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
            println!(
                "bag {name} ({:?}, {} messages): {} images, {} frames, {} objects",
                report.storage, report.read.messages, report.images, report.frames, report.objects
            );
            println!("| objects with truth | PCK@0.1 | aligned 3D RMSE | rotation ≤ 30° | median rotation error ° |");
            println!("|---|---|---|---|---|");
            println!(
                "| {} | {} | {} | {} | {} |",
                m.objects_with_truth,
                show(m.pck_0_1),
                show(m.rmse_aligned),
                show(m.rotation_within_30deg),
                show(m.rotation_median_deg)
            );
            for (reason, n) in &report.skipped {
                println!("skipped {reason}: {n}");
            }
            if let Some(stopped) = &report.read.stopped {
                println!("stopped early: {stopped}");
            }
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("report: {}", path.display());
            }
            Ok(())
        }
    }
}
