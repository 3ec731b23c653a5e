//! A folder of images played as a camera: PNG and JPEG files in name order, decoded to rgb8
//! (the `image` crate), with optional boxes from `detections.json` in the folder:
//! `{"file.png": [[x, y, w, h], ...], ...}` (pixels, top-left corner), all of one class.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use inn3d_msgs::geometry_msgs::PoseWithCovariance;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};

use crate::image::encode_rgb8;

pub const DETECTIONS_FILE: &str = "detections.json";

#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    #[error("{path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("{0}: no .png, .jpg or .jpeg files")]
    Empty(PathBuf),
}

pub struct ImageFolder {
    dir: PathBuf,
    files: Vec<PathBuf>,
    boxes: BTreeMap<String, Vec<[f64; 4]>>,
    class_id: String,
    /// Larger images are scaled down to this longest side (0: as they are).
    max_side: usize,
}

impl ImageFolder {
    /// Lists `dir`'s images; boxes from its `detections.json` get `class_id`.
    pub fn open(dir: &Path, class_id: &str) -> Result<Self, FolderError> {
        let read_err = |path: &Path, e: &dyn std::fmt::Display| FolderError::Read {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let files = inn3d_model::image_objects::image_files(dir).map_err(|e| read_err(dir, &e))?;
        if files.is_empty() {
            return Err(FolderError::Empty(dir.to_path_buf()));
        }
        let boxes_path = dir.join(DETECTIONS_FILE);
        let boxes = match std::fs::read_to_string(&boxes_path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| read_err(&boxes_path, &e))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeMap::new(),
            Err(e) => return Err(read_err(&boxes_path, &e)),
        };
        Ok(Self { dir: dir.to_path_buf(), files, boxes, class_id: class_id.to_string(), max_side: 0 })
    }

    /// Scales images whose longest side exceeds `max_side` down to it (their boxes with them),
    /// as a camera's frames: a 20-megapixel photo is 60 MB of rgb8, which best-effort DDS loses.
    pub fn with_max_side(mut self, max_side: usize) -> Self {
        self.max_side = max_side;
        self
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// File `i` as an rgb8 Image with `header`, and its detections when `detections.json` has
    /// the file (ids `<file name>-<k>`).
    pub fn frame(&self, i: usize, header: &Header) -> Result<(Image, Option<Detection2DArray>), FolderError> {
        let path = &self.files[i];
        let mut rgb =
            image::open(path).map_err(|e| FolderError::Read { path: path.clone(), reason: e.to_string() })?.into_rgb8();
        let longest = rgb.width().max(rgb.height()) as usize;
        let scale =
            if self.max_side > 0 && longest > self.max_side { self.max_side as f64 / longest as f64 } else { 1.0 };
        if scale < 1.0 {
            let size = |v: u32| ((v as f64 * scale).round() as u32).max(1);
            rgb = image::imageops::resize(
                &rgb,
                size(rgb.width()),
                size(rgb.height()),
                image::imageops::FilterType::Triangle,
            );
        }
        let (w, h) = rgb.dimensions();
        let image = encode_rgb8(header.clone(), w as usize, h as usize, rgb.into_raw());
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let detections = self.boxes.get(name).map(|boxes| Detection2DArray {
            header: header.clone(),
            detections: boxes
                .iter()
                .enumerate()
                .map(|(k, &b)| (k, b.map(|v| v * scale)))
                .map(|(k, [x, y, w, h])| Detection2D {
                    header: header.clone(),
                    results: vec![ObjectHypothesisWithPose {
                        hypothesis: ObjectHypothesis { class_id: self.class_id.clone(), score: 1.0 },
                        pose: PoseWithCovariance::default(),
                    }],
                    bbox: BoundingBox2D {
                        center: Pose2D { position: Point2D { x: x + w / 2.0, y: y + h / 2.0 }, theta: 0.0 },
                        size_x: w,
                        size_y: h,
                    },
                    id: format!("{name}-{k}"),
                })
                .collect(),
        });
        Ok((image, detections))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_photo_is_scaled_to_the_longest_side_with_its_boxes() {
        let dir = tempfile::tempdir().unwrap();
        image::save_buffer(dir.path().join("a.png"), &vec![128u8; 100 * 50 * 3], 100, 50, image::ColorType::Rgb8)
            .unwrap();
        std::fs::write(dir.path().join(DETECTIONS_FILE), r#"{"a.png": [[10, 20, 40, 20]]}"#).unwrap();
        let folder = ImageFolder::open(dir.path(), "chair").unwrap().with_max_side(50);
        let (image, detections) = folder.frame(0, &Header::default()).unwrap();
        assert_eq!((image.width, image.height), (50, 25));
        let b = &detections.unwrap().detections[0].bbox;
        assert_eq!((b.center.position.x, b.center.position.y, b.size_x, b.size_y), (15.0, 15.0, 20.0, 10.0));
        let (image, _) =
            ImageFolder::open(dir.path(), "chair").unwrap().with_max_side(200).frame(0, &Header::default()).unwrap();
        assert_eq!((image.width, image.height), (100, 50), "smaller photos stay as they are");
    }
}
