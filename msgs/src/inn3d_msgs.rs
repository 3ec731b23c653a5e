//! inn3d_msgs: the node's own outputs (`.msg` files in `ros/inn3d_msgs/msg/`).

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Point, PoseWithCovariance};
use crate::std_msgs::Header;
use crate::vision_msgs::{BoundingBox2D, Point2D};

/// inn3d_msgs/msg/ObjectKeypoints: the 2D keypoints of one object, in image pixels.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectKeypoints {
    pub header: Header,
    pub detection_id: String,
    pub category: String,
    pub names: Vec<String>,
    pub points: Vec<Point2D>,
    pub scores: Vec<f32>,
    pub visible: Vec<bool>,
    pub bbox: BoundingBox2D,
    pub confidence: f32,
}

/// inn3d_msgs/msg/ObjectKeypointsArray.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectKeypointsArray {
    pub header: Header,
    pub objects: Vec<ObjectKeypoints>,
}

/// inn3d_msgs/msg/Skeleton3D: one object's 3D skeleton and pose in the camera frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Skeleton3D {
    pub header: Header,
    pub detection_id: String,
    pub category: String,
    pub names: Vec<String>,
    pub points: Vec<Point>,
    pub edges: Vec<u32>,
    pub alpha: Vec<f64>,
    pub pose: PoseWithCovariance,
    pub inv_focal: f64,
    pub confidence: f32,
    pub metric: bool,
}

/// inn3d_msgs/msg/Skeleton3DArray.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Skeleton3DArray {
    pub header: Header,
    pub skeletons: Vec<Skeleton3D>,
}
