//! `inn3d_bag eval`: a recorded bag through the live node's pipeline, message by message in the
//! bag's order (the same decoding, time sync, crops, batched inference and output messages), with
//! the answers scored against the ground truth topics when the bag has them. Every message that
//! cannot be used is counted by reason in the report; nothing stops the evaluation but a bag
//! that cannot be opened.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use inn3d_model::metrics;
use inn3d_model::plot::{LinePlot, Series};
use inn3d_msgs::RosMessage;
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray, Skeleton3D, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use inn3d_msgs::vision_msgs::Detection2DArray;
use nalgebra::{Matrix2xX, Matrix3xX, Quaternion, UnitQuaternion, Vector3};

mod setup;

use serde::Serialize;
pub use setup::{EvalSetupError, eval_pipeline};

use crate::bag::{Bag, BagMessage, ReadSummary, Storage};
use crate::image::encode_rgb8;
use crate::outputs;
use crate::pipeline::Pipeline;
use crate::reason::{Input, Reason};
use crate::sync::{ApproximateSync, SyncEvent};
use inn3d_model::metric_pose::Intrinsics;

/// The topics evaluation reads (absolute names, as rosbag2 records them).
#[derive(Debug, Clone)]
pub struct EvalTopics {
    /// sensor_msgs/Image or sensor_msgs/CompressedImage (jpeg, png).
    pub image: String,
    pub detections: String,
    pub camera_info: String,
    pub truth_keypoints: String,
    pub truth_skeletons: String,
}

impl Default for EvalTopics {
    fn default() -> Self {
        Self {
            image: "/image".into(),
            detections: "/detections".into(),
            camera_info: "/camera_info".into(),
            truth_keypoints: "/ground_truth/keypoints".into(),
            truth_skeletons: "/ground_truth/skeletons".into(),
        }
    }
}

/// One object's answer, and its scores where the bag has ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectReport {
    pub detection_id: String,
    pub keypoints: Vec<[f64; 2]>,
    pub scores: Vec<f32>,
    pub points_3d: Vec<[f64; 3]>,
    pub orientation_xyzw: [f64; 4],
    pub confidence: f32,
    pub pck: Option<f64>,
    pub rmse_aligned: Option<f64>,
    pub rotation_error_deg: Option<f64>,
    /// How far the object's front is turned about its up axis from the truth's (the paper's
    /// azimuth error, from the two orientations).
    pub azimuth_error_deg: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    pub stamp_ns: i64,
    pub frame_id: String,
    pub objects: Vec<ObjectReport>,
}

/// Means over the objects that have ground truth.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Metrics {
    pub objects_with_truth: usize,
    pub pck_0_1: Option<f64>,
    pub rmse_aligned: Option<f64>,
    pub rotation_within_30deg: Option<f64>,
    pub rotation_median_deg: Option<f64>,
    /// Mean recall of the aligned 3D RMSE over thresholds 0 … 0.5 (the paper's average recall, %).
    pub rmse_average_recall: Option<f64>,
    pub azimuth_within_30deg: Option<f64>,
    pub azimuth_median_deg: Option<f64>,
}

/// Processing time per frame (decoding, crops, inference, output messages), milliseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Latency {
    pub p50_ms: Option<f64>,
    pub p90_ms: Option<f64>,
    pub p99_ms: Option<f64>,
    pub max_ms: Option<f64>,
    /// In the order of `frame_reports`.
    pub per_frame_ms: Vec<f64>,
}

