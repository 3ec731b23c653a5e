//! Object detection in whole frames, so that a plain camera stream or a folder of photos needs no
//! other detector: a COCO detector exported to ONNX (`models/detector`, NanoDet-m from npm, see
//! `scripts/import-detector`) run through the same backends as the estimators. Frame → letterbox
//! (`letterbox`) → graph → per-level decoding of class scores and box distributions (`decode`)
//! → class-wise non-maximum suppression (`nms`) → boxes in image pixels.

mod decode;
mod letterbox;
mod nms;
mod spec;

pub use decode::Candidate;
pub use letterbox::Letterbox;
pub use nms::{iou, non_maximum_suppression};
pub use spec::{DETECTOR_JSON, DetectorSpec, Level};

use std::path::Path;

use crate::crop::{BoxXywh, Interleaved8};
use crate::error::{ModelError, Result};
use crate::infer::{self, Backend, Graph, Threads};

/// The COCO classes whose detections a category's model lifts. All six categories are COCO
/// classes but the swivel chair, which COCO counts as a chair.
pub fn coco_classes(category: &str) -> &'static [&'static str] {
    match category {
        "chair" | "swivelchair" => &["chair"],
        "sofa" => &["couch"],
        "bed" => &["bed"],
        "table" => &["dining table"],
        "car" => &["car"],
        _ => &[],
    }
}

/// Every COCO class some category's model lifts (`coco_classes` of each), once each.
pub const LIFTED_CLASSES: [&str; 5] = ["chair", "couch", "bed", "dining table", "car"];

/// One detected object in image pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The detector's class name (COCO's: "chair", "couch", "dining table", ...).
    pub class: String,
    pub score: f64,
    pub bbox: BoxXywh,
}

/// What to keep of the detector's answers.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectOptions {
    /// Class scores below this are dropped before suppression.
    pub score_threshold: f64,
    /// A box overlapping a higher-scoring box of its class by more than this IoU is dropped.
    pub iou_threshold: f64,
    /// Only these classes (empty: all).
    pub classes: Vec<String>,
    /// At most this many detections per frame, best first.
    pub max_detections: usize,
}

impl Default for DetectOptions {
    fn default() -> DetectOptions {
        DetectOptions { score_threshold: 0.4, iou_threshold: 0.6, classes: Vec::new(), max_detections: 32 }
    }
}

pub struct Detector {
    spec: DetectorSpec,
    graph: Box<dyn Graph>,
    input: Vec<f32>,
    outputs: Vec<Vec<f32>>,
    /// Per level: the indices of its scores and boxes among the graph's outputs.
    level_outputs: Vec<(usize, usize)>,
}

impl Detector {
    /// Loads `dir/detector.json` and its graph, and checks that they agree.
    pub fn open(dir: &Path, backend: Backend, threads: impl Into<Threads>) -> Result<Detector> {
        let spec = DetectorSpec::read(&dir.join(DETECTOR_JSON))?;
        let graph = infer::load(&dir.join(&spec.file), backend, threads)?;
        let level_outputs = spec.check_graph(graph.signature())?;
        let outputs = vec![Vec::new(); graph.output_names().len()];
        Ok(Detector { spec, graph, input: Vec::new(), outputs, level_outputs })
    }

    pub fn spec(&self) -> &DetectorSpec {
        &self.spec
    }

    pub fn backend(&self) -> &'static str {
        self.graph.backend()
    }

    /// The objects in `image`, best first.
    pub fn detect(&mut self, image: &Interleaved8<'_>, options: &DetectOptions) -> Result<Vec<Detection>> {
        let letterbox = Letterbox::new(self.spec.input.size, [image.width, image.height])?;
        self.input.clear();
        letterbox.sample(image, &self.spec.input, &mut self.input)?;
        self.graph.run(&self.input, 1, &mut self.outputs)?;
        let wanted = self.class_filter(&options.classes)?;
        let mut candidates = Vec::new();
        for (level, &(scores, boxes)) in self.spec.levels.iter().zip(&self.level_outputs) {
            let outputs = decode::LevelOutputs { scores: &self.outputs[scores], boxes: &self.outputs[boxes] };
            decode::decode_level(&self.spec, level, outputs, options.score_threshold, &wanted, &mut candidates);
        }
        let kept = non_maximum_suppression(candidates, options.iou_threshold, options.max_detections);
        Ok(kept
            .into_iter()
            .map(|c| Detection {
                class: self.spec.classes[c.class].clone(),
                score: c.score as f64,
                bbox: letterbox.to_image(c.corners),
            })
            .collect())
    }

    /// Per class index, whether `classes` asks for it; an unknown name is an error naming the
    /// classes there are.
    fn class_filter(&self, classes: &[String]) -> Result<Vec<bool>> {
        let known = &self.spec.classes;
        if classes.is_empty() {
            return Ok(vec![true; known.len()]);
        }
        if let Some(unknown) = classes.iter().find(|c| !known.contains(c)) {
            return Err(ModelError::InvalidInput(format!(
                "the detector has no class {unknown:?}; it has {}",
                known.join(", ")
            )));
        }
        Ok(known.iter().map(|k| classes.contains(k)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lifted_classes_are_those_of_the_builtin_categories() {
        let mut classes: Vec<&str> = Vec::new();
        for category in crate::skeleton::BUILTIN {
            for class in coco_classes(category) {
                if !classes.contains(class) {
                    classes.push(class);
                }
            }
        }
        classes.sort();
        let mut lifted = LIFTED_CLASSES.to_vec();
        lifted.sort();
        assert_eq!(classes, lifted);
    }
}
