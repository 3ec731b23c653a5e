//! `inn3d_node` and `inn3d_detector` as managed nodes, over the wire as `ros2 lifecycle` drives
//! them: started with `autostart: false` each is unconfigured and answers nothing; the lifecycle
//! services refuse a transition the state does not have, configure (the model loads), activate
//! (answers flow), deactivate (they stop, and the node uses next to no CPU) and shut down (the
//! process ends); `~/transition_event` carries two events per transition. A client on Cyclone
//! DDS with rmw_cyclonedds' request layout (`tests/peers/lifecycle_client.py`) drives a node
//! started with `service_mapping: cyclone`.

mod common;

use std::time::{Duration, Instant};

use common::*;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use inn3d_msgs::lifecycle_msgs::{
    ChangeStateRequest, ChangeStateResponse, EmptyRequest, GetAvailableTransitionsResponse, GetStateResponse, State,
    Transition, TransitionEvent,
};
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::live::lifecycle::Wire;
use inn3d_node::proc_cpu::process_cpu_seconds as cpu_seconds;
use ros2_client::dds::{Client, Node};
use ros2_client::{Name, QosProfile, ServiceMapping, ServiceTypeName};
use serde::Serialize;
use serde::de::DeserializeOwned;

fn client<Req, Resp>(node: &mut Node, managed: &str, name: &str, srv: &str) -> Client<Wire<Req>, Wire<Resp>>
where
    Req: Serialize + DeserializeOwned + Clone + 'static,
    Resp: Serialize + DeserializeOwned + 'static,
{
    let qos = QosProfile::publisher_default();
    node.create_client::<Wire<Req>, Wire<Resp>>(
        ServiceMapping::Enhanced,
        &Name::new(managed, name).unwrap(),
        &ServiceTypeName::new("lifecycle_msgs", srv),
        qos.clone(),
        qos,
    )
    .unwrap()
}

fn call<Req, Resp>(c: &Client<Wire<Req>, Wire<Resp>>, request: Req) -> Resp
where
    Req: Serialize + DeserializeOwned + Clone + 'static,
    Resp: Serialize + DeserializeOwned + 'static,
{
    let answer = async { Some(c.async_call_service(Wire(request)).await) };
    let timeout = async {
        smol::Timer::after(Duration::from_secs(30)).await;
        None
    };
    smol::block_on(smol::future::or(answer, timeout)).expect("answered within 30 s").expect("service call").0
}

const INACTIVE_WINDOW: Duration = Duration::from_secs(5);

fn by_label(label: &str) -> ChangeStateRequest {
    ChangeStateRequest { transition: Transition { id: 0, label: label.into() } }
}