impl Latency {
    fn of(per_frame_ms: Vec<f64>) -> Latency {
        let mut sorted = per_frame_ms.clone();
        sorted.sort_by(f64::total_cmp);
        let at = |p: f64| (!sorted.is_empty()).then(|| sorted[((sorted.len() - 1) as f64 * p).round() as usize]);
        Latency { p50_ms: at(0.5), p90_ms: at(0.9), p99_ms: at(0.99), max_ms: sorted.last().copied(), per_frame_ms }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub bag: String,
    pub storage: Storage,
    pub model: String,
    pub backend: String,
    pub read: ReadSummary,
    pub images: u64,
    pub frames: usize,
    pub objects: usize,
    /// Messages and detections not used, by reason (`unused_topic:<name>` for topics not read).
    pub skipped: BTreeMap<String, u64>,
    pub metrics: Metrics,
    /// Wall-clock cost of the frames here (not part of the answers: it differs run to run).
    pub latency: Latency,
    pub frame_reports: Vec<FrameReport>,
}

/// Runs `bag` through `pipeline`; `progress` is called with the message count so far.
pub fn evaluate(
    bag: &Bag,
    bag_name: &str,
    pipeline: &mut Pipeline,
    topics: &EvalTopics,
    use_detections: bool,
    mut progress: impl FnMut(u64),
) -> Result<EvalReport, crate::bag::BagError> {
    let mut state = State {
        sync: ApproximateSync::new(pipeline.config().sync_slop, pipeline.config().sync_queue_size)
            .with_max_stamp_skew(pipeline.config().max_stamp_skew),
        intrinsics: None,
        images: 0,
        last_image_stamp: None,
        skipped: BTreeMap::new(),
        answers: Vec::new(),
        latency_ms: Vec::new(),
        truth_2d: BTreeMap::new(),
        truth_3d: BTreeMap::new(),
    };
    let read = bag.read(|m| {
        state.message(m, pipeline, topics, use_detections);
        progress(1);
    })?;
    let pending = state.sync.len();
    if pending > 0 {
        state.skip(Reason::UnpairedAtEnd, pending as u64);
    }
    let frame_reports: Vec<FrameReport> = state.answers.iter().map(|(k, s)| state.score(k, s)).collect();
    let scored: Vec<&ObjectReport> =
        frame_reports.iter().flat_map(|f| &f.objects).filter(|o| o.pck.is_some()).collect();
    Ok(EvalReport {
        bag: bag_name.into(),
        storage: bag.storage,
        model: pipeline.predictor().model().category.clone(),
        backend: pipeline.predictor().backend().into(),
        read,
        images: state.images,
        frames: frame_reports.len(),
        objects: frame_reports.iter().map(|f| f.objects.len()).sum(),
        skipped: state.skipped,
        metrics: metrics_of(&scored),
        latency: Latency::of(state.latency_ms),
        frame_reports,
    })
}

struct State {
    sync: ApproximateSync<Image, Detection2DArray>,
    intrinsics: Option<Intrinsics>,
    images: u64,
    last_image_stamp: Option<i64>,
    skipped: BTreeMap<String, u64>,
    answers: Vec<(ObjectKeypointsArray, Skeleton3DArray)>,
    latency_ms: Vec<f64>,
    truth_2d: BTreeMap<i64, ObjectKeypointsArray>,
    truth_3d: BTreeMap<i64, Skeleton3DArray>,
}

impl State {
    fn skip(&mut self, reason: Reason, n: u64) {
        *self.skipped.entry(reason.key()).or_default() += n;
    }

    /// Decodes `m` as `M` when it is of that type; a wrong type or bad CDR is counted.
    fn decode<M: RosMessage>(&mut self, m: &BagMessage<'_>, what: Input) -> Option<M> {
        if m.type_name != M::TYPE_NAME {
            self.skip(Reason::UnsupportedType { topic: m.topic.to_string(), type_name: m.type_name.to_string() }, 1);
            return None;
        }
        M::from_cdr(m.data).map_err(|_| self.skip(Reason::CorruptCdr(what), 1)).ok()
    }

    fn message(&mut self, m: BagMessage<'_>, pipeline: &mut Pipeline, topics: &EvalTopics, use_detections: bool) {
        let mut events = Vec::new();
        if m.topic == topics.image {
            let image = if m.type_name == CompressedImage::TYPE_NAME {
                self.decode::<CompressedImage>(&m, Input::Image).and_then(|c| self.decompress(c))
            } else {
                self.decode::<Image>(&m, Input::Image)
            };
            let Some(image) = image else { return };
            self.images += 1;
            let stamp = image.header.stamp.as_nanos();
            if self.last_image_stamp.is_some_and(|last| stamp < last) {
                self.skip(Reason::OutOfOrderImage, 1);
            }
            self.last_image_stamp = Some(stamp);
            if use_detections {
                self.sync.push_image(stamp, image, &mut events);
            } else {
                self.frame(pipeline, &image, None);
            }
        } else if m.topic == topics.detections {
            if let Some(d) = self.decode::<Detection2DArray>(&m, Input::Detections)
                && use_detections
            {
                self.sync.push_detections(d.header.stamp.as_nanos(), d, &mut events);
            }
        } else if m.topic == topics.camera_info {
            if let Some(info) = self.decode::<CameraInfo>(&m, Input::CameraInfo) {
                self.intrinsics = Intrinsics::from_k(&info.k);
                if self.intrinsics.is_none() {
                    self.skip(Reason::CameraInfoInvalid, 1);
                }
            }
        } else if m.topic == topics.truth_keypoints {
            if let Some(t) = self.decode::<ObjectKeypointsArray>(&m, Input::GroundTruth) {
                self.truth_2d.insert(t.header.stamp.as_nanos(), t);
            }
        } else if m.topic == topics.truth_skeletons {
            if let Some(t) = self.decode::<Skeleton3DArray>(&m, Input::GroundTruth) {
                self.truth_3d.insert(t.header.stamp.as_nanos(), t);
            }
        } else {
            self.skip(Reason::UnusedTopic(m.topic.to_string()), 1);
        }
        for event in events {
            match event {
                SyncEvent::Pair(image, detections) => self.frame(pipeline, &image, Some(&detections)),
                unpaired => Reason::of_sync(&unpaired).into_iter().for_each(|reason| self.skip(reason, 1)),
            }
        }
    }

