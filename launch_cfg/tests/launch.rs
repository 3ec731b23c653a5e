//! Launch files: parsing and substitutions, the command lines they give (which `RosArgs` reads
//! back), and `inn3d_launch` starting and stopping real processes.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use inn3d_launch::{LaunchFile, ParamValue, RosArgs};

const LAUNCH: &str = r#"
launch:
  - arg: {name: rate, default: "5.0"}
  - arg: {name: ns, default: /robot}
  - node:
      exec: mock_camera
      name: camera
      namespace: $(var ns)
      args: "--scene 'two chairs'"
      param:
        - {name: rate_hz, value: $(var rate)}
        - {name: sizes, value: [0.5, 1.0]}
        - {from: params/inn3d.yaml}
      remap:
        - {from: image, to: /camera/image_raw}
  - node:
      exec: inn3d_node
      param:
        - {name: model_dir, value: $(dirname)/models}
"#;

#[test]
fn a_launch_file_gives_ros_args_that_read_back() {
    let dir = Path::new("/opt/inn3d/launch");
    let overrides = BTreeMap::from([("rate".to_string(), "10".to_string())]);
    let f = LaunchFile::parse(LAUNCH, dir, &overrides).unwrap();
    assert_eq!(f.args["rate"], "10");
    assert_eq!(f.args["ns"], "/robot");
    let cam = &f.nodes[0];
    assert_eq!(cam.exec, "mock_camera");
    assert_eq!(cam.args, ["--scene", "two chairs"]);
    let parsed = RosArgs::parse(cam.arguments()).unwrap();
    assert_eq!(parsed.program_args, ["--scene", "two chairs"]);
    assert_eq!(parsed.fully_qualified_name("x"), "/robot/camera");
    assert_eq!(parsed.params_files, [dir.join("params/inn3d.yaml")]);
    assert_eq!(parsed.remap("image"), "/camera/image_raw");
    let p: BTreeMap<_, _> = parsed.parameters.into_iter().collect();
    assert_eq!(p["rate_hz"], ParamValue::Integer(10));
    assert_eq!(p["sizes"], ParamValue::DoubleArray(vec![0.5, 1.0]));
    let node = RosArgs::parse(f.nodes[1].arguments()).unwrap();
    assert_eq!(node.parameters[0].1, ParamValue::String("/opt/inn3d/launch/models".into()));

    for (text, want) in [
        ("launch: [{node: {name: x}}]", "needs `exec`"),
        ("launch: [{arg: {name: a}}]", "no default"),
        ("launch: [{include: {file: x}}]", "unsupported launch action"),
        ("nodes: []", "top-level `launch:`"),
        ("launch: [{node: {exec: a, args: $(var nope)}}]", "not declared"),
    ] {
        let err = LaunchFile::parse(text, dir, &BTreeMap::new()).unwrap_err().to_string();
        assert!(err.contains(want), "{text}: {err}");
    }
    let err = LaunchFile::parse(LAUNCH, dir, &BTreeMap::from([("typo".into(), "1".into())])).unwrap_err();
    assert!(err.to_string().contains("typo"), "{err}");
}

fn launcher() -> Command {
    Command::new(env!("CARGO_BIN_EXE_inn3d_launch"))
}

#[test]
fn inn3d_launch_starts_every_node_with_its_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("two.launch.yaml");
    let record = |name: &str| format!("-c 'printf \"%s\\n\" \"$@\" > $(dirname)/{name}.txt' sh");
    std::fs::write(
        &file,
        format!(
            "launch:\n  - node: {{exec: sh, name: first, args: \"{}\", param: [{{name: a, value: 1}}]}}\n  - node: {{exec: sh, name: second, args: \"{}\", remap: [{{from: image, to: img}}]}}\n",
            record("first").replace('"', "\\\""),
            record("second").replace('"', "\\\"")
        ),
    )
    .unwrap();
    let out = launcher().arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let first = std::fs::read_to_string(dir.path().join("first.txt")).unwrap();
    assert_eq!(first.lines().collect::<Vec<_>>(), ["--ros-args", "-r", "__node:=first", "-p", "a:=1"]);
    let second = std::fs::read_to_string(dir.path().join("second.txt")).unwrap();
    assert_eq!(second.lines().collect::<Vec<_>>(), ["--ros-args", "-r", "__node:=second", "-r", "image:=img"]);
}

#[test]
fn a_failing_node_stops_the_others_and_the_launch() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("fail.launch.yaml");
    std::fs::write(
        &file,
        "launch:\n  - node: {exec: sh, name: sleeper, args: \"-c 'exec sleep 30' sh\"}\n  - node: {exec: sh, name: crasher, args: \"-c 'sleep 0.2; exit 3' sh\"}\n",
    )
    .unwrap();
    let t = Instant::now();
    let out = launcher().arg(&file).output().unwrap();
    assert!(!out.status.success());
    assert!(t.elapsed() < Duration::from_secs(20), "the sleeper was not stopped");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("crasher failed"), "{err}");
    assert!(err.contains("stopping sleeper"), "{err}");

    let out = launcher().arg(dir.path().join("missing.yaml")).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.yaml"));
}

#[test]
fn a_node_with_on_exit_shutdown_ends_the_launch_successfully() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("shutdown.launch.yaml");
    std::fs::write(
        &file,
        "launch:\n  - node: {exec: sh, name: server, args: \"-c 'exec sleep 30' sh\"}\n  - node: {exec: sh, name: client, args: \"-c 'sleep 0.2' sh\", on_exit: shutdown}\n",
    )
    .unwrap();
    let t = Instant::now();
    let out = launcher().arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(t.elapsed() < Duration::from_secs(20), "the server was not stopped");
    assert!(String::from_utf8_lossy(&out.stderr).contains("stopping server"));
    let bad = "launch:\n  - node: {exec: sh, on_exit: restart}\n";
    let err = LaunchFile::parse(bad, dir.path(), &BTreeMap::new()).unwrap_err().to_string();
    assert!(err.contains("on_exit"), "{err}");
}
