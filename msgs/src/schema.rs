//! Full ROS 2 message definitions of the topic types, in MCAP's `ros2msg` schema encoding (the
//! type's .msg text, then every dependency after a `====…` line and `MSG: pkg/Name`), as rosbag2
//! writes them and Foxglove and `ros2 bag` read them. The files in `ros/schemas/` are generated
//! by `tests/gen_schemas.py` from the standard definitions and our .msg files; a test keeps
//! them current.

/// The `ros2msg` schema of `type_name` (`pkg/msg/Name`), for the types inn3d records.
pub fn ros2msg(type_name: &str) -> Option<&'static str> {
    macro_rules! schemas {
        ($($name:literal => $file:literal),* $(,)?) => {
            match type_name {
                $($name => Some(include_str!(concat!("../ros/schemas/", $file))),)*
                _ => None,
            }
        };
    }
    schemas! {
        "sensor_msgs/msg/Image" => "sensor_msgs__Image.msg",
        "sensor_msgs/msg/CompressedImage" => "sensor_msgs__CompressedImage.msg",
        "sensor_msgs/msg/CameraInfo" => "sensor_msgs__CameraInfo.msg",
        "vision_msgs/msg/Detection2DArray" => "vision_msgs__Detection2DArray.msg",
        "vision_msgs/msg/Detection3DArray" => "vision_msgs__Detection3DArray.msg",
        "visualization_msgs/msg/MarkerArray" => "visualization_msgs__MarkerArray.msg",
        "diagnostic_msgs/msg/DiagnosticArray" => "diagnostic_msgs__DiagnosticArray.msg",
        "tf2_msgs/msg/TFMessage" => "tf2_msgs__TFMessage.msg",
        "inn3d_msgs/msg/ObjectKeypointsArray" => "inn3d_msgs__ObjectKeypointsArray.msg",
        "inn3d_msgs/msg/Skeleton3DArray" => "inn3d_msgs__Skeleton3DArray.msg",
        "rosgraph_msgs/msg/Clock" => "rosgraph_msgs__Clock.msg",
    }
}
