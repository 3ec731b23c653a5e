//! ROS 2 message types used by inn3d: serde structs with fields in ROS 2 IDL order, so that CDR
//! (the DDS wire format) of these structs is byte-compatible with real ROS 2 (checked against the
//! independent `rosbags` serializer in `tests/cdr_interop.rs`). The standard packages we use are
//! here as well as our own `inn3d_msgs`, whose `.msg` files, `package.xml` and `CMakeLists.txt`
//! in `ros/inn3d_msgs/` build with colcon for C++ and Python users.

pub mod builtin_interfaces;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod inn3d_msgs;
pub mod lifecycle_msgs;
pub mod rosgraph_msgs;
pub mod schema;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod vision_msgs;
pub mod visualization_msgs;

use serde::{Serialize, de::DeserializeOwned};

/// Errors at this crate's edge.
#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    #[error("CDR encoding of {type_name}: {reason}")]
    Encode { type_name: &'static str, reason: String },
    #[error("CDR decoding of {type_name}: {reason}")]
    Decode { type_name: &'static str, reason: String },
}

/// A ROS 2 message type and its names.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// `package/msg/Name`.
    const TYPE_NAME: &'static str;

    /// The DDS type name, `package::msg::dds_::Name_`.
    fn dds_type_name() -> String {
        let (pkg, name) = Self::TYPE_NAME.split_once("/msg/").expect("TYPE_NAME is pkg/msg/Name");
        format!("{pkg}::msg::dds_::{name}_")
    }

    /// Little-endian CDR with its 4-byte encapsulation header, as DDS and rosbag2 store it.
    fn to_cdr(&self) -> Result<Vec<u8>, MsgError> {
        cdr::serialize::<_, _, cdr::CdrLe>(self, cdr::Infinite)
            .map_err(|e| MsgError::Encode { type_name: Self::TYPE_NAME, reason: e.to_string() })
    }

    /// Decodes CDR with its encapsulation header (either endianness). Every length field is
    /// checked against the bytes that follow before anything is allocated, so a hostile message
    /// costs at most its own size (`cdr_encoding`, a slice deserializer).
    fn from_cdr(bytes: &[u8]) -> Result<Self, MsgError> {
        let error = |reason: String| MsgError::Decode { type_name: Self::TYPE_NAME, reason };
        let Some((header, body)) = bytes.split_at_checked(4) else {
            return Err(error(format!("{} bytes: shorter than the encapsulation header", bytes.len())));
        };
        let decoded = match [header[0], header[1]] {
            [0x00, 0x01] => cdr_encoding::from_bytes::<Self, byteorder::LittleEndian>(body),
            [0x00, 0x00] => cdr_encoding::from_bytes::<Self, byteorder::BigEndian>(body),
            other => return Err(error(format!("encapsulation {other:02x?} is not plain CDR (00 00 or 00 01)"))),
        };
        decoded.map(|(message, _)| message).map_err(|e| error(e.to_string()))
    }
}

macro_rules! ros_message {
    ($($t:path => $name:literal),* $(,)?) => {
        $(impl RosMessage for $t { const TYPE_NAME: &'static str = $name; })*
    };
}

ros_message! {
    builtin_interfaces::Time => "builtin_interfaces/msg/Time",
    builtin_interfaces::Duration => "builtin_interfaces/msg/Duration",
    rosgraph_msgs::Clock => "rosgraph_msgs/msg/Clock",
    std_msgs::Header => "std_msgs/msg/Header",
    std_msgs::ColorRGBA => "std_msgs/msg/ColorRGBA",
    sensor_msgs::Image => "sensor_msgs/msg/Image",
    sensor_msgs::CompressedImage => "sensor_msgs/msg/CompressedImage",
    sensor_msgs::RegionOfInterest => "sensor_msgs/msg/RegionOfInterest",
    sensor_msgs::CameraInfo => "sensor_msgs/msg/CameraInfo",
    geometry_msgs::Point => "geometry_msgs/msg/Point",
    geometry_msgs::Vector3 => "geometry_msgs/msg/Vector3",
    geometry_msgs::Quaternion => "geometry_msgs/msg/Quaternion",
    geometry_msgs::Pose => "geometry_msgs/msg/Pose",
    geometry_msgs::PoseWithCovariance => "geometry_msgs/msg/PoseWithCovariance",
    geometry_msgs::Transform => "geometry_msgs/msg/Transform",
    geometry_msgs::TransformStamped => "geometry_msgs/msg/TransformStamped",
    vision_msgs::Point2D => "vision_msgs/msg/Point2D",
    vision_msgs::Pose2D => "vision_msgs/msg/Pose2D",
    vision_msgs::BoundingBox2D => "vision_msgs/msg/BoundingBox2D",
    vision_msgs::BoundingBox3D => "vision_msgs/msg/BoundingBox3D",
    vision_msgs::ObjectHypothesis => "vision_msgs/msg/ObjectHypothesis",
    vision_msgs::ObjectHypothesisWithPose => "vision_msgs/msg/ObjectHypothesisWithPose",
    vision_msgs::Detection2D => "vision_msgs/msg/Detection2D",
    vision_msgs::Detection2DArray => "vision_msgs/msg/Detection2DArray",
    vision_msgs::Detection3D => "vision_msgs/msg/Detection3D",
    vision_msgs::Detection3DArray => "vision_msgs/msg/Detection3DArray",
    visualization_msgs::UVCoordinate => "visualization_msgs/msg/UVCoordinate",
    visualization_msgs::MeshFile => "visualization_msgs/msg/MeshFile",
    visualization_msgs::Marker => "visualization_msgs/msg/Marker",
    visualization_msgs::MarkerArray => "visualization_msgs/msg/MarkerArray",
    diagnostic_msgs::KeyValue => "diagnostic_msgs/msg/KeyValue",
    diagnostic_msgs::DiagnosticStatus => "diagnostic_msgs/msg/DiagnosticStatus",
    diagnostic_msgs::DiagnosticArray => "diagnostic_msgs/msg/DiagnosticArray",
    tf2_msgs::TFMessage => "tf2_msgs/msg/TFMessage",
    lifecycle_msgs::State => "lifecycle_msgs/msg/State",
    lifecycle_msgs::Transition => "lifecycle_msgs/msg/Transition",
    lifecycle_msgs::TransitionDescription => "lifecycle_msgs/msg/TransitionDescription",
    lifecycle_msgs::TransitionEvent => "lifecycle_msgs/msg/TransitionEvent",
    inn3d_msgs::ObjectKeypoints => "inn3d_msgs/msg/ObjectKeypoints",
    inn3d_msgs::ObjectKeypointsArray => "inn3d_msgs/msg/ObjectKeypointsArray",
    inn3d_msgs::Skeleton3D => "inn3d_msgs/msg/Skeleton3D",
    inn3d_msgs::Skeleton3DArray => "inn3d_msgs/msg/Skeleton3DArray",
}