    fn decompress(&mut self, c: CompressedImage) -> Option<Image> {
        match image::load_from_memory(&c.data) {
            Ok(img) => {
                let rgb = img.into_rgb8();
                let (w, h) = rgb.dimensions();
                Some(encode_rgb8(c.header, w as usize, h as usize, rgb.into_raw()))
            }
            Err(_) => {
                self.skip(Reason::CompressedImageUndecodable(c.format.clone()), 1);
                None
            }
        }
    }

    fn frame(&mut self, pipeline: &mut Pipeline, image: &Image, detections: Option<&Detection2DArray>) {
        let start = Instant::now();
        let result = match pipeline.process_message(image, detections, self.intrinsics) {
            Ok(result) => result,
            Err(e) => return self.skip(Reason::from(&e), 1),
        };
        for (reason, n) in &result.skipped {
            self.skip(Reason::Skipped(*reason), *n);
        }
        let config = pipeline.config();
        let header = &image.header;
        let keypoints = outputs::keypoints(header, &result.objects, config.keypoint_score_threshold);
        self.answers.push((keypoints, outputs::skeletons(header, &result.objects)));
        self.latency_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }

    fn score(&self, keypoints: &ObjectKeypointsArray, skeletons: &Skeleton3DArray) -> FrameReport {
        let stamp = keypoints.header.stamp.as_nanos();
        let truth_2d = self.truth_2d.get(&stamp);
        let truth_3d = self.truth_3d.get(&stamp);
        let find_2d = |id: &str| truth_2d.and_then(|t| t.objects.iter().find(|o| o.detection_id == id));
        let find_3d = |id: &str| truth_3d.and_then(|t| t.skeletons.iter().find(|o| o.detection_id == id));
        let objects = keypoints
            .objects
            .iter()
            .zip(&skeletons.skeletons)
            .map(|(k, s)| {
                let q = &s.pose.pose.orientation;
                let truth = find_3d(&k.detection_id);
                let (rmse, rotation) = truth.map(|t| score_3d(s, t)).unzip();
                ObjectReport {
                    detection_id: k.detection_id.clone(),
                    keypoints: k.points.iter().map(|p| [p.x, p.y]).collect(),
                    scores: k.scores.clone(),
                    points_3d: s.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
                    orientation_xyzw: [q.x, q.y, q.z, q.w],
                    confidence: s.confidence,
                    pck: find_2d(&k.detection_id).map(|t| pck(k, t)),
                    rmse_aligned: rmse,
                    rotation_error_deg: rotation,
                    azimuth_error_deg: truth.map(|t| azimuth_error_deg(s, t)),
                }
            })
            .collect();
        FrameReport { stamp_ns: stamp, frame_id: keypoints.header.frame_id.clone(), objects }
    }
}

/// PCK@0.1 of the bounding box of the true keypoints (the paper's 2D metric).
pub fn pck(answer: &ObjectKeypoints, truth: &ObjectKeypoints) -> f64 {
    let m = |o: &ObjectKeypoints| Matrix2xX::from_fn(o.points.len(), |r, c| [o.points[c].x, o.points[c].y][r]);
    let gt = m(truth);
    let extent = |r: usize| gt.row(r).max() - gt.row(r).min();
    metrics::pck(&m(answer), &gt, &vec![true; gt.ncols()], [extent(0), extent(1)], 0.1)
}

fn orientation(s: &Skeleton3D) -> UnitQuaternion<f64> {
    let o = &s.pose.pose.orientation;
    UnitQuaternion::from_quaternion(Quaternion::new(o.w, o.x, o.y, o.z))
}

/// The azimuth error: the truth's front (+z of the object frame: y up, z to the front) seen in
/// the answer's object frame, and its heading about the up axis. Zero when the two agree up to
/// a tilt; 180 when the answer faces the other way.
fn azimuth_error_deg(answer: &Skeleton3D, truth: &Skeleton3D) -> f64 {
    let front = (orientation(answer).inverse() * orientation(truth)) * Vector3::z();
    front.x.atan2(front.z).abs().to_degrees()
}

/// Similarity-aligned 3D keypoint RMSE and rotation error in degrees.
fn score_3d(answer: &Skeleton3D, truth: &Skeleton3D) -> (f64, f64) {
    let m =
        |s: &Skeleton3D| Matrix3xX::from_fn(s.points.len(), |r, c| [s.points[c].x, s.points[c].y, s.points[c].z][r]);
    let rotation = orientation(answer).angle_to(&orientation(truth)).to_degrees();
    (metrics::keypoint_rmse_aligned(&m(answer), &m(truth)), rotation)
}

fn metrics_of(scored: &[&ObjectReport]) -> Metrics {
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let sorted = |f: fn(&ObjectReport) -> Option<f64>| {
        let mut v: Vec<f64> = scored.iter().filter_map(|o| f(o)).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let within_30 = |v: &[f64]| mean(v.iter().map(|&r| f64::from(u8::from(r <= 30.0))).collect());
    let (rotations, azimuths) = (sorted(|o| o.rotation_error_deg), sorted(|o| o.azimuth_error_deg));
    let rmse = sorted(|o| o.rmse_aligned);
    Metrics {
        objects_with_truth: scored.len(),
        pck_0_1: mean(scored.iter().filter_map(|o| o.pck).collect()),
        rmse_aligned: mean(rmse.clone()),
        rotation_within_30deg: within_30(&rotations),
        rotation_median_deg: rotations.get(rotations.len() / 2).copied(),
        rmse_average_recall: (!rmse.is_empty()).then(|| metrics::average_recall(&rmse, &metrics::rmse_thresholds())),
        azimuth_within_30deg: within_30(&azimuths),
        azimuth_median_deg: azimuths.get(azimuths.len() / 2).copied(),
    }
}

/// Writes `errors_over_time.png` (per frame: mean PCK@0.1 and aligned 3D RMSE of its objects
/// with truth, against the frame's time in the bag), `angles_over_time.png` (rotation and
/// azimuth error) and `rmse_recall.png` (the RMSE–recall curve) into `dir`; the files written.
/// A bag without ground truth has nothing to plot.
pub fn write_plots(report: &EvalReport, dir: &Path) -> Result<Vec<PathBuf>, inn3d_model::ModelError> {
    std::fs::create_dir_all(dir).map_err(inn3d_model::error::io_error(dir))?;
    let t0 = report.frame_reports.first().map_or(0, |f| f.stamp_ns);
    let over_time = |f: fn(&ObjectReport) -> Option<f64>| -> Vec<(f64, f64)> {
        report
            .frame_reports
            .iter()
            .filter_map(|frame| {
                let v: Vec<f64> = frame.objects.iter().filter_map(f).collect();
                (!v.is_empty()).then(|| ((frame.stamp_ns - t0) as f64 * 1e-9, v.iter().sum::<f64>() / v.len() as f64))
            })
            .collect()
    };
    let series = |name: &str, points: Vec<(f64, f64)>| Series { name: name.into(), points };
    let mut written = Vec::new();
    let mut plot = |file: &str, title: &str, x: &str, y: &str, lines: Vec<Series>| {
        if lines.iter().all(|s| s.points.is_empty()) {
            return Ok(());
        }
        let path = dir.join(file);
        LinePlot { title, x_label: x, y_label: y, log_y: false, series: &lines }.write_png(&path)?;
        written.push(path);
        Ok::<(), inn3d_model::ModelError>(())
    };
    plot(
        "errors_over_time.png",
        "2D and 3D error per frame",
        "bag time (s)",
        "PCK@0.1 / aligned 3D RMSE",
        vec![series("PCK@0.1", over_time(|o| o.pck)), series("aligned 3D RMSE", over_time(|o| o.rmse_aligned))],
    )?;
    plot(
        "angles_over_time.png",
        "Orientation error per frame",
        "bag time (s)",
        "degrees",
        vec![
            series("rotation error", over_time(|o| o.rotation_error_deg)),
            series("azimuth error", over_time(|o| o.azimuth_error_deg)),
        ],
    )?;
    let rmse: Vec<f64> = report.frame_reports.iter().flat_map(|f| &f.objects).filter_map(|o| o.rmse_aligned).collect();
    if !rmse.is_empty() {
        let thresholds = metrics::rmse_thresholds();
        let recall = metrics::recall_curve(&rmse, &thresholds);
        let points = thresholds.into_iter().zip(recall).collect();
        plot(
            "rmse_recall.png",
            "3D RMSE-recall",
            "aligned 3D RMSE threshold",
            "recall",
            vec![series("3D-INN", points)],
        )?;
    }
    Ok(written)
}
