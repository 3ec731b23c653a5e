//! One frame through the model: detections → crops → one batched inference → per-object
//! results in image pixels and the camera frame. No ROS transport here (the live node, the bag
//! evaluator and the tests share it); bad detections are skipped and counted, never fatal.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use inn3d_model::crop::{BoxXywh, CropWindow, Interleaved8};
use inn3d_model::infer::Threads;
use inn3d_model::predict::{Inference, Prediction, Predictor};

use crate::skip::SkipReason;
use crate::stage::Stage;
use inn3d_model::refine::Refinement;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::vision_msgs::{Detection2D, Detection2DArray};
use nalgebra::Matrix2xX;

use crate::config::NodeConfig;
use crate::image::{ImageError, view};
use inn3d_model::metric_pose::{CameraPose, Intrinsics, camera_pose};

/// One lifted object.
#[derive(Debug, Clone)]
pub struct ObjectResult {
    pub detection_id: String,
    /// Stable across frames while the object stays in view (`track::Tracker`); names its markers
    /// and /tf frame.
    pub track_id: u32,
    pub class_id: String,
    pub detection_score: f64,
    /// The detection box as given (image pixels).
    pub bbox: BoxXywh,
    pub window: CropWindow,
    /// Estimated keypoints and the reprojected skeleton, image pixels (2×N).
    pub keypoints_image: Matrix2xX<f64>,
    pub projected_image: Matrix2xX<f64>,
    pub prediction: Prediction,
    pub pose: CameraPose,
}

/// What one frame produced.
#[derive(Debug, Default)]
pub struct FrameResult {
    pub objects: Vec<ObjectResult>,
    /// Skipped inputs by reason (diagnostics counters).
    pub skipped: BTreeMap<SkipReason, u64>,
    pub inference_ms: f64,
    /// Milliseconds per stage: crop, estimator, lift (decode, interpreter, projection), pose.
    pub stages: Vec<(Stage, f64)>,
}

impl FrameResult {
    fn skip(&mut self, reason: SkipReason, n: u64) {
        *self.skipped.entry(reason).or_default() += n;
    }
}

pub struct Pipeline {
    pub predictor: Predictor,
    /// Changed through [`Pipeline::set_config`] only, which applies it to the predictor.
    config: NodeConfig,
    crops: Vec<f32>,
}

/// A detection as the pipeline needs it.
#[derive(Debug, Clone)]
pub struct DetectionInput {
    pub id: String,
    pub class_id: String,
    pub score: f64,
    pub bbox: BoxXywh,
}

impl DetectionInput {
    /// From vision_msgs/Detection2D: the best hypothesis names the class.
    pub fn from_msg(d: &Detection2D) -> DetectionInput {
        let best = d.results.iter().max_by(|a, b| a.hypothesis.score.total_cmp(&b.hypothesis.score));
        DetectionInput {
            id: d.id.clone(),
            class_id: best.map(|h| h.hypothesis.class_id.clone()).unwrap_or_default(),
            score: best.map_or(1.0, |h| h.hypothesis.score),
            bbox: BoxXywh {
                cx: d.bbox.center.position.x,
                cy: d.bbox.center.position.y,
                width: d.bbox.size_x,
                height: d.bbox.size_y,
            },
        }
    }

    /// The whole image as one detection (mode without detections).
    pub fn whole_image(frame: &Interleaved8<'_>, category: &str) -> DetectionInput {
        let (w, h) = (frame.width as f64, frame.height as f64);
        DetectionInput {
            id: "0".into(),
            class_id: category.into(),
            score: 1.0,
            bbox: BoxXywh { cx: w / 2.0, cy: h / 2.0, width: w, height: h },
        }
    }
}

/// A box larger than this many times the image's side, or centred further than that from the
/// image, is refused: no detector of this image can mean it (the crop would sample almost
/// nothing but padding).
pub const MAX_BOX_SCALE: f64 = 4.0;

