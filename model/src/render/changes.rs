//! Changes to a render config, as a category's training config (`[renders]` in
//! `model/configs/<category>.toml`) or the command line (`--panels`, `--meshes`, ...) states them:
//! every field left out keeps the config it is applied to.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::photo_background::PhotoSource;
use super::{BoxJitter, MeshSource, RenderConfig};
use crate::error::{ModelError, Result};
use crate::meshes::MeshSplit;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderChanges {
    /// Probability of solid panels between the keypoints (`RenderConfig::panel_probability`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub panel_probability: Option<f64>,
    /// Probability that a chair is drawn as a cantilever armchair (`RenderConfig::cantilever_probability`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cantilever_probability: Option<f64>,
    /// Probability of a table in front of the object (`RenderConfig::table_occluder_probability`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_occluder_probability: Option<f64>,
    /// Crops like a detector's boxes (`BoxJitter::detector`), or exact crops.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector_boxes: Option<bool>,
    /// A mesh library directory (`inn3d meshes import`); relative paths are from the working
    /// directory, the repository root for the configs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meshes: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_split: Option<MeshSplit>,
    /// Probability that a render is a mesh; 0 turns the meshes off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_probability: Option<f64>,
    /// A folder of real photos to use as backgrounds (`photo_background.rs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_photos: Option<PathBuf>,
    /// Probability that a render's background is one of them (default 0.5); 0 turns them off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_photo_probability: Option<f64>,
}

/// A render's chance of a photo background when a folder is given without a probability.
pub const DEFAULT_PHOTO_PROBABILITY: f64 = 0.5;

impl RenderChanges {
    pub fn is_empty(&self) -> bool {
        *self == RenderChanges::default()
    }

    /// `config` with these changes. A new library starts as the train split, drawn every time.
    pub fn apply(&self, mut config: RenderConfig) -> Result<RenderConfig> {
        let bad = |what: String| Err(ModelError::InvalidConfig(what));
        for (name, p) in [
            ("panel_probability", self.panel_probability),
            ("cantilever_probability", self.cantilever_probability),
            ("table_occluder_probability", self.table_occluder_probability),
            ("mesh_probability", self.mesh_probability),
            ("background_photo_probability", self.background_photo_probability),
        ] {
            if let Some(p) = p
                && !(0.0..=1.0).contains(&p)
            {
                return bad(format!("{name} {p}: a probability in [0, 1]"));
            }
        }
        if let Some(p) = self.panel_probability {
            config.panel_probability = p;
        }
        if let Some(p) = self.cantilever_probability {
            config.cantilever_probability = p;
        }
        if let Some(p) = self.table_occluder_probability {
            config.table_occluder_probability = p;
        }
        if let Some(detector) = self.detector_boxes {
            config.box_jitter = if detector { BoxJitter::detector() } else { BoxJitter::default() };
        }
        if let Some(library) = &self.meshes {
            let (split, probability) =
                config.meshes.as_ref().map_or((MeshSplit::Train, 1.0), |m| (m.split, m.probability));
            config.meshes = Some(MeshSource { library: library.clone(), split, probability });
        }
        if self.mesh_split.is_some() || self.mesh_probability.is_some() {
            let Some(meshes) = config.meshes.as_mut() else {
                return bad("mesh_split and mesh_probability need a mesh library (meshes, --meshes)".into());
            };
            meshes.split = self.mesh_split.unwrap_or(meshes.split);
            meshes.probability = self.mesh_probability.unwrap_or(meshes.probability);
            if meshes.probability == 0.0 {
                // Off, so that the renders are the stick-figure stream exactly.
                config.meshes = None;
            }
        }
        if let Some(dir) = &self.background_photos {
            let probability = config.background_photos.as_ref().map_or(DEFAULT_PHOTO_PROBABILITY, |b| b.probability);
            config.background_photos = Some(PhotoSource { dir: dir.clone(), probability });
        }
        if let Some(p) = self.background_photo_probability {
            let Some(photos) = config.background_photos.as_mut() else {
                return bad(
                    "background_photo_probability needs a folder (background_photos, --background-photos)".into()
                );
            };
            photos.probability = p;
            if p == 0.0 {
                config.background_photos = None;
            }
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_keep_what_they_leave_out() {
        let library = RenderChanges { meshes: Some("lib".into()), mesh_probability: Some(0.5), ..Default::default() };
        let config = library.apply(RenderConfig::default()).unwrap();
        let test_split =
            RenderChanges { mesh_split: Some(MeshSplit::Test), detector_boxes: Some(true), ..Default::default() };
        let config = test_split.apply(config).unwrap();
        let m = config.meshes.as_ref().unwrap();
        assert_eq!((m.library.to_str(), m.split, m.probability), (Some("lib"), MeshSplit::Test, 0.5));
        assert_eq!(config.box_jitter, BoxJitter::detector());
        let no_boxes =
            RenderChanges { detector_boxes: Some(false), ..Default::default() }.apply(config.clone()).unwrap();
        assert_eq!(no_boxes.box_jitter, BoxJitter::default(), "--detector-boxes false turns them off");
        // Another library keeps the split and probability; no change is no change.
        let other = RenderChanges { meshes: Some("other".into()), ..Default::default() }.apply(config.clone()).unwrap();
        assert_eq!(other.meshes.unwrap().split, MeshSplit::Test);
        assert_eq!(RenderChanges::default().apply(config.clone()).unwrap(), config);
        let orphan = RenderChanges { mesh_split: Some(MeshSplit::Test), ..Default::default() };
        assert!(orphan.apply(RenderConfig::default()).is_err(), "a split without a library");
    }
}
