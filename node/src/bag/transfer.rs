//! Bags to and from DDS: `record` takes topics off the graph into an MCAP bag, `play` publishes
//! a bag's topics at the recorded pace (with `/clock` for nodes on `use_sim_time`). What the
//! `inn3d_bag record|play` commands run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::dds::{PIPELINE_TOPICS, TopicError, TopicReader, TopicWriter, pipeline_type};
use super::{Bag, BagError, BagWriter, ReadSummary};
use crate::live::dds_error;
use crate::ros::{self, RosError};

/// What stops a recording or a playback.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Topic(#[from] TopicError),
    #[error(transparent)]
    Ros(#[from] RosError),
    #[error("{0}: not a pipeline topic; give its type as {0}:pkg/msg/Type")]
    NotPipelineTopic(String),
    #[error("playback rate {0}: must be positive")]
    Rate(f64),
}

/// `NAME` (a topic of the inn3d pipeline) or `NAME:pkg/msg/Type`, as (topic, type); none given:
/// every pipeline topic (inputs, ground truth, outputs).
pub fn wanted_topics(topics: &[String]) -> Result<Vec<(String, String)>, TransferError> {
    if topics.is_empty() {
        return Ok(PIPELINE_TOPICS.iter().map(|(t, ty)| (t.to_string(), ty.to_string())).collect());
    }
    topics
        .iter()
        .map(|t| match t.split_once(':') {
            Some((name, ty)) => Ok((name.to_string(), ty.to_string())),
            None => pipeline_type(t)
                .map(|ty| (t.clone(), ty.to_string()))
                .ok_or_else(|| TransferError::NotPipelineTopic(t.clone())),
        })
        .collect()
}

/// What a recording wrote.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub dir: PathBuf,
    pub messages: u64,
    /// Samples that could not be read and were skipped.
    pub unreadable: u64,
}

/// Records `topics` (topic, type) from DDS (`ROS_DOMAIN_ID`) into the bag directory `out`
/// until `stop` is set or `duration` seconds have passed.
pub fn record(
    out: &Path,
    topics: &[(String, String)],
    duration: Option<f64>,
    stop: &AtomicBool,
) -> Result<Recorded, TransferError> {
    let (context, mut node) = ros::plain_node("/inn3d_bag_record")?;
    let mut readers = topics.iter().map(|(t, ty)| TopicReader::new(&mut node, t, ty)).collect::<Result<Vec<_>, _>>()?;
    smol::spawn(node.spinner().map_err(|e| dds_error("the node's spinner", e))?.spin()).detach();
    let mut writer = BagWriter::create(out)?;
    tracing::info!(bag = %out.display(), topics = topics.len(), domain = context.domain_id(), "recording");
    let start = Instant::now();
    let (mut received, mut unreadable) = (Vec::new(), 0u64);
    while !stop.load(Ordering::SeqCst) && duration.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        for r in &mut readers {
            unreadable += r.take(&mut received);
        }
        for (topic, type_name, data) in received.drain(..) {
            let now = ros::now().as_nanos().max(0) as u64;
            writer.write(&topic, type_name, now, &data)?;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let messages = writer.messages();
    Ok(Recorded { dir: writer.finish()?, messages, unreadable })
}

/// How a bag is played.
#[derive(Debug, Clone, Copy)]
pub struct PlayOptions {
    /// Playback speed: 2.0 plays twice as fast.
    pub rate: f64,
    /// Publish /clock (rosgraph_msgs/Clock) with each message's recorded time.
    pub clock: bool,
    /// Seconds to wait after creating the publishers, for subscribers to match.
    pub start_delay: f64,
}

/// What a playback sent.
#[derive(Debug, Clone)]
pub struct Played {
    pub published: u64,
    /// Per topic, messages not published (undecodable, or the send window full).
    pub failed: BTreeMap<String, u64>,
    pub read: ReadSummary,
}

/// Publishes the bag at `path` over DDS (`ROS_DOMAIN_ID`) at its recorded pace.
pub fn play(path: &Path, options: PlayOptions) -> Result<Played, TransferError> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(TransferError::Rate(options.rate));
    }
    let bag = Bag::open(path)?;
    let (_context, mut node) = ros::plain_node("/inn3d_bag_play")?;
    let mut writers = BTreeMap::new();
    for (topic, type_name) in bag_topics(&bag)? {
        match TopicWriter::new(&mut node, &topic, &type_name) {
            Ok(w) => {
                writers.insert(topic, w);
            }
            Err(e) => tracing::warn!(error = %e, "topic not played"),
        }
    }
    let clock = options.clock.then(|| TopicWriter::new(&mut node, "/clock", "rosgraph_msgs/msg/Clock")).transpose()?;
    smol::spawn(node.spinner().map_err(|e| dds_error("the node's spinner", e))?.spin()).detach();
    std::thread::sleep(Duration::from_secs_f64(options.start_delay.max(0.0)));

    let start = Instant::now();
    let mut first: Option<u64> = None;
    let (mut published, mut failed) = (0u64, BTreeMap::<String, u64>::new());
    let read = bag.read(|m| {
        let Some(writer) = writers.get(m.topic) else { return };
        let first = *first.get_or_insert(m.log_time);
        let due = Duration::from_secs_f64(m.log_time.saturating_sub(first) as f64 * 1e-9 / options.rate);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        if let Some(clock) = &clock {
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
    std::thread::sleep(Duration::from_millis(500));
    Ok(Played { published, failed, read })
}

/// The bag's topics and their types: from metadata.yaml, else from a first pass over the file.
fn bag_topics(bag: &Bag) -> Result<BTreeMap<String, String>, BagError> {
    let mut topics: BTreeMap<String, String> = match &bag.metadata {
        Some(m) => m.topics.iter().map(|t| (t.name.clone(), t.type_name.clone())).collect(),
        None => Default::default(),
    };
    if topics.is_empty() {
        bag.read(|m| {
            topics.entry(m.topic.to_string()).or_insert_with(|| m.type_name.to_string());
        })?;
    }
    Ok(topics)
}
