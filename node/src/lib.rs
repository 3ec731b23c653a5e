//! # inn3d-node
//!
//! The ROS 2 side of inn3d (ros2-client on RustDDS): `inn3d_node` subscribes to images and
//! detections, lifts every detection to a 3D skeleton with an exported model
//! (`inn3d_model::predict`), and publishes keypoints, skeletons, 3D detections, wireframe
//! markers, a debug overlay, `/diagnostics` and optionally `/tf`. `mock_camera` publishes
//! rendered scenes of known objects with their ground truth. Data flows one way:
//! frames (`image`) → pairs (`sync`) → crops and inference (`pipeline`) → camera frame
//! (`pose`) → messages (`outputs`, `overlay`, `diagnostics`). `node::Inn3dNode` is that loop
//! without its transport; `live::LiveNode` wires it to ROS 2. Frames may also come, and
//! processed frames go, over iceoryx2 shared memory on the same host (`shm`).

#[cfg(all(feature = "jazzy", feature = "humble"))]
compile_error!(
    "features `jazzy` and `humble` exclude each other: build Humble with --no-default-features --features humble"
);
#[cfg(not(any(feature = "jazzy", feature = "humble")))]
compile_error!("choose a ROS 2 distribution: feature `jazzy` (default) or `humble`");

/// The ROS 2 distribution this build speaks.
pub const ROS_DISTRO: &str = if cfg!(feature = "humble") { "humble" } else { "jazzy" };

pub mod bag;
pub mod bag_eval;
pub mod config;
pub mod depth_queue;
pub mod detector;
pub mod diagnostics;
pub mod frame_input;
pub mod image;
pub mod image_folder;
pub mod lifecycle;
pub mod live;
pub mod logging;
pub mod mock_camera;
pub mod node;
pub mod outputs;
pub mod overlay;
pub mod pipeline;
pub mod proc_cpu;
pub mod qos;
pub mod reason;
pub mod ros;
pub mod scene;
pub mod scene_depth;
pub mod shm;
pub mod stage;
pub mod sync;
pub mod track;
pub mod track_smoothing;
pub mod trajectory_eval;

/// The exported model directory to use: `model_dir` when given, else the bundled chair model
/// (`models/chair_photo` under the current directory, or in the source tree this was built
/// from): the estimator on the pretrained backbone, the chair model for real cameras
/// (`docs/results/real_photos.md`; on renders it also lifts better than `models/chair`, and
/// in the node its estimator is a little faster: `docs/node.md`, "Against a Python node").
pub fn resolve_model_dir(model_dir: Option<&std::path::Path>) -> std::path::PathBuf {
    resolve_bundled(model_dir, "models/chair_photo", "model.json")
}

/// The model directories a node's configuration names: each of `models` (a directory, or the
/// name of a bundled model under `models/`), else `model_dir`, else the bundled chair.
pub fn resolve_model_dirs(config: &config::NodeConfig) -> Vec<std::path::PathBuf> {
    if config.models.is_empty() {
        return vec![resolve_model_dir(config.model_dir.as_deref())];
    }
    config
        .models
        .iter()
        .map(|m| {
            let path = std::path::Path::new(m);
            match path.join("model.json").exists() || m.contains('/') {
                true => path.to_path_buf(),
                false => resolve_bundled(None, &format!("models/{m}"), "model.json"),
            }
        })
        .collect()
}

/// `dir` when given, else `bundled` (a path in the source tree, e.g. `models/detector`) under
/// the current directory when it holds `marker`, else in the source tree this was built from.
pub(crate) fn resolve_bundled(dir: Option<&std::path::Path>, bundled: &str, marker: &str) -> std::path::PathBuf {
    if let Some(dir) = dir {
        return dir.to_path_buf();
    }
    let local = std::path::PathBuf::from(bundled);
    if local.join(marker).exists() {
        return local;
    }
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(bundled)
}