/// Whether `b` is a box a detector of a `size` image can have produced: finite, positive, at
/// most [`MAX_BOX_SCALE`] image sides large and centred within that of the image.
pub fn plausible_box(b: &BoxXywh, size: [usize; 2]) -> bool {
    let [w, h] = size.map(|v| v.max(1) as f64);
    let finite = [b.cx, b.cy, b.width, b.height].iter().all(|v| v.is_finite());
    let sized = b.width > 0.0 && b.height > 0.0 && b.width <= MAX_BOX_SCALE * w && b.height <= MAX_BOX_SCALE * h;
    let placed = (b.cx - w / 2.0).abs() <= MAX_BOX_SCALE * w && (b.cy - h / 2.0).abs() <= MAX_BOX_SCALE * h;
    finite && sized && placed
}

impl Pipeline {
    /// Loads the model; a missing or broken model directory is an error here, at start-up.
    pub fn new(model_dir: &Path, config: NodeConfig) -> inn3d_model::Result<Pipeline> {
        let inference = Inference {
            backend: config.backend,
            int8_estimator: config.int8_estimator,
            mirror_averaging: config.mirror_averaging,
            refinement: config.refine.then(Refinement::default),
            view_hypotheses: None,
        };
        let threads = Threads { intra_op: config.inference_threads, spinning: config.inference_spinning };
        let predictor = Predictor::open(model_dir, inference, threads)?;
        Ok(Pipeline { predictor, config, crops: Vec::new() })
    }

    /// A new configuration (`ros2 param set`): the runtime parameters the predictor holds
    /// (mirror averaging, the refinement) are applied to it here, once.
    pub fn set_config(&mut self, config: NodeConfig) {
        if self.predictor.mirror_averaging() != config.mirror_averaging {
            self.predictor.set_mirror_averaging(config.mirror_averaging);
        }
        if self.predictor.refinement() != config.refine {
            self.predictor.set_refinement(config.refine.then(Refinement::default));
        }
        self.config = config;
    }

    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    pub fn category(&self) -> &str {
        &self.predictor.model().category
    }

    /// A received image (with its detections; none: the whole image is the object) through the
    /// pipeline, as the live node and bag evaluation both run it.
    pub fn process_message(
        &mut self,
        image: &Image,
        detections: Option<&Detection2DArray>,
        intrinsics: Option<Intrinsics>,
    ) -> Result<FrameResult, ImageError> {
        Ok(self.process_frame(&view(image)?, detections, intrinsics))
    }

    /// A frame read in place (a message's data or a shared-memory sample) with its detections.
    pub fn process_frame(
        &mut self,
        frame: &Interleaved8<'_>,
        detections: Option<&Detection2DArray>,
        intrinsics: Option<Intrinsics>,
    ) -> FrameResult {
        let inputs: Vec<DetectionInput> = match detections {
            Some(d) => d.detections.iter().map(DetectionInput::from_msg).collect(),
            None => vec![DetectionInput::whole_image(frame, self.category())],
        };
        self.process(frame, &inputs, intrinsics)
    }

