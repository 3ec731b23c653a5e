//! Writes rosbag2 bags in MCAP (the `mcap` crate): one `<name>_0.mcap` with `ros2msg` schemas
//! and CDR messages, and the `metadata.yaml` that `ros2 bag info` and rosbag2 readers expect.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::BagError;

struct Channel {
    id: u16,
    type_name: String,
    count: u64,
}

pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<String, Channel>,
    first: Option<u64>,
    last: u64,
    messages: u64,
}

impl BagWriter {
    /// Creates the bag directory `dir` (which must not exist, as with `ros2 bag record -o`).
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        let err = |reason: String| BagError::Open { path: dir.into(), reason };
        if dir.exists() {
            return Err(err("already exists".into()));
        }
        std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("bag");
        let file_name = format!("{name}_0.mcap");
        let file = File::create(dir.join(&file_name)).map_err(|e| err(e.to_string()))?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("inn3d_bag ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| err(e.to_string()))?;
        Ok(BagWriter { dir: dir.into(), file_name, mcap, channels: BTreeMap::new(), first: None, last: 0, messages: 0 })
    }

    /// Appends one CDR message (with its encapsulation header) received at `log_time` ns.
    pub fn write(&mut self, topic: &str, type_name: &str, log_time: u64, data: &[u8]) -> Result<(), BagError> {
        let err = |reason: String| BagError::Open { path: self.dir.clone(), reason };
        if !self.channels.contains_key(topic) {
            // No ROS name holds one, and metadata.yaml could not carry it back (found by
            // fuzz_bags: a damaged bag's topic "/\0" was written, then the bag did not open).
            if topic.is_empty() || topic.chars().any(char::is_control) {
                return Err(err(format!("topic {topic:?}: empty or with control characters")));
            }
            let schema = inn3d_msgs::schema::ros2msg(type_name)
                .ok_or_else(|| err(format!("{topic}: no schema for {type_name}")))?;
            let schema_id =
                self.mcap.add_schema(type_name, "ros2msg", schema.as_bytes()).map_err(|e| err(e.to_string()))?;
            let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
            let id = self.mcap.add_channel(schema_id, topic, "cdr", &metadata).map_err(|e| err(e.to_string()))?;
            self.channels.insert(topic.into(), Channel { id, type_name: type_name.into(), count: 0 });
        }
        let channel = self.channels.get_mut(topic).expect("added above");
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: channel.count as u32,
            log_time,
            publish_time: log_time,
        };
        channel.count += 1;
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| BagError::Open { path: self.dir.clone(), reason: e.to_string() })?;
        self.first = Some(self.first.map_or(log_time, |f| f.min(log_time)));
        self.last = self.last.max(log_time);
        self.messages += 1;
        Ok(())
    }

    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Closes the MCAP file and writes `metadata.yaml` (rosbag2 version 9).
    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        let err = |reason: String| BagError::Open { path: self.dir.clone(), reason };
        self.mcap.finish().map_err(|e| err(e.to_string()))?;
        let start = self.first.unwrap_or(0);
        let duration = self.last.saturating_sub(start);
        let mut topics = String::new();
        for (name, c) in &self.channels {
            topics.push_str(&format!(
                "    - topic_metadata:\n        name: {name}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: []\n        type_description_hash: \"\"\n      message_count: {}\n",
                c.type_name, c.count
            ));
        }
        if topics.is_empty() {
            topics.push_str("    []\n");
        }
        let (file, n) = (&self.file_name, self.messages);
        let yaml = format!(
            "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  message_count: {n}\n  topics_with_message_count:\n{topics}  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {n}\n  custom_data: ~\n  ros_distro: {}\n",
            crate::ROS_DISTRO
        );
        std::fs::write(self.dir.join("metadata.yaml"), yaml).map_err(|e| err(e.to_string()))?;
        Ok(self.dir)
    }
}
