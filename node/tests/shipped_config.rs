//! The shipped parameter and launch files: every parameter of the node is in
//! `launch_cfg/params/inn3d.yaml` (documented there), nothing else is, the file's values are
//! valid, and the launch file starts the two binaries with it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use inn3d_launch::{LaunchFile, ParamsFile, RosArgs};
use inn3d_node::config::NodeConfig;

fn launch_cfg() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../launch_cfg")
}

#[test]
fn the_params_file_lists_exactly_the_nodes_parameters_with_valid_values() {
    let path = launch_cfg().join("params/inn3d.yaml");
    let file = ParamsFile::read(&path).unwrap();
    let listed = file.parameters_for("/inn3d_node");
    let defaults = NodeConfig::defaults();
    let names = |m: &BTreeMap<String, _>| m.keys().cloned().collect::<Vec<String>>();
    assert_eq!(names(&listed), names(&defaults), "params file vs NodeConfig::defaults()");
    let args = RosArgs::parse(["--ros-args".to_string(), "--params-file".into(), path.display().to_string()]).unwrap();
    let resolved = args.resolve_parameters("/inn3d_node", defaults).unwrap();
    let config = NodeConfig::from_params(&resolved).unwrap();
    assert_eq!(config, NodeConfig::from_params(&NodeConfig::defaults()).unwrap(), "the file states the defaults");
}

#[test]
fn the_launch_file_starts_the_mock_camera_and_the_node_with_the_params_file() {
    let dir = launch_cfg();
    let overrides = BTreeMap::from([("rate".to_string(), "2.0".to_string())]);
    let launch = LaunchFile::read(&dir.join("inn3d.launch.yaml"), &overrides).unwrap();
    let execs: Vec<&str> = launch.nodes.iter().map(|n| n.exec.as_str()).collect();
    assert_eq!(execs, ["mock_camera", "inn3d_node"]);
    let node = RosArgs::parse(launch.nodes[1].arguments()).unwrap();
    assert_eq!(node.params_files, [dir.join("params/inn3d.yaml")]);
    let params = node.resolve_parameters("/inn3d_node", NodeConfig::defaults()).unwrap();
    NodeConfig::from_params(&params).unwrap();
    let camera = RosArgs::parse(launch.nodes[0].arguments()).unwrap();
    let rate = camera.parameters.iter().find(|(k, _)| k == "rate").map(|(_, v)| v.as_f64());
    assert_eq!(rate, Some(Some(2.0)));
}

/// `objects.launch.yaml`: one node per category in its own namespace, each on the bundled model
/// of that category (with its keypoint estimator), lifting only its detector classes.
#[test]
fn the_objects_launch_file_runs_one_node_per_category_on_its_bundled_model() {
    let dir = launch_cfg();
    let overrides = BTreeMap::from([("image".to_string(), "/camera/color/image_raw".to_string())]);
    let launch = LaunchFile::read(&dir.join("objects.launch.yaml"), &overrides).unwrap();
    let mut names = Vec::new();
    let mut classes: Vec<String> = Vec::new();
    for node in &launch.nodes {
        assert_eq!(node.exec, "inn3d_node");
        let args = RosArgs::parse(node.arguments()).unwrap();
        let name = args.fully_qualified_name("inn3d_node");
        let params = args.resolve_parameters(&name, NodeConfig::defaults()).unwrap();
        let config = NodeConfig::from_params(&params).unwrap();
        let model_dir = config.model_dir.clone().expect("a model_dir per node");
        let json = inn3d_model::contract::ModelJson::read(&model_dir.join("model.json")).unwrap();
        assert_eq!(name, format!("/inn3d/{0}/inn3d_{0}", json.category), "namespace and name say the category");
        assert!(json.graphs.keypoints.is_some(), "{}: no keypoint estimator", model_dir.display());
        assert!(!config.class_ids.is_empty() && config.class_ids.iter().all(|c| !classes.contains(c)), "{name}");
        classes.extend(config.class_ids.clone());
        assert_eq!(args.remap("image"), "/camera/color/image_raw");
        assert_eq!((args.remap("detections"), args.remap("camera_info")), ("/detections", "/camera_info"));
        assert!(config.object_size > 0.5, "{name}: object_size {}", config.object_size);
        names.push(json.category);
    }
    assert_eq!(names, ["chair", "sofa", "bed", "table", "car"]);
}

#[test]
fn the_detector_params_file_lists_exactly_its_parameters_with_valid_values() {
    use inn3d_node::detector::DetectorConfig;
    let path = launch_cfg().join("params/detector.yaml");
    let listed = ParamsFile::read(&path).unwrap().parameters_for("/inn3d_detector");
    let defaults = DetectorConfig::defaults();
    let names = |m: &BTreeMap<String, _>| m.keys().cloned().collect::<Vec<String>>();
    assert_eq!(names(&listed), names(&defaults), "params file vs DetectorConfig::defaults()");
    let args = RosArgs::parse(["--ros-args".to_string(), "--params-file".into(), path.display().to_string()]).unwrap();
    let resolved = args.resolve_parameters("/inn3d_detector", defaults).unwrap();
    let config = DetectorConfig::from_params(&resolved).unwrap();
    assert_eq!(
        config,
        DetectorConfig::from_params(&DetectorConfig::defaults()).unwrap(),
        "the file states the defaults"
    );
}

/// `photos.launch.yaml`: the folder through the detector, one node for every category and the
/// echo; the detector finds the classes the node's models lift.
#[test]
fn the_photos_launch_file_runs_a_folder_through_the_detector_and_one_node_for_every_category() {
    use inn3d_node::detector::DetectorConfig;
    let dir = launch_cfg();
    let overrides = BTreeMap::from([("image_dir".to_string(), "photos".to_string())]);
    let launch = LaunchFile::read(&dir.join("photos.launch.yaml"), &overrides).unwrap();
    let execs: Vec<&str> = launch.nodes.iter().map(|n| n.exec.as_str()).collect();
    assert_eq!(execs, ["inn3d_detector", "inn3d_node", "inn3d_echo", "mock_camera"]);
    let detector = RosArgs::parse(launch.nodes[0].arguments()).unwrap();
    let config = DetectorConfig::from_params(
        &detector.resolve_parameters("/inn3d_detector", DetectorConfig::defaults()).unwrap(),
    )
    .unwrap();
    assert_eq!(config.classes, ["chair", "couch", "dining table", "bed"]);
    let node = RosArgs::parse(launch.nodes[1].arguments()).unwrap();
    let config =
        NodeConfig::from_params(&node.resolve_parameters("/inn3d_node", NodeConfig::defaults()).unwrap()).unwrap();
    assert_eq!(config.models, ["chair_photo", "sofa", "table", "bed"]);
    let dirs = inn3d_node::resolve_model_dirs(&config);
    assert!(dirs.iter().all(|d| d.join("model.json").is_file()), "{dirs:?}: bundled models");
    let camera = RosArgs::parse(launch.nodes[3].arguments()).unwrap();
    assert!(camera.parameters.iter().any(|(k, v)| k == "image_dir" && v.as_str() == Some("photos")));
    let missing = LaunchFile::read(&dir.join("photos.launch.yaml"), &BTreeMap::new());
    assert!(missing.is_err(), "image_dir has no default");
}
