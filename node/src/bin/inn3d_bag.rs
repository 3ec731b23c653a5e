//! `inn3d_bag`: rosbag2 bags (MCAP or sqlite3) with inn3d.
//!
//! `inn3d_bag eval BAG [--model-dir models/chair] [--json report.json]`: replays the bag through
//! the node's pipeline and scores the answers against the bag's ground truth topics.
//! `inn3d_bag record OUT [--topic /keypoints ...] [--duration S]`: records topics from DDS to an
//! MCAP bag with ROS 2 schemas (opens in Foxglove and `ros2 bag info`); Ctrl-C ends it cleanly.
//! `inn3d_bag play BAG [--rate 1.0] [--clock]`: publishes a bag's topics over DDS at the recorded
//! pace, with `/clock` (rosgraph_msgs/Clock) for nodes on `use_sim_time`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context as _, Result};
use clap::{Args, Parser, Subcommand};
use inn3d_node::bag::Bag;
use inn3d_node::bag::transfer::{self, PlayOptions};
use inn3d_node::bag_eval::{EvalTopics, eval_pipeline, evaluate};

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
        /// Exported model directory, or a directory of them (`models`) to take `--category` from
        /// (default: the bundled chair model).
        #[arg(long)]
        model_dir: Option<PathBuf>,
        /// With `--model-dir` holding one model per category: which one.
        #[arg(long, default_value = "chair")]
        category: String,
        /// Write the report (metrics, skipped messages by reason, every frame's answers) here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write plots here: errors_over_time.png, angles_over_time.png, rmse_recall.png.
        #[arg(long)]
        plots: Option<PathBuf>,
        /// The node's parameters (a ROS 2 params file), e.g. launch_cfg/params/inn3d.yaml.
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// Treat each whole image as one object instead of reading detections.
        #[arg(long)]
        no_detections: bool,
        #[command(flatten)]
        topics: TopicArgs,
    },
    /// Publish a bag's topics over DDS (ROS_DOMAIN_ID) at the recorded pace.
    Play {
        /// A bag directory (metadata.yaml) or a .mcap / .db3 file.
        bag: PathBuf,
        /// Playback speed: 2.0 plays twice as fast.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Publish /clock (rosgraph_msgs/Clock) with each message's recorded time.
        #[arg(long)]
        clock: bool,
        /// Seconds to wait after creating the publishers, for subscribers to match.
        #[arg(long, default_value_t = 2.0)]
        start_delay: f64,
    },
    /// Record topics from DDS (ROS_DOMAIN_ID) to an MCAP bag directory.
    Record {
        /// The bag directory to create.
        out: PathBuf,
        /// `NAME` (a topic of the inn3d pipeline) or `NAME:pkg/msg/Type`; repeatable. Default:
        /// every pipeline topic (inputs, ground truth, outputs).
        #[arg(long = "topic")]
        topics: Vec<String>,
        /// Stop after this many seconds (default: at Ctrl-C or SIGTERM).
        #[arg(long)]
        duration: Option<f64>,
    },
}

/// The bag's topics that `eval` reads.
#[derive(Args)]
struct TopicArgs {
    #[arg(long, default_value = "/image")]
    image_topic: String,
    #[arg(long, default_value = "/detections")]
    detections_topic: String,
    #[arg(long, default_value = "/camera_info")]
    camera_info_topic: String,
    #[arg(long, default_value = "/ground_truth")]
    ground_truth_prefix: String,
}

impl From<TopicArgs> for EvalTopics {
    fn from(t: TopicArgs) -> EvalTopics {
        EvalTopics {
            image: t.image_topic,
            detections: t.detections_topic,
            camera_info: t.camera_info_topic,
            truth_keypoints: format!("{}/keypoints", t.ground_truth_prefix),
            truth_skeletons: format!("{}/skeletons", t.ground_truth_prefix),
        }
    }
}

fn main() -> Result<()> {
    inn3d_node::logging::init("warn,inn3d_node=info");
    match Cli::parse().command {
        Command::Record { out, topics, duration } => {
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))?;
            let r = transfer::record(&out, &transfer::wanted_topics(&topics)?, duration, &stop)?;
            println!(
                "recorded {} messages to {} ({} unreadable samples skipped)",
                r.messages,
                r.dir.display(),
                r.unreadable
            );
        }
        Command::Play { bag, rate, clock, start_delay } => {
            let played = transfer::play(&bag, PlayOptions { rate, clock, start_delay })?;
            println!("played {} of {} messages from {}", played.published, played.read.messages, bag.display());
            for (topic, n) in played.failed {
                println!("  {topic}: {n} not published (undecodable or send window full)");
            }
            if let Some(stopped) = played.read.stopped {
                println!("stopped early: {stopped}");
            }
        }
        Command::Eval { bag, model_dir, category, json, plots, params_file, no_detections, topics } => {
            let (mut pipeline, config) = eval_pipeline(params_file.as_deref(), model_dir.as_deref(), &category)?;
            let opened = Bag::open(&bag)?;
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
            let report = evaluate(&opened, &name, &mut pipeline, &topics.into(), use_detections, |n| bar.inc(n))?;
            bar.finish_and_clear();
            println!("{}", report.summary());
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("report: {}", path.display());
            }
            if let Some(dir) = plots {
                for path in inn3d_node::bag_eval::write_plots(&report, &dir)? {
                    println!("plot: {}", path.display());
                }
            }
        }
    }
    Ok(())
}
