//! rosbag2's `metadata.yaml` (`rosbag2_bagfile_information`): storage plugin, files, topics.

use std::path::Path;

use yaml_rust2::{Yaml, YamlLoader};

use super::BagError;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BagMetadata {
    pub version: i64,
    pub storage_identifier: String,
    pub relative_file_paths: Vec<String>,
    pub message_count: u64,
    pub topics: Vec<TopicInfo>,
}

impl BagMetadata {
    pub fn read(dir: &Path) -> Result<BagMetadata, BagError> {
        let path = dir.join("metadata.yaml");
        let bad = |reason: String| BagError::Metadata { path: dir.into(), reason };
        let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
        let docs = YamlLoader::load_from_str(&text).map_err(|e| bad(e.to_string()))?;
        let info = docs.first().map(|d| &d["rosbag2_bagfile_information"]).ok_or_else(|| bad("empty".into()))?;
        if info.is_badvalue() {
            return Err(bad("no rosbag2_bagfile_information".into()));
        }
        let string =
            |y: &Yaml, key: &str| y[key].as_str().map(str::to_string).ok_or_else(|| bad(format!("{key} missing")));
        let count = |y: &Yaml| y["message_count"].as_i64().unwrap_or(0).max(0) as u64;
        let topics = info["topics_with_message_count"]
            .as_vec()
            .map(Vec::as_slice)
            .unwrap_or_default()
            .iter()
            .map(|t| {
                let m = &t["topic_metadata"];
                Ok(TopicInfo {
                    name: string(m, "name")?,
                    type_name: string(m, "type")?,
                    serialization_format: string(m, "serialization_format")?,
                    message_count: count(t),
                })
            })
            .collect::<Result<Vec<_>, BagError>>()?;
        let files: Vec<String> = info["relative_file_paths"]
            .as_vec()
            .map(Vec::as_slice)
            .unwrap_or_default()
            .iter()
            .filter_map(|f| f.as_str().map(str::to_string))
            .collect();
        if files.is_empty() {
            return Err(bad("relative_file_paths is empty".into()));
        }
        Ok(BagMetadata {
            version: info["version"].as_i64().unwrap_or(0),
            storage_identifier: string(info, "storage_identifier")?,
            relative_file_paths: files,
            message_count: count(info),
            topics,
        })
    }
}
