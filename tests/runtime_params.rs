//! `ros2 param set` while the node runs, over the node's rcl_interfaces/SetParameters service
//! (the service the ros2 CLI calls): a runtime parameter takes effect on the next frames, a
//! start-up one, a bad value and an unknown name are refused with a reason; mirror averaging and
//! the refinement can be switched on while serving.

mod common;

use std::time::Duration;

use common::*;
use inn3d_msgs::inn3d_msgs::ObjectKeypointsArray;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{Name, ParameterValue, QosProfile, ServiceMapping, ServiceTypeName};

#[test]
fn runtime_parameters_change_the_answers_and_start_up_ones_are_refused() {
    let domain = 68;
    let model = ("model_dir", bundled_model().display().to_string());
    let (_ctx, mut listener) = test_node(domain, "inn3d_test_params");
    let answers_sub = reliable_sub::<ObjectKeypointsArray>(&mut listener, "/keypoints");
    let qos = QosProfile::publisher_default();
    let client = listener
        .create_client::<SetParametersRequest, SetParametersResponse>(
            ServiceMapping::Enhanced,
            &Name::new("/inn3d_node", "set_parameters").unwrap(),
            &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
            qos.clone(),
            qos,
        )
        .expect("SetParameters client");
    spin(&mut listener);
    let _node = spawn_with("inn3d_node", env!("CARGO_BIN_EXE_inn3d_node"), domain, std::slice::from_ref(&model));
    let camera_params = [model, ("frames", "0".into()), ("rate", "5.0".into()), ("start_delay", "2.0".into())];
    let _camera = spawn_with("mock_camera", env!("CARGO_BIN_EXE_mock_camera"), domain, &camera_params);

    let mut answers = Vec::new();
    let served = poll_until(Duration::from_secs(30), || {
        drain(&answers_sub, &mut answers);
        answers.iter().filter(|a| !a.objects.is_empty()).count() >= 3
    });
    assert!(served, "no answers with objects before the change");
    smol::block_on(client.wait_for_service(&listener));

    let set = |name: &str, value: ParameterValue| -> raw::SetParametersResult {
        let request =
            SetParametersRequest { parameter: vec![raw::Parameter { name: name.into(), value: value.into() }] };
        let call = async { Some(client.async_call_service(request).await) };
        let timeout = async {
            smol::Timer::after(Duration::from_secs(10)).await;
            None
        };
        let response = smol::block_on(smol::future::or(call, timeout)).expect("set_parameters answered in 10 s");
        response.expect("set_parameters call").results.into_iter().next().expect("one result per parameter")
    };

    // Refused: a start-up parameter, a wrong type, an out-of-range value, an unknown name.
    for (name, value, why) in [
        ("model_dir", ParameterValue::String("/elsewhere".into()), "start-up"),
        ("max_objects", ParameterValue::String("many".into()), "type"),
        ("crop_margin", ParameterValue::Double(-1.0), "positive"),
        ("no_such_parameter", ParameterValue::Double(1.0), ""),
    ] {
        let r = set(name, value);
        assert!(!r.successful, "{name} was accepted");
        assert!(r.reason.contains(why), "{name}: reason {:?}", r.reason);
    }
    // Accepted: no detection scores 1.0 above the threshold, so frames come back empty.
    let r = set("min_detection_score", ParameterValue::Double(1.5));
    assert!(r.successful, "min_detection_score refused: {}", r.reason);
    std::thread::sleep(Duration::from_millis(500));
    drain(&answers_sub, &mut answers);
    let changed_at = answers.len();
    let empty = poll_until(Duration::from_secs(10), || {
        drain(&answers_sub, &mut answers);
        answers.len() >= changed_at + 3
    });
    assert!(empty, "no answers after the change");
    assert!(
        answers[changed_at..].iter().all(|a| a.objects.is_empty()),
        "detections below the new threshold were lifted"
    );
    // Objects answered again in the frames after a change settles.
    let objects_after_change = |answers: &mut Vec<ObjectKeypointsArray>| {
        std::thread::sleep(Duration::from_millis(500));
        drain(&answers_sub, answers);
        let changed_at = answers.len();
        poll_until(Duration::from_secs(10), || {
            drain(&answers_sub, answers);
            answers[changed_at..].iter().filter(|a| !a.objects.is_empty()).count() >= 2
        })
    };
    // And back.
    assert!(set("min_detection_score", ParameterValue::Double(0.0)).successful);
    assert!(objects_after_change(&mut answers), "objects did not come back after restoring the threshold");
    // Mirror averaging switched on while running: accepted, and objects keep being answered.
    let r = set("mirror_averaging", ParameterValue::Boolean(true));
    assert!(r.successful, "mirror_averaging refused: {}", r.reason);
    assert!(objects_after_change(&mut answers), "no objects with mirror averaging on");
    // The refinement after the interpreter too (what it changes: tests/refine_parameter.rs).
    let r = set("refine", ParameterValue::Boolean(true));
    assert!(r.successful, "refine refused: {}", r.reason);
    assert!(objects_after_change(&mut answers), "no objects with the refinement on");
}