/// Drives the node `name` (binary `exe`, with the ROS arguments `ros_args`) through its lifecycle
/// beside a mock camera streaming at 5 Hz, watching its output `topic` (of type `M`).
fn drive<M: inn3d_msgs::RosMessage + 'static>(
    domain: u16,
    name: &'static str,
    exe: &str,
    ros_args: &[&str],
    topic: &str,
) {
    let managed = format!("/{name}");
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_lifecycle");
    let answers_sub = reliable_sub::<M>(&mut listener, topic);
    let events_sub = reliable_sub::<TransitionEvent>(&mut listener, &format!("{managed}/transition_event"));
    let get_state = client::<EmptyRequest, GetStateResponse>(&mut listener, &managed, "get_state", "GetState");
    let transitions = client::<EmptyRequest, GetAvailableTransitionsResponse>(
        &mut listener,
        &managed,
        "get_available_transitions",
        "GetAvailableTransitions",
    );
    let change_state =
        client::<ChangeStateRequest, ChangeStateResponse>(&mut listener, &managed, "change_state", "ChangeState");
    spin(&mut listener);
    let mut args = vec!["-p", "autostart:=false"];
    args.extend(ros_args);
    let mut node = spawn(name, exe, domain, &args);
    let camera = [("model_dir", bundled_model().display().to_string()), ("frames", "0".into()), ("rate", "5.0".into())];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera);
    smol::block_on(get_state.wait_for_service(&listener));
    smol::block_on(change_state.wait_for_service(&listener));

    let state = || call(&get_state, EmptyRequest::default()).current_state.id;
    assert_eq!(state(), State::PRIMARY_STATE_UNCONFIGURED);
    let mut answers: Vec<M> = Vec::new();
    std::thread::sleep(Duration::from_secs(2));
    drain(&answers_sub, &mut answers);
    assert!(answers.is_empty(), "{name}: unconfigured, it answered");

    assert!(!call(&change_state, by_label("activate")).success, "{name}: activate from unconfigured");
    assert!(call(&change_state, by_label("configure")).success, "{name}: configure");
    assert_eq!(state(), State::PRIMARY_STATE_INACTIVE);
    let labels: Vec<String> = call(&transitions, EmptyRequest::default())
        .available_transitions
        .into_iter()
        .map(|d| d.transition.label)
        .collect();
    assert_eq!(labels, ["cleanup", "activate", "shutdown"]);
    // Inactive beside a camera streaming at 5 Hz: no answers, and next to no CPU.
    let cpu_before = cpu_seconds(node.0.id());
    std::thread::sleep(INACTIVE_WINDOW);
    let inactive_cpu = (cpu_seconds(node.0.id()) - cpu_before) / INACTIVE_WINDOW.as_secs_f64();
    eprintln!("{name} inactive: {:.2} % of one core over {INACTIVE_WINDOW:?}", 100.0 * inactive_cpu);
    assert!(inactive_cpu < 0.05, "{name}: inactive, it used {:.1} % of a core", 100.0 * inactive_cpu);
    drain(&answers_sub, &mut answers);
    assert!(answers.is_empty(), "{name}: inactive, it answered");

    let activated = Instant::now();
    assert!(call(&change_state, by_label("activate")).success, "{name}: activate");
    let first = poll_until(Duration::from_secs(20), || {
        drain(&answers_sub, &mut answers);
        !answers.is_empty()
    });
    assert!(first, "{name}: no answer after activate");
    eprintln!("{name}: activate → first answer {:?} (frames at 5 Hz)", activated.elapsed());
    assert_eq!(state(), State::PRIMARY_STATE_ACTIVE);

    assert!(call(&change_state, by_label("deactivate")).success, "{name}: deactivate");
    std::thread::sleep(Duration::from_millis(500));
    drain(&answers_sub, &mut answers);
    let before = answers.len();
    std::thread::sleep(Duration::from_secs(2));
    drain(&answers_sub, &mut answers);
    assert_eq!(answers.len(), before, "{name}: deactivated, it answered");

    let mut events = Vec::new();
    drain(&events_sub, &mut events);
    assert!(call(&change_state, by_label("shutdown")).success, "{name}: shutdown");
    poll_until(Duration::from_secs(5), || {
        drain(&events_sub, &mut events);
        events.len() >= 8
    });
    let ended = poll_until(Duration::from_secs(10), || matches!(node.0.try_wait(), Ok(Some(_))));
    assert!(ended, "{name}: the process did not end after shutdown");
    let steps: Vec<(u8, u8)> = events.iter().map(|e| (e.start_state.id, e.goal_state.id)).collect();
    assert_eq!(
        steps,
        [(1, 10), (10, 2), (2, 13), (13, 3), (3, 14), (14, 2), (2, 12), (12, 4)],
        "{name}: two events per transition, into the transition state, then out of it"
    );
}

#[test]
fn the_node_is_driven_through_its_lifecycle_over_the_wire() {
    let model = format!("model_dir:={}", bundled_model().display());
    drive::<ObjectKeypointsArray>(78, "inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), &["-p", &model], "/keypoints");
}

#[test]
fn the_detector_is_driven_through_its_lifecycle_over_the_wire() {
    // Its detections away from the mock camera's own (perfect) ones on /detections.
    let remap = ["-r", "detections:=/detector/detections"];
    drive::<Detection2DArray>(
        79,
        "inn3d_detector",
        env!("CARGO_BIN_EXE_inn3d_detector"),
        &remap,
        "/detector/detections",
    );
}

/// Cyclone DDS on loopback only (the test's namespace has nothing else).
const CYCLONEDDS_URI: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces></General></Domain></CycloneDDS>";

#[test]
fn a_cyclone_client_drives_the_node_as_ros2_lifecycle_set_does_on_rmw_cyclonedds() {
    let domain = 80;
    let model = format!("model_dir:={}", bundled_model().display());
    let args = ["-p", &model, "-p", "autostart:=false", "-p", "service_mapping:=cyclone"];
    let _node = spawn("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, &args);
    let python = repo().join(".venv/bin/python3");
    assert!(python.exists(), "{} is missing: scripts/test-all creates it", python.display());
    // get_state; configure; get_state; activate; get_state; configure again (not a transition of
    // active: refused); get_state.
    let peer = std::process::Command::new(python)
        .arg(repo().join("tests/peers/lifecycle_client.py"))
        .args(["--domain", &domain.to_string(), "--node", "/inn3d_node", "--steps", "get,1,get,3,get,1,get"])
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stderr(std::process::Stdio::inherit())
        .output()
        .expect("running lifecycle_client.py");
    let replies: Vec<serde_json::Value> = String::from_utf8_lossy(&peer.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line from the client"))
        .collect();
    assert!(peer.status.success(), "lifecycle_client.py failed after {replies:?}");
    let said: Vec<String> = replies
        .iter()
        .map(|r| match r["service"].as_str() {
            Some("get_state") => r["reply"]["label"].as_str().unwrap_or("?").to_string(),
            _ => r["reply"]["success"].to_string(),
        })
        .collect();
    assert_eq!(said, ["unconfigured", "true", "inactive", "true", "active", "false", "active"]);
}
