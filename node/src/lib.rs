//! # inn3d-node
//!
//! The ROS 2 side of inn3d (ros2-client on RustDDS): `inn3d_node` subscribes to images and
//! detections, lifts every detection to a 3D skeleton with an exported model
//! (`inn3d_model::predict`), and publishes keypoints, skeletons, 3D detections, wireframe
//! markers, a debug overlay, `/diagnostics` and optionally `/tf`. `mock_camera` publishes
//! rendered scenes of known objects with their ground truth. Data flows one way:
//! frames (`image`) → pairs (`sync`) → crops and inference (`pipeline`) → camera frame
//! (`pose`) → messages (`outputs`, `overlay`, `diagnostics`).

pub mod config;
pub mod diagnostics;
pub mod image;
pub mod outputs;
pub mod overlay;
pub mod pipeline;
pub mod pose;
pub mod ros;
pub mod sync;

/// The exported model directory to use: `model_dir` when given, else the bundled chair model
/// (`models/chair` under the current directory, or in the source tree this was built from).
pub fn resolve_model_dir(model_dir: Option<&std::path::Path>) -> std::path::PathBuf {
    if let Some(dir) = model_dir {
        return dir.to_path_buf();
    }
    let local = std::path::PathBuf::from("models/chair");
    if local.join("model.json").exists() {
        return local;
    }
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair")
}
