//! One frame's objects, from boxes to metric poses: each box is checked (a typed reason when it
//! is refused), cropped into one batch, run through the model, mapped back to image pixels and
//! placed in the camera frame. The node's pipeline, `inn3d predict` and `inn3d retrieve`
//! (`image_objects`) and the bag evaluation (through the node's pipeline) all lift through it, so
//! the same box gives the same object everywhere.

use std::time::Instant;

use nalgebra::Matrix2xX;

use crate::crop::{BoxXywh, CropWindow, Interleaved8};
use crate::depth::{DepthFit, DepthImage, NoDepthFit, fit_depth_scale};
use crate::error::ModelError;
use crate::metric_pose::{CameraPose, Intrinsics, camera_pose};
use crate::predict::{Prediction, Predictor};

/// A box to lift: a detector's, a person's or the whole image.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxInput {
    pub id: String,
    pub class_id: String,
    pub score: f64,
    /// Image pixels.
    pub bbox: BoxXywh,
}

impl BoxInput {
    /// The whole `size` (width, height) image as one box of `class_id`, with score 1.
    pub fn whole_image(size: [usize; 2], class_id: &str) -> BoxInput {
        let [w, h] = size.map(|v| v as f64);
        BoxInput {
            id: "0".into(),
            class_id: class_id.into(),
            score: 1.0,
            bbox: BoxXywh { cx: w / 2.0, cy: h / 2.0, width: w, height: h },
        }
    }
}

/// Which boxes are lifted and how they become metric poses.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftSettings {
    /// Classes lifted (empty: every class).
    pub class_ids: Vec<String>,
    pub min_score: f64,
    pub max_objects: usize,
    /// The crop window is the box grown by this factor to the input plane's aspect.
    pub crop_margin: f64,
    /// Size prior of the skeleton's diagonal, metres, and its relative deviation
    /// ([`crate::metric_pose`]).
    pub object_size: f64,
    pub object_size_rel_std: f64,
    /// With aligned depth, the keypoints whose heatmap score is at least this give their depth
    /// to the fit ([`crate::depth`]).
    pub depth_min_score: f32,
}

impl LiftSettings {
    /// Every finite box of any class and score, as many as given, grown by `crop_margin` (what
    /// the CLI lifts: the boxes a person or the detector chose).
    pub fn every_box(crop_margin: f64) -> LiftSettings {
        LiftSettings {
            class_ids: Vec::new(),
            min_score: f64::NEG_INFINITY,
            max_objects: usize::MAX,
            crop_margin,
            object_size: 1.0,
            object_size_rel_std: 0.25,
            depth_min_score: 0.2,
        }
    }
}

/// Why a box was not lifted. The node names each in its diagnostics as `skipped_<as_str()>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SkipReason {
    /// Its class is not in `class_ids`.
    UnknownClass,
    /// Its score is not a finite number.
    BadScore,
    /// Its score is below `min_score`.
    LowScore,
    /// Its box is empty, NaN, outside the frame or implausibly large.
    BadBox,
    /// More boxes than `max_objects`.
    TooManyObjects,
    /// The networks failed on the batch ([`Lifted::inference_error`] says why).
    InferenceError,
    /// The networks answered with a non-finite number.
    NonFiniteOutput,
}

impl SkipReason {
    /// The diagnostics key (after `skipped_`).
    pub fn as_str(self) -> &'static str {
        match self {
            SkipReason::UnknownClass => "unknown_class",
            SkipReason::BadScore => "bad_score",
            SkipReason::LowScore => "low_score",
            SkipReason::BadBox => "bad_box",
            SkipReason::TooManyObjects => "too_many_objects",
            SkipReason::InferenceError => "inference_error",
            SkipReason::NonFiniteOutput => "non_finite_output",
        }
    }
}

impl SkipReason {
    /// What the reason means, for a person reading an error.
    pub fn describe(self) -> &'static str {
        match self {
            SkipReason::UnknownClass => "its class is not one this model lifts",
            SkipReason::BadScore => "its score is not a finite number",
            SkipReason::LowScore => "its score is below the minimum",
            SkipReason::BadBox => "its box is empty, not finite, or outside what the image can hold",
            SkipReason::TooManyObjects => "more boxes than max_objects",
            SkipReason::InferenceError => "the networks failed on its batch",
            SkipReason::NonFiniteOutput => "the networks answered with a non-finite number",
        }
    }
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A box that was not lifted, and the error behind it where there is one.
#[derive(Debug, thiserror::Error)]
#[error("{reason}: {}", cause.as_ref().map_or_else(|| reason.describe().to_string(), |c| c.to_string()))]
pub struct Skipped {
    pub reason: SkipReason,
    #[source]
    pub cause: Option<ModelError>,
}