    /// Lifts every acceptable detection of `frame` in one batch.
    pub fn process(
        &mut self,
        frame: &Interleaved8<'_>,
        detections: &[DetectionInput],
        intrinsics: Option<Intrinsics>,
    ) -> FrameResult {
        let mut result = FrameResult::default();
        let started = Instant::now();
        let plane = self.predictor.plane_size();
        let input = self.predictor.input_size();
        self.crops.clear();
        // The detections lifted, and their crop windows (one each, in the same order).
        let (mut accepted, mut windows): (Vec<&DetectionInput>, Vec<CropWindow>) = (Vec::new(), Vec::new());
        for d in detections {
            if !self.config.class_ids.is_empty() && !self.config.class_ids.contains(&d.class_id) {
                result.skip(SkipReason::UnknownClass, 1);
                continue;
            }
            if !d.score.is_finite() {
                result.skip(SkipReason::BadScore, 1);
                continue;
            }
            if d.score < self.config.min_detection_score {
                result.skip(SkipReason::LowScore, 1);
                continue;
            }
            if !plausible_box(&d.bbox, [frame.width, frame.height]) {
                tracing::debug!(id = %d.id, bbox = ?d.bbox, "detection box outside what the image can hold");
                result.skip(SkipReason::BadBox, 1);
                continue;
            }
            if accepted.len() >= self.config.max_objects {
                result.skip(SkipReason::TooManyObjects, 1);
                continue;
            }
            let window = match CropWindow::new(d.bbox, self.config.crop_margin, plane, [frame.width, frame.height]) {
                Ok(w) => w,
                Err(e) => {
                    tracing::debug!(id = %d.id, error = %e, "detection skipped");
                    result.skip(SkipReason::BadBox, 1);
                    continue;
                }
            };
            accepted.push(d);
            windows.push(window);
        }
        if accepted.is_empty() {
            return result;
        }
        self.crops.resize(windows.len() * 3 * input[0] * input[1], 0.0);
        sample_crops(frame, input, &windows, &mut self.crops);
        let t = Instant::now();
        result.stages.push((Stage::Crop, (t - started).as_secs_f64() * 1e3));
        let predictions = match self.predictor.predict(&self.crops, accepted.len()) {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!(error = %inn3d_model::error::Chain(&e), "inference failed");
                result.skip(SkipReason::InferenceError, accepted.len() as u64);
                return result;
            }
        };
        result.inference_ms = t.elapsed().as_secs_f64() * 1e3;
        let times = self.predictor.last_stage_times();
        result.stages.extend([(Stage::Estimator, times.estimator_ms), (Stage::Lift, times.lift_ms)]);
        let posed = Instant::now();
        for ((d, window), prediction) in accepted.into_iter().zip(windows).zip(predictions) {
            let prediction = match prediction {
                Ok(p) => p,
                Err(e) => {
                    tracing::debug!(id = %d.id, error = %e, "model output rejected");
                    result.skip(SkipReason::NonFiniteOutput, 1);
                    continue;
                }
            };
            let pose =
                camera_pose(&prediction, &window, intrinsics, self.config.object_size, self.config.object_size_rel_std);
            result.objects.push(ObjectResult {
                detection_id: d.id.clone(),
                track_id: 0,
                class_id: d.class_id.clone(),
                detection_score: d.score,
                bbox: d.bbox,
                keypoints_image: window.plane_to_image(&prediction.keypoints_2d),
                projected_image: window.plane_to_image(&prediction.projected),
                window,
                prediction,
                pose,
            });
        }
        result.stages.push((Stage::Pose, posed.elapsed().as_secs_f64() * 1e3));
        result
    }
}

/// Samples each window's crop into its slot of `crops` (one batch): with two or more, the second
/// half on a scoped thread beside this one, since the crops are independent and the inference
/// threads are idle meanwhile (`benches/dds_latency.rs`: the crop was most of a four-object
/// frame's time outside the graphs). If no thread can be had, all of them here.
fn sample_crops(frame: &Interleaved8<'_>, input: [usize; 2], windows: &[CropWindow], crops: &mut [f32]) {
    let len = 3 * input[0] * input[1];
    let sample_all = |windows: &[CropWindow], slots: &mut [f32]| {
        for (window, slot) in windows.iter().zip(slots.chunks_exact_mut(len)) {
            // The slot is exactly one crop's size, the only thing `sample_into` checks.
            let _ = window.sample_into(frame, input, slot);
        }
    };
    if windows.len() < 2 {
        return sample_all(windows, crops);
    }
    let half = windows.len() / 2;
    let beside = std::thread::scope(|scope| {
        let (here, there) = crops.split_at_mut(half * len);
        let beside = std::thread::Builder::new()
            .name("inn3d-crop".into())
            .spawn_scoped(scope, move || sample_all(&windows[half..], there));
        sample_all(&windows[..half], here);
        beside.is_ok()
    });
    if !beside {
        sample_all(&windows[half..], &mut crops[half * len..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_a_detector_cannot_mean_are_refused() {
        let size = [640, 480];
        let b = |cx: f64, cy: f64, width: f64, height: f64| BoxXywh { cx, cy, width, height };
        assert!(plausible_box(&b(320.0, 240.0, 100.0, 80.0), size));
        assert!(plausible_box(&b(700.0, 240.0, 200.0, 80.0), size), "partly outside is fine");
        for bad in [b(320.0, 240.0, 1e308, 80.0), b(320.0, 240.0, 1e15, 1e15), b(1e9, 240.0, 10.0, 10.0)] {
            assert!(!plausible_box(&bad, size), "{bad:?}");
        }
        assert!(!plausible_box(&b(f64::NAN, 240.0, 10.0, 10.0), size));
        assert!(!plausible_box(&b(320.0, 240.0, 0.0, 10.0), size));
    }
}
