//! `inn3d_bag`: rosbag2 bags (MCAP or sqlite3) with inn3d.
//!
//! `inn3d_bag eval BAG [--model-dir models/chair] [--json report.json]`: replays the bag through
//! the node's pipeline and scores the answers against the bag's ground truth topics.
//! `inn3d_bag record OUT [--topic /keypoints ...] [--duration S]`: records topics from DDS to an
//! MCAP bag with ROS 2 schemas (opens in Foxglove and `ros2 bag info`); Ctrl-C ends it cleanly.
//! `inn3d_bag play BAG [--rate 1.0] [--clock]`: publishes a bag's topics over DDS at the recorded
//! pace, with `/clock` (rosgraph_msgs/Clock) for nodes on `use_sim_time`.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use clap::{Parser, Subcommand};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_node::bag::dds::{PIPELINE_TOPICS, TopicReader, TopicWriter, pipeline_type};
use inn3d_node::bag::{Bag, BagWriter};
use inn3d_node::bag_eval::{EvalTopics, evaluate};
use inn3d_node::config::NodeConfig;
use inn3d_node::pipeline::Pipeline;
use inn3d_node::{resolve_model_dir, ros};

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
        #[arg(long, default_value = "/image")]
        image_topic: String,
        #[arg(long, default_value = "/detections")]
        detections_topic: String,
        #[arg(long, default_value = "/camera_info")]
        camera_info_topic: String,
        #[arg(long, default_value = "/ground_truth")]
        ground_truth_prefix: String,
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

