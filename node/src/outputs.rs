//! The node's output messages, built from a frame's results. Every message carries the input
//! image's `header` (stamp and frame_id).

use inn3d_model::skeleton::Skeleton;
use inn3d_msgs::builtin_interfaces::Duration;
use inn3d_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion, Transform, TransformStamped, Vector3};
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray, Skeleton3D, Skeleton3DArray};
use inn3d_msgs::std_msgs::{ColorRGBA, Header};
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, BoundingBox3D, Detection3D, Detection3DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D,
    Pose2D,
};
use inn3d_msgs::visualization_msgs::{Marker, MarkerArray};

use crate::pipeline::ObjectResult;

fn pose_msg(o: &ObjectResult) -> Pose {
    let p = &o.pose;
    Pose {
        position: Point { x: p.position.x, y: p.position.y, z: p.position.z },
        orientation: Quaternion { x: p.orientation.i, y: p.orientation.j, z: p.orientation.k, w: p.orientation.w },
    }
}

fn bbox_msg(o: &ObjectResult) -> BoundingBox2D {
    BoundingBox2D {
        center: Pose2D { position: Point2D { x: o.bbox.cx, y: o.bbox.cy }, theta: 0.0 },
        size_x: o.bbox.width,
        size_y: o.bbox.height,
    }
}

pub fn keypoints(header: &Header, objects: &[ObjectResult], threshold: f64) -> ObjectKeypointsArray {
    let objects = objects
        .iter()
        .map(|o| {
            let (scores, skeleton) = (o.prediction.scores.clone(), &o.skeleton);
            ObjectKeypoints {
                header: header.clone(),
                detection_id: o.detection_id.clone(),
                category: skeleton.category.clone(),
                names: skeleton.keypoint_names.clone(),
                points: o.keypoints_image.column_iter().map(|c| Point2D { x: c[0], y: c[1] }).collect(),
                visible: scores.iter().map(|&s| s as f64 >= threshold).collect(),
                scores,
                bbox: bbox_msg(o),
                confidence: o.prediction.confidence,
            }
        })
        .collect();
    ObjectKeypointsArray { header: header.clone(), objects }
}

pub fn skeletons(header: &Header, objects: &[ObjectResult]) -> Skeleton3DArray {
    let skeletons = objects
        .iter()
        .map(|o| Skeleton3D {
            header: header.clone(),
            detection_id: o.detection_id.clone(),
            category: o.skeleton.category.clone(),
            names: o.skeleton.keypoint_names.clone(),
            points: o.pose.points.column_iter().map(|c| Point { x: c[0], y: c[1], z: c[2] }).collect(),
            edges: o.skeleton.edges.iter().flat_map(|&[a, b]| [a as u32, b as u32]).collect(),
            alpha: o.prediction.params.alpha.iter().copied().collect(),
            pose: PoseWithCovariance { pose: pose_msg(o), covariance: o.pose.covariance },
            inv_focal: o.prediction.params.inv_focal,
            confidence: o.prediction.confidence,
            metric: o.pose.metric,
        })
        .collect();
    Skeleton3DArray { header: header.clone(), skeletons }
}

/// Axis-aligned extent of the 3D keypoints about the pose position.
fn extent(o: &ObjectResult) -> Vector3 {
    let pts = &o.pose.points;
    let span = |r: usize| pts.row(r).max() - pts.row(r).min();
    Vector3 { x: span(0), y: span(1), z: span(2) }
}

pub fn detections_3d(header: &Header, objects: &[ObjectResult]) -> Detection3DArray {
    let detections = objects
        .iter()
        .map(|o| Detection3D {
            header: header.clone(),
            results: vec![ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: o.class_id.clone(), score: o.detection_score },
                pose: PoseWithCovariance { pose: pose_msg(o), covariance: o.pose.covariance },
            }],
            bbox: BoundingBox3D { center: pose_msg(o), size: extent(o) },
            id: o.detection_id.clone(),
        })
        .collect();
    Detection3DArray { header: header.clone(), detections }
}

/// Per object: a LINE_LIST wireframe (id 2i) and a SPHERE_LIST of keypoints (id 2i+1) in
/// namespace `inn3d/<category>` (the object's), with a lifetime so markers of objects no longer
/// seen vanish.
pub fn markers(header: &Header, objects: &[ObjectResult], lifetime_s: f64) -> MarkerArray {
    let mut markers = Vec::new();
    for o in objects {
        let (skeleton, ns) = (&o.skeleton, format!("inn3d/{}", o.category()));
        let pts: Vec<Point> = o.pose.points.column_iter().map(|c| Point { x: c[0], y: c[1], z: c[2] }).collect();
        // Line width and sphere size: 2 % and 4 % of the skeleton's diagonal, whatever its units.
        let size = Skeleton::diagonal(&o.pose.points).max(1e-6);
        let base = Marker {
            header: header.clone(),
            ns: ns.clone(),
            lifetime: Duration::from_secs_f64(lifetime_s),
            ..Marker::default()
        };
        markers.push(Marker {
            id: marker_id(o.track_id, 0),
            r#type: Marker::LINE_LIST,
            action: Marker::ADD,
            scale: Vector3 { x: 0.02 * size, y: 0.0, z: 0.0 },
            color: ColorRGBA { r: 0.1, g: 0.6, b: 1.0, a: 1.0 },
            points: skeleton.edges.iter().flat_map(|&[a, b]| [pts[a], pts[b]]).collect(),
            ..base.clone()
        });
        markers.push(Marker {
            id: marker_id(o.track_id, 1),
            r#type: Marker::SPHERE_LIST,
            action: Marker::ADD,
            scale: Vector3 { x: 0.04 * size, y: 0.04 * size, z: 0.04 * size },
            color: ColorRGBA { r: 1.0, g: 0.3, b: 0.1, a: 1.0 },
            points: pts,
            ..base
        });
    }
    MarkerArray { markers }
}

/// Marker ids per track: the wireframe (`part` 0) and the keypoints (`part` 1).
fn marker_id(track_id: u32, part: u32) -> i32 {
    (2 * (track_id % (i32::MAX as u32 / 2)) + part) as i32
}

/// One transform per object: `<prefix>_<track id>` in the image's frame.
pub fn transforms(header: &Header, objects: &[ObjectResult], prefix: &str) -> Vec<TransformStamped> {
    objects
        .iter()
        .map(|o| {
            let p = pose_msg(o);
            TransformStamped {
                header: header.clone(),
                child_frame_id: format!("{prefix}_{}", o.track_id),
                transform: Transform {
                    translation: Vector3 { x: p.position.x, y: p.position.y, z: p.position.z },
                    rotation: p.orientation,
                },
            }
        })
        .collect()
}
