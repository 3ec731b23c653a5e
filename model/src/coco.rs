//! COCO keypoint files: the parts `inn3d lift` reads, and the files `inn3d render --images`
//! writes for its renders (with the ground truth COCO has no field for under `inn3d_truth`).
//!
//! Format (cocodataset.org "keypoint detection"): a category lists its `keypoints` names; an
//! annotation holds `keypoints` as `x, y, v` triples in that order (v = 0: not labelled,
//! 1: labelled but not visible, 2: visible), `num_keypoints` (labelled ones) and `bbox` as
//! `[x, y, w, h]` from the top-left corner, pixels.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result, io_error};
use crate::image_objects::{box_to_corner, keypoint_box};
use crate::render::RenderedSample;
use crate::skeleton::Skeleton;

/// The parts of a COCO keypoint file inn3d reads and writes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CocoFile {
    /// The file's own description (`description`, `url`, …), kept as it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub info: Option<serde_json::Value>,
    #[serde(default)]
    pub images: Vec<CocoImage>,
    pub annotations: Vec<CocoAnnotation>,
    pub categories: Vec<CocoCategory>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CocoCategory {
    pub id: i64,
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub keypoints: Vec<String>,
    /// Edges as 1-based keypoint pairs.
    #[serde(default)]
    pub skeleton: Vec<[usize; 2]>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CocoAnnotation {
    pub id: i64,
    #[serde(default)]
    pub image_id: i64,
    pub category_id: i64,
    #[serde(default)]
    pub keypoints: Vec<f64>,
    #[serde(default)]
    pub bbox: Option<[f64; 4]>,
    #[serde(default)]
    pub num_keypoints: usize,
    /// What a render's annotation knows beyond COCO (absent in other files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inn3d_truth: Option<serde_json::Value>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CocoImage {
    pub id: i64,
    pub file_name: String,
    pub width: usize,
    pub height: usize,
}

impl CocoFile {
    pub fn parse(text: &str, what: &str) -> Result<CocoFile> {
        serde_json::from_str(text)
            .map_err(|e| ModelError::InvalidInput(format!("{what}: not a COCO keypoint file: {e}")))
    }

    /// One image and one annotation per rendered sample (`file_names[i]` for sample i): visible
    /// keypoints v = 2, hidden ones v = 1 (labelled, as an annotator who infers them), the box
    /// tight around all keypoints, and the generating 3D keypoints and parameters as `inn3d_truth`.
    pub fn for_renders(skeleton: &Skeleton, samples: &[RenderedSample], file_names: &[String]) -> CocoFile {
        let category = CocoCategory {
            id: 1,
            name: skeleton.category.clone(),
            // The names `inn3d lift` reads (Keypoint-5's for the paper's categories).
            keypoints: crate::contract::model_json::KeypointNaming::for_skeleton(skeleton).coco_names,
            skeleton: skeleton.edges.iter().map(|&[a, b]| [a + 1, b + 1]).collect(),
        };
        let mut file = CocoFile { info: None, images: Vec::new(), annotations: Vec::new(), categories: vec![category] };
        for (i, (s, name)) in samples.iter().zip(file_names).enumerate() {
            let x = &s.sample.keypoints_2d;
            let keypoints = (0..x.ncols()).flat_map(|k| [x[(0, k)], x[(1, k)], if s.visible[k] { 2.0 } else { 1.0 }]);
            let b = keypoint_box(x, &vec![true; x.ncols()]).expect("a render has keypoints");
            let p = &s.sample.params;
            file.images.push(CocoImage { id: i as i64, file_name: name.clone(), width: s.width, height: s.height });
            file.annotations.push(CocoAnnotation {
                id: i as i64,
                image_id: i as i64,
                category_id: 1,
                keypoints: keypoints.collect(),
                bbox: Some(box_to_corner(&b)),
                num_keypoints: x.ncols(),
                inn3d_truth: Some(serde_json::json!({
                    "keypoints_3d": s.sample.keypoints_3d.column_iter().map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>(),
                    "alpha": p.alpha.as_slice(),
                    "elevation_deg": p.angles.elevation.to_degrees(),
                    "azimuth_deg": p.angles.azimuth.to_degrees(),
                    "roll_deg": p.angles.roll.to_degrees(),
                    "translation": [p.translation.x, p.translation.y, p.translation.z],
                    "inv_focal": p.inv_focal,
                })),
            });
        }
        file
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a COCO file serialises");
        std::fs::write(path, text).map_err(io_error(path))
    }
}
