//! Parameter files and `--ros-args` as rcl reads them.

use std::collections::BTreeMap;

use inn3d_launch::{ParamValue, ParamsFile, RosArgs, node_matches};

const FILE: &str = r#"
/**:
  ros__parameters:
    use_sim_time: false
    qos:
      depth: 5
inn3d_node:
  ros__parameters:
    model_dir: models
    batch: 8
    slop_s: 0.05
    categories: [chair, sofa]
    class_ids: [56, 57]
    size_prior_m: [0.5, 1]
    qos:
      reliability: best_effort
/robot/inn3d_node:
  ros__parameters:
    batch: 2
/**/mock_camera:
  ros__parameters:
    rate_hz: 10.0
"#;

fn args(s: &str) -> Vec<String> {
    s.split_whitespace().map(str::to_string).collect()
}

#[test]
fn sections_flatten_and_match_by_name_and_wildcard() {
    let f = ParamsFile::parse(FILE).unwrap();
    let p = f.parameters_for("/inn3d_node");
    assert_eq!(p["use_sim_time"], ParamValue::Bool(false));
    assert_eq!(p["qos.depth"], ParamValue::Integer(5));
    assert_eq!(p["qos.reliability"], ParamValue::String("best_effort".into()));
    assert_eq!(p["model_dir"], ParamValue::String("models".into()));
    assert_eq!(p["batch"], ParamValue::Integer(8));
    assert_eq!(p["slop_s"], ParamValue::Double(0.05));
    assert_eq!(p["categories"], ParamValue::StringArray(vec!["chair".into(), "sofa".into()]));
    assert_eq!(p["class_ids"], ParamValue::IntegerArray(vec![56, 57]));
    assert_eq!(p["size_prior_m"], ParamValue::DoubleArray(vec![0.5, 1.0]));
    assert!(!p.contains_key("rate_hz"));

    // A namespaced node gets the wildcard section and its own, not the root one's.
    let r = f.parameters_for("/robot/inn3d_node");
    assert_eq!(r["batch"], ParamValue::Integer(2));
    assert!(!r.contains_key("model_dir"));
    assert_eq!(f.parameters_for("/a/b/mock_camera")["rate_hz"], ParamValue::Double(10.0));

    assert!(node_matches("/**", "/x/y"));
    assert!(node_matches("/ns/*", "/ns/node"));
    assert!(!node_matches("/ns/*", "/ns/a/node"));
    assert!(node_matches("/**/node", "/node"));
}

#[test]
fn ros_args_override_files_in_rcl_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.yaml");
    std::fs::write(&path, FILE).unwrap();
    let cmd = format!(
        "--verbose --ros-args -r __node:=inn3d_node -r __ns:=/robot --params-file {} -p batch:=16 -p slop_s:=1 \
         -p name:=hello -p flags:=[true,false] -r image:=/camera/color/image_raw --log-level debug -- extra",
        path.display()
    );
    let a = RosArgs::parse(args(&cmd)).unwrap();
    assert_eq!(a.program_args, ["--verbose", "extra"]);
    assert_eq!(a.log_level.as_deref(), Some("debug"));
    let fqn = a.fully_qualified_name("default_name");
    assert_eq!(fqn, "/robot/inn3d_node");
    assert_eq!(a.remap("image"), "/camera/color/image_raw");
    assert_eq!(a.remap("detections"), "detections");
    let defaults =
        BTreeMap::from([("batch".to_string(), ParamValue::Integer(1)), ("keep".to_string(), ParamValue::Bool(true))]);
    let p = a.resolve_parameters(&fqn, defaults).unwrap();
    assert_eq!(p["batch"], ParamValue::Integer(16), "-p beats the file");
    assert_eq!(p["slop_s"], ParamValue::Integer(1));
    assert_eq!(p["slop_s"].as_f64(), Some(1.0));
    assert_eq!(p["name"], ParamValue::String("hello".into()));
    assert_eq!(p["flags"], ParamValue::BoolArray(vec![true, false]));
    assert_eq!(p["qos.depth"], ParamValue::Integer(5), "from the wildcard section");
    assert_eq!(p["keep"], ParamValue::Bool(true), "defaults survive");
}

#[test]
fn bad_input_is_a_clear_error() {
    for (cmd, want) in [
        ("--ros-args -p", "needs a value"),
        ("--ros-args -p novalue", "name:=value"),
        ("--ros-args --frobnicate", "unknown ROS argument"),
        ("--ros-args -p x:=[1,a]", "array elements"),
    ] {
        let err = RosArgs::parse(args(cmd)).unwrap_err().to_string();
        assert!(err.contains(want), "{cmd}: {err}");
    }
    for (text, want) in [
        ("node: {x: 1}", "ros__parameters"),
        ("[1, 2]", "mapping of node names"),
        ("n:\n  ros__parameters:\n    a: [1, true]", "array elements"),
        ("n:\n  ros__parameters:\n    a: []", "empty array"),
        ("n: [unclosed", "invalid YAML"),
    ] {
        let err = ParamsFile::parse(text).unwrap_err().to_string();
        assert!(err.contains(want), "{text}: {err}");
    }
    let missing = RosArgs::parse(args("--ros-args --params-file /nonexistent.yaml")).unwrap();
    let err = missing.resolve_parameters("/n", BTreeMap::new()).unwrap_err().to_string();
    assert!(err.contains("/nonexistent.yaml"), "{err}");
}
