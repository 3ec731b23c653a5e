//! rosbag2 bags: a bag directory (`metadata.yaml` + its files) or a single `.mcap` / `.db3`
//! file, read message by message in storage order, whichever storage plugin wrote it. The
//! readers use the `mcap` crate and `rusqlite` (bundled SQLite); only the schema of rosbag2's
//! sqlite3 plugin (tables `topics` and `messages`) is ours.

pub mod dds;
mod mcap_file;
mod metadata;
mod sqlite_file;
pub mod transfer;
mod writer;

use std::path::{Path, PathBuf};

pub use metadata::{BagMetadata, TopicInfo};
pub use writer::BagWriter;

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {reason}")]
    Open { path: PathBuf, reason: String },
    #[error("{path}: metadata.yaml: {reason}")]
    Metadata { path: PathBuf, reason: String },
    #[error("{path}: storage {0:?} is not mcap or sqlite3", .storage)]
    Storage { path: PathBuf, storage: String },
}

/// The storage plugin that wrote a bag file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Storage {
    Mcap,
    Sqlite3,
}

/// One serialized message as stored: CDR with its encapsulation header.
#[derive(Debug, Clone, Copy)]
pub struct BagMessage<'a> {
    pub topic: &'a str,
    /// `pkg/msg/Name`.
    pub type_name: &'a str,
    /// Receive time, nanoseconds.
    pub log_time: u64,
    pub data: &'a [u8],
}

/// How reading ended.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReadSummary {
    pub messages: u64,
    /// Why reading stopped before the end (a truncated or corrupt file); what came before was read.
    pub stopped: Option<String>,
}

/// A bag opened for reading.
#[derive(Debug, Clone)]
pub struct Bag {
    pub storage: Storage,
    pub files: Vec<PathBuf>,
    /// From metadata.yaml when the bag has one.
    pub metadata: Option<BagMetadata>,
}

impl Bag {
    /// A bag directory (with `metadata.yaml`) or one `.mcap` / `.db3` file.
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        if path.is_dir() {
            let metadata = BagMetadata::read(path)?;
            let storage = match metadata.storage_identifier.as_str() {
                "mcap" => Storage::Mcap,
                "sqlite3" => Storage::Sqlite3,
                other => return Err(BagError::Storage { path: path.into(), storage: other.into() }),
            };
            // rosbag2 names its files relative to the bag; a path that leaves the bag
            // (`../…`, `/…`) is a damaged or hostile metadata.yaml, not a file to open.
            let outside = |f: &String| Path::new(f).components().any(|c| !matches!(c, std::path::Component::Normal(_)));
            if let Some(f) = metadata.relative_file_paths.iter().find(|f| outside(f)) {
                return Err(BagError::Metadata {
                    path: path.into(),
                    reason: format!("relative_file_paths entry {f:?} leaves the bag directory"),
                });
            }
            let files = metadata.relative_file_paths.iter().map(|f| path.join(f)).collect();
            return Ok(Bag { storage, files, metadata: Some(metadata) });
        }
        let storage = match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => Storage::Mcap,
            Some("db3") => Storage::Sqlite3,
            _ if !path.exists() => {
                return Err(BagError::Open { path: path.into(), reason: "no such file or directory".into() });
            }
            other => {
                return Err(BagError::Storage { path: path.into(), storage: other.unwrap_or_default().into() });
            }
        };
        Ok(Bag { storage, files: vec![path.to_path_buf()], metadata: None })
    }

    /// Message count from metadata.yaml (for progress), when known.
    pub fn message_count(&self) -> Option<u64> {
        self.metadata.as_ref().map(|m| m.message_count)
    }

    /// Calls `f` with every message of every file in order. A file that cannot be opened is an
    /// error; one that breaks off part-way ends the read with `stopped` set.
    pub fn read(&self, mut f: impl FnMut(BagMessage<'_>)) -> Result<ReadSummary, BagError> {
        let mut summary = ReadSummary::default();
        for file in &self.files {
            match self.storage {
                Storage::Mcap => mcap_file::read(file, &mut summary, &mut f)?,
                Storage::Sqlite3 => sqlite_file::read(file, &mut summary, &mut f)?,
            }
            if summary.stopped.is_some() {
                break;
            }
        }
        Ok(summary)
    }
}
