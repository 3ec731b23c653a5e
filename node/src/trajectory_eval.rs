//! A node's answers along a rendered camera path (`scene::SceneMaker::with_trajectory`), scored
//! frame by frame against the path's exact truth (`inn3d_model::eval::steadiness`): what
//! `benches/pose_filter.rs` tabulates and `tests/steady_poses.rs` checks. No transport: the
//! frames go straight into [`Inn3dNode`], each processed as it arrives.

use std::collections::BTreeMap;

use inn3d_model::camera::angles_from_rotation;
use inn3d_model::eval::steadiness::{PathRow, Steadiness, TrackFrame, lag_frames, steadiness};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::inn3d_msgs::{Skeleton3D, Skeleton3DArray};
use inn3d_msgs::std_msgs::Header;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::frame_input::InputFrame;
use crate::node::{Frame, FrameOutput, FrameSink, Inn3dNode, SendError};
use crate::scene::{SceneError, SceneMaker};

/// The rotation convention's level camera (elevation near π): the hint that picks the Euler
/// decomposition an azimuth is read from.
const ELEVATION_HINT: f64 = std::f64::consts::PI + 0.2;

/// Keeps the skeletons a node sends.
#[derive(Default)]
struct Skeletons(Vec<Skeleton3DArray>);

impl FrameSink for Skeletons {
    fn wants_debug_image(&self) -> bool {
        false
    }

    fn send(&mut self, _frame: &Frame, output: FrameOutput) -> Result<(), SendError> {
        self.0.push(output.skeletons);
        Ok(())
    }
}

/// What a node answered along a path, and the truth of every frame.
pub struct PathRun {
    pub answers: Vec<Skeleton3DArray>,
    pub truth: Vec<Skeleton3DArray>,
}

/// Feeds `frames` frames of `scenes` to `node`, stamped at `rate` Hz from 1 s.
pub fn run_path(
    node: &mut Inn3dNode,
    scenes: &mut SceneMaker,
    frames: usize,
    rate: f64,
) -> Result<PathRun, SceneError> {
    let mut sink = Skeletons::default();
    let mut truth = Vec::with_capacity(frames);
    for k in 0..frames {
        let stamp = Time::from_nanos(1_000_000_000 + (k as f64 / rate * 1e9) as i64);
        let scene = scenes.next(&Header { stamp, frame_id: "camera_optical_frame".into() })?;
        node.on_detections(scene.detections);
        let sequence = node.images_received();
        node.on_image(InputFrame::Dds(scene.image, sequence));
        if let Some(frame) = node.take_frame() {
            node.on_frame(frame, &mut sink);
        }
        truth.push(scene.skeletons);
    }
    Ok(PathRun { answers: sink.0, truth })
}

impl PathRun {
    /// Objects per frame.
    pub fn objects(&self) -> usize {
        self.truth.first().map_or(0, |t| t.skeletons.len())
    }

    /// Object `o`'s answers (None where a frame had none for its detection) and truth.
    pub fn series(&self, o: usize) -> (Vec<Option<TrackFrame>>, Vec<TrackFrame>) {
        let by_stamp: BTreeMap<i64, &Skeleton3DArray> =
            self.answers.iter().map(|a| (a.header.stamp.as_nanos(), a)).collect();
        let answers = self
            .truth
            .iter()
            .map(|t| {
                let id = &t.skeletons[o].detection_id;
                let answer = by_stamp.get(&t.header.stamp.as_nanos())?;
                answer.skeletons.iter().find(|s| &s.detection_id == id).map(|s| track_frame(s, false))
            })
            .collect();
        (answers, self.truth.iter().map(|t| track_frame(&t.skeletons[o], true)).collect())
    }

    pub fn steadiness(&self, o: usize) -> Steadiness {
        let (answers, truth) = self.series(o);
        steadiness(&answers, &truth)
    }
}

/// Object `o` along `path`, a node without the filter (`raw`) against one with it: both scored
/// against the truth, and the filtered answers' lag behind the raw ones.
pub fn path_row(path: &str, o: usize, raw: &PathRun, filtered: &PathRun) -> PathRow {
    PathRow {
        path: path.into(),
        object: o,
        raw: raw.steadiness(o),
        filtered: filtered.steadiness(o),
        lag_frames: lag_frames(&filtered.series(o).0, &raw.series(o).0),
    }
}

/// A skeleton's azimuth and centroid. The truth's points are in the object frame with its `T`
/// as the position, so its centroid is `R·mean(Y) + T`; a node's answer is already placed.
fn track_frame(s: &Skeleton3D, object_frame: bool) -> TrackFrame {
    let q = &s.pose.pose.orientation;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z));
    let azimuth = angles_from_rotation(q.to_rotation_matrix().matrix(), ELEVATION_HINT).azimuth;
    let p = &s.pose.pose.position;
    let mut position = Vector3::new(p.x, p.y, p.z);
    if object_frame {
        let n = s.points.len().max(1) as f64;
        let mean = s.points.iter().fold(Vector3::zeros(), |m, c| m + Vector3::new(c.x, c.y, c.z)) / n;
        position += q * mean;
    }
    TrackFrame { azimuth, position }
}