fn main() -> Result<()> {
    inn3d_node::logging::init("warn,inn3d_node=info");
    match Cli::parse().command {
        Command::Record { out, topics, duration } => record(&out, &topics, duration),
        Command::Play { bag, rate, clock, start_delay } => play(&bag, rate, clock, start_delay),
        Command::Eval {
            bag,
            model_dir,
            category,
            json,
            plots,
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
                // `models/` (one directory per category) or one model directory.
                let dir = if dir.join("model.json").exists() { dir.clone() } else { dir.join(&category) };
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
            println!(
                "| objects with truth | PCK@0.1 | aligned 3D RMSE | 3D average recall | rotation ≤ 30° | azimuth ≤ 30° | median azimuth error ° |"
            );
            println!("|---|---|---|---|---|---|---|");
            println!(
                "| {} | {} | {} | {} | {} | {} | {} |",
                m.objects_with_truth,
                show(m.pck_0_1),
                show(m.rmse_aligned),
                show(m.rmse_average_recall),
                show(m.rotation_within_30deg),
                show(m.azimuth_within_30deg),
                show(m.azimuth_median_deg)
            );
            let l = &report.latency;
            println!(
                "latency per frame (ms): p50 {} p90 {} p99 {} max {}",
                show(l.p50_ms),
                show(l.p90_ms),
                show(l.p99_ms),
                show(l.max_ms)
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
            if let Some(dir) = plots {
                for path in inn3d_node::bag_eval::write_plots(&report, &dir)? {
                    println!("plot: {}", path.display());
                }
            }
            Ok(())
        }
    }
}

fn record(out: &std::path::Path, topics: &[String], duration: Option<f64>) -> Result<()> {
    let wanted: Vec<(String, String)> = if topics.is_empty() {
        PIPELINE_TOPICS.iter().map(|(t, ty)| (t.to_string(), ty.to_string())).collect()
    } else {
        topics
            .iter()
            .map(|t| match t.split_once(':') {
                Some((name, ty)) => Ok((name.to_string(), ty.to_string())),
                None => pipeline_type(t)
                    .map(|ty| (t.clone(), ty.to_string()))
                    .with_context(|| format!("{t}: not a pipeline topic; give its type as {t}:pkg/msg/Type")),
            })
            .collect::<Result<_>>()?
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst))?;

    let context = ros::context_from_env()?;
    let mut node =
        context.new_node(ros2_client::NodeName::new("/", "inn3d_bag_record")?, ros2_client::NodeOptions::new())?;
    let mut readers = wanted
        .iter()
        .map(|(t, ty)| TopicReader::new(&mut node, t, ty).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    smol::spawn(node.spinner()?.spin()).detach();
    let mut writer = BagWriter::create(out)?;
    tracing::info!(bag = %out.display(), topics = wanted.len(), domain = context.domain_id(), "recording");
    let start = std::time::Instant::now();
    let (mut received, mut unreadable) = (Vec::new(), 0u64);
    while !stop.load(std::sync::atomic::Ordering::SeqCst) && duration.is_none_or(|d| start.elapsed().as_secs_f64() < d)
    {
        for r in &mut readers {
            unreadable += r.take(&mut received);
        }
        for (topic, type_name, data) in received.drain(..) {
            let now = ros::now().as_nanos().max(0) as u64;
            writer.write(&topic, type_name, now, &data)?;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let messages = writer.messages();
    let dir = writer.finish()?;
    println!("recorded {messages} messages to {} ({unreadable} unreadable samples skipped)", dir.display());
    Ok(())
}

fn play(path: &std::path::Path, rate: f64, clock: bool, start_delay: f64) -> Result<()> {
    anyhow::ensure!(rate.is_finite() && rate > 0.0, "--rate must be positive");
    let bag = Bag::open(path)?;
    // The topics and their types: from metadata.yaml, else from a first pass over the file.
    let mut topics: std::collections::BTreeMap<String, String> = match &bag.metadata {
        Some(m) => m.topics.iter().map(|t| (t.name.clone(), t.type_name.clone())).collect(),
        None => Default::default(),
    };
    if topics.is_empty() {
        bag.read(|m| {
            topics.entry(m.topic.to_string()).or_insert_with(|| m.type_name.to_string());
        })?;
    }
    let context = ros::context_from_env()?;
    let mut node =
        context.new_node(ros2_client::NodeName::new("/", "inn3d_bag_play")?, ros2_client::NodeOptions::new())?;
    let mut writers = std::collections::BTreeMap::new();
    for (topic, type_name) in &topics {
        match TopicWriter::new(&mut node, topic, type_name) {
            Ok(w) => {
                writers.insert(topic.clone(), w);
            }
            Err(e) => tracing::warn!(error = %e, "topic not played"),
        }
    }
    let clock_writer =
        if clock { Some(TopicWriter::new(&mut node, "/clock", "rosgraph_msgs/msg/Clock")?) } else { None };
    smol::spawn(node.spinner()?.spin()).detach();
    std::thread::sleep(std::time::Duration::from_secs_f64(start_delay.max(0.0)));

    let start = std::time::Instant::now();
    let mut first: Option<u64> = None;
    let (mut published, mut failed) = (0u64, std::collections::BTreeMap::<String, u64>::new());
    let summary = bag.read(|m| {
        let Some(writer) = writers.get(m.topic) else { return };
        let first = *first.get_or_insert(m.log_time);
        let due = std::time::Duration::from_secs_f64(m.log_time.saturating_sub(first) as f64 * 1e-9 / rate);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        if let Some(clock) = &clock_writer {
            let time = inn3d_msgs::builtin_interfaces::Time::from_nanos(m.log_time as i64);
            let data = inn3d_msgs::RosMessage::to_cdr(&inn3d_msgs::rosgraph_msgs::Clock { clock: time })
                .expect("Clock encodes");
            let _ = clock.publish(&data);
        }
        match writer.publish(m.data) {
            Ok(()) => published += 1,
            Err(e) => {
                tracing::debug!(topic = m.topic, error = %e, "not published");
                *failed.entry(m.topic.to_string()).or_default() += 1;
            }
        }
    })?;
    // Let reliable samples drain before the participant goes away.
    std::thread::sleep(std::time::Duration::from_millis(500));
    println!("played {published} of {} messages from {}", summary.messages, path.display());
    for (topic, n) in failed {
        println!("  {topic}: {n} not published (undecodable or send window full)");
    }
    if let Some(stopped) = summary.stopped {
        println!("stopped early: {stopped}");
    }
    Ok(())
}