/// One lifted box.
#[derive(Debug, Clone)]
pub struct LiftedObject {
    /// The box as given (image pixels).
    pub detection: BoxXywh,
    /// The image region the network saw.
    pub window: CropWindow,
    pub prediction: Prediction,
    /// Heatmap maxima in image pixels (2×N).
    pub keypoints: Matrix2xX<f64>,
    /// The 3D skeleton projected into the image (2×N): the wireframe.
    pub reprojected: Matrix2xX<f64>,
    /// In the camera's optical frame: metric with intrinsics, else crop-plane units; with
    /// aligned depth, scaled to it where the fit succeeded.
    pub pose: CameraPose,
    /// What the frame's depth said (`None`: no depth came with the frame).
    pub depth_fit: Option<Result<DepthFit, NoDepthFit>>,
    /// The skeleton's diagonal in metres as placed: the size prior, or what depth measured.
    pub object_size: f64,
}

/// Milliseconds of one lift's steps; `None` for a step that did not run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LiftTimes {
    /// Checking the boxes and sampling the crops (runs when a box is accepted).
    pub crop_ms: Option<f64>,
    /// The model's whole call; its estimator graph; decoding, interpreter and projection.
    pub inference_ms: Option<f64>,
    pub estimator_ms: Option<f64>,
    pub lift_ms: Option<f64>,
    /// Placing each skeleton in the camera frame.
    pub pose_ms: Option<f64>,
}

/// What one frame's boxes gave: one entry per box, in order.
#[derive(Debug)]
pub struct Lifted {
    pub objects: Vec<Result<LiftedObject, Skipped>>,
    /// Why the batch failed, when it did (its boxes are [`SkipReason::InferenceError`]).
    pub inference_error: Option<ModelError>,
    pub times: LiftTimes,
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

/// A model and the batch buffer its crops are sampled into, reused frame after frame.
pub struct Lifter {
    predictor: Predictor,
    crops: Vec<f32>,
}

impl Lifter {
    pub fn new(predictor: Predictor) -> Lifter {
        Lifter { predictor, crops: Vec::new() }
    }

    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }

    /// For the runtime settings the predictor holds (mirror averaging, refinement).
    pub fn predictor_mut(&mut self) -> &mut Predictor {
        &mut self.predictor
    }

    /// How many of `boxes` `settings` accept for a `size` (width, height) frame: the objects a
    /// [`Lifter::lift`] of them will try (lifted, or refused by the networks).
    pub fn accepted(&self, boxes: &[BoxInput], settings: &LiftSettings, size: [usize; 2]) -> usize {
        accept(boxes, settings, size, self.predictor.plane_size()).filter(Result::is_ok).count()
    }

    /// Lifts every box of `frame` that `settings` accept, in one batch; `intrinsics` make the
    /// poses metric, and `depth` (registered to `frame`) scales them to what it measured.
    pub fn lift(
        &mut self,
        frame: &Interleaved8<'_>,
        boxes: &[BoxInput],
        settings: &LiftSettings,
        intrinsics: Option<Intrinsics>,
        depth: Option<&DepthImage<'_>>,
    ) -> Lifted {
        let started = Instant::now();
        let plane = self.predictor.plane_size();
        let windows: Vec<Result<CropWindow, Skipped>> =
            accept(boxes, settings, [frame.width, frame.height], plane).collect();
        let accepted: Vec<CropWindow> = windows.iter().filter_map(|w| w.as_ref().ok().copied()).collect();
        let mut times = LiftTimes::default();
        if accepted.is_empty() {
            return Lifted { objects: refuse_all(windows, SkipReason::BadBox), inference_error: None, times };
        }
        let input = self.predictor.input_size();
        self.crops.resize(accepted.len() * 3 * input[0] * input[1], 0.0);
        sample_crops(frame, input, &accepted, &mut self.crops);
        let inferred = Instant::now();
        times.crop_ms = Some(ms(inferred - started));
        let predictions = match self.predictor.predict(&self.crops, accepted.len()) {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!(error = %crate::error::Chain(&e), "inference failed");
                let objects = refuse_all(windows, SkipReason::InferenceError);
                return Lifted { objects, inference_error: Some(e), times };
            }
        };
        times.inference_ms = Some(ms(inferred.elapsed()));
        let stage = self.predictor.last_stage_times();
        (times.estimator_ms, times.lift_ms) = (Some(stage.estimator_ms), Some(stage.lift_ms));
        let posed = Instant::now();
        let mut predictions = predictions.into_iter();
        let objects = boxes
            .iter()
            .zip(windows)
            .map(|(b, window)| {
                let window = window?;
                let prediction = predictions.next().expect("one prediction per accepted box").map_err(|e| {
                    tracing::debug!(id = %b.id, error = %e, "model output rejected");
                    Skipped { reason: SkipReason::NonFiniteOutput, cause: Some(e) }
                })?;
                Ok(place(b.bbox, window, prediction, settings, intrinsics, depth))
            })
            .collect();
        times.pose_ms = Some(ms(posed.elapsed()));
        Lifted { objects, inference_error: None, times }
    }
}

