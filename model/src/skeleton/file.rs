//! The canonical skeleton file: what `inn3d` writes for learned bases and what model.json embeds.

use nalgebra::Matrix3xX;
use serde::{Deserialize, Serialize};

use super::{ParamRanges, Skeleton};
use crate::error::{ModelError, Result, malformed};

/// A skeleton as JSON. `base_shapes[k][i]` is keypoint `i` of base `k` as `[x, y, z]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkeletonFile {
    pub category: String,
    pub attribution: String,
    pub keypoint_names: Vec<String>,
    pub edges: Vec<[usize; 2]>,
    pub base_names: Vec<String>,
    pub base_shapes: Vec<Vec<[f64; 3]>>,
    pub ranges: ParamRanges,
    pub image_size: [u32; 2],
}

impl SkeletonFile {
    pub fn from_json(asset: &str, text: &str) -> Result<SkeletonFile> {
        serde_json::from_str(text).map_err(|source| ModelError::AssetJson { asset: asset.to_string(), source })
    }

    pub fn from_skeleton(s: &Skeleton) -> SkeletonFile {
        SkeletonFile {
            category: s.category.clone(),
            attribution: s.attribution.clone(),
            keypoint_names: s.keypoint_names.clone(),
            edges: s.edges.clone(),
            base_names: s.base_names.clone(),
            base_shapes: s.base_shapes.iter().map(|b| b.column_iter().map(|c| [c[0], c[1], c[2]]).collect()).collect(),
            ranges: s.ranges.clone(),
            image_size: s.image_size,
        }
    }

    pub fn into_skeleton(self) -> Result<Skeleton> {
        let asset = format!("skeleton file [{}]", self.category);
        let n = self.keypoint_names.len();
        let base_shapes = self
            .base_shapes
            .iter()
            .enumerate()
            .map(|(k, pts)| {
                if pts.len() != n {
                    return Err(malformed(&asset, format!("base shape {k} has {} points, expected {n}", pts.len())));
                }
                Ok(Matrix3xX::from_iterator(n, pts.iter().flatten().copied()))
            })
            .collect::<Result<Vec<_>>>()?;
        Skeleton {
            category: self.category,
            keypoint_names: self.keypoint_names,
            edges: self.edges,
            base_shapes,
            base_names: self.base_names,
            ranges: self.ranges,
            image_size: self.image_size,
            attribution: self.attribution,
        }
        .validated(&asset)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a SkeletonFile always serialises")
    }
}