/// Every box refused: for its own reason, or (an accepted one) for `batch_reason`.
fn refuse_all(
    windows: Vec<Result<CropWindow, Skipped>>,
    batch_reason: SkipReason,
) -> Vec<Result<LiftedObject, Skipped>> {
    let refused = |w: Result<CropWindow, Skipped>| w.err().unwrap_or(Skipped { reason: batch_reason, cause: None });
    windows.into_iter().map(|w| Err(refused(w))).collect()
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Each box's crop window, or why it is refused, in order: its class, its score, its box, then
/// the object budget (a refused box does not use it).
fn accept<'a>(
    boxes: &'a [BoxInput],
    settings: &'a LiftSettings,
    size: [usize; 2],
    plane: [usize; 2],
) -> impl Iterator<Item = Result<CropWindow, Skipped>> + 'a {
    let refuse = |reason| Err(Skipped { reason, cause: None });
    let mut kept = 0usize;
    boxes.iter().map(move |b| {
        if !settings.class_ids.is_empty() && !settings.class_ids.contains(&b.class_id) {
            return refuse(SkipReason::UnknownClass);
        }
        if !b.score.is_finite() {
            return refuse(SkipReason::BadScore);
        }
        if b.score < settings.min_score {
            return refuse(SkipReason::LowScore);
        }
        if !plausible_box(&b.bbox, size) {
            tracing::debug!(id = %b.id, bbox = ?b.bbox, "box outside what the image can hold");
            return refuse(SkipReason::BadBox);
        }
        if kept >= settings.max_objects {
            return refuse(SkipReason::TooManyObjects);
        }
        let window = CropWindow::new(b.bbox, settings.crop_margin, plane, size).map_err(|e| {
            tracing::debug!(id = %b.id, error = %e, "box skipped");
            Skipped { reason: SkipReason::BadBox, cause: Some(e) }
        })?;
        kept += 1;
        Ok(window)
    })
}

/// A prediction mapped back to image pixels and placed in the camera frame: at the size prior,
/// then scaled to the depth where there is some.
fn place(
    detection: BoxXywh,
    window: CropWindow,
    prediction: Prediction,
    settings: &LiftSettings,
    intrinsics: Option<Intrinsics>,
    depth: Option<&DepthImage<'_>>,
) -> LiftedObject {
    let mut pose = camera_pose(&prediction, &window, intrinsics, settings.object_size, settings.object_size_rel_std);
    let keypoints = window.plane_to_image(&prediction.keypoints_2d);
    let depth_fit = depth.map(|d| fit_depth_scale(d, &pose, &keypoints, &prediction.scores, settings.depth_min_score));
    let mut object_size = settings.object_size;
    if let Some(Ok(fit)) = &depth_fit {
        pose = pose.scaled(fit.scale, fit.rel_std);
        object_size *= fit.scale;
    }
    LiftedObject {
        detection,
        keypoints,
        reprojected: window.plane_to_image(&prediction.projected),
        window,
        prediction,
        pose,
        depth_fit,
        object_size,
    }
}

/// Samples each window's crop into its slot of `crops` (one batch): with two or more, the second
/// half on a scoped thread beside this one, since the crops are independent and the inference
/// threads are idle meanwhile (`node/benches/dds_latency.rs`: the crop was most of a four-object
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

    fn b(cx: f64, cy: f64, width: f64, height: f64) -> BoxXywh {
        BoxXywh { cx, cy, width, height }
    }

    #[test]
    fn boxes_a_detector_cannot_mean_are_refused() {
        let size = [640, 480];
        assert!(plausible_box(&b(320.0, 240.0, 100.0, 80.0), size));
        assert!(plausible_box(&b(700.0, 240.0, 200.0, 80.0), size), "partly outside is fine");
        for bad in [b(320.0, 240.0, 1e308, 80.0), b(320.0, 240.0, 1e15, 1e15), b(1e9, 240.0, 10.0, 10.0)] {
            assert!(!plausible_box(&bad, size), "{bad:?}");
        }
        assert!(!plausible_box(&b(f64::NAN, 240.0, 10.0, 10.0), size));
        assert!(!plausible_box(&b(320.0, 240.0, 0.0, 10.0), size));
    }

    #[test]
    fn each_box_gets_its_window_or_its_reason_and_refused_boxes_use_no_budget() {
        let settings = LiftSettings {
            class_ids: vec!["chair".into()],
            min_score: 0.3,
            max_objects: 2,
            ..LiftSettings::every_box(1.0)
        };
        let input =
            |class: &str, score: f64, bbox: BoxXywh| BoxInput { id: "x".into(), class_id: class.into(), score, bbox };
        let good = b(320.0, 240.0, 100.0, 80.0);
        let boxes = [
            input("sofa", 0.9, good),
            input("chair", f64::NAN, good),
            input("chair", 0.1, good),
            input("chair", 0.9, b(320.0, 240.0, -1.0, 80.0)),
            input("chair", 0.9, good),
            input("chair", 0.5, good),
            input("chair", 0.9, good),
        ];
        let got: Vec<_> =
            accept(&boxes, &settings, [640, 480], [240, 320]).map(|w| w.map(|_| ()).map_err(|s| s.reason)).collect();
        use SkipReason::*;
        assert_eq!(
            got,
            vec![Err(UnknownClass), Err(BadScore), Err(LowScore), Err(BadBox), Ok(()), Ok(()), Err(TooManyObjects)]
        );
    }
}
