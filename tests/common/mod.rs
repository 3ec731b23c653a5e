//! Shared pieces of the multi-process tests: child processes killed on drop, a subscriber node
//! on the test's own domain, and collection of messages for a while.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use inn3d_msgs::RosMessage;
use ros2_client::dds::{Context, ContextOptions, Node, Subscription};
use ros2_client::{NodeName, NodeOptions};

/// A child process that is killed when the test ends, however it ends.
pub struct Proc(pub Child, pub &'static str);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The bundled chair model (`INN3D_TEST_MODEL_DIR` points the tests at another one).
pub fn bundled_model() -> PathBuf {
    std::env::var_os("INN3D_TEST_MODEL_DIR").map(PathBuf::from).unwrap_or_else(|| repo().join("models/chair"))
}

/// Starts one of this package's binaries on `domain` with `--ros-args` `ros_args`.
pub fn spawn(bin: &'static str, exe: &str, domain: u16, ros_args: &[&str]) -> Proc {
    let mut cmd = Command::new(exe);
    cmd.arg("--ros-args").args(ros_args).env("ROS_DOMAIN_ID", domain.to_string());
    cmd.env("RUST_LOG", std::env::var("INN3D_TEST_CHILD_LOG").unwrap_or_else(|_| "warn,inn3d_node=info".into()));
    cmd.stdout(Stdio::inherit()).stderr(Stdio::inherit());
    Proc(cmd.spawn().unwrap_or_else(|e| panic!("starting {bin}: {e}")), bin)
}

pub fn test_node(domain: u16, name: &str) -> (Context, Node) {
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).expect("DDS context");
    let node = context.new_node(NodeName::new("/", name).unwrap(), NodeOptions::new()).expect("node");
    (context, node)
}

/// Runs the node's background tasks (after its subscriptions exist).
pub fn spin(node: &mut Node) {
    smol::spawn(node.spinner().unwrap().spin()).detach();
}

pub fn reliable_sub<M: RosMessage + 'static>(node: &mut Node, topic: &str) -> Subscription<M> {
    inn3d_node::ros::subscribe::<M>(node, topic, inn3d_node::ros::output_qos(100)).expect("subscription")
}

/// Drains `sub` into `out`.
pub fn drain<M: RosMessage + 'static>(sub: &Subscription<M>, out: &mut Vec<M>) {
    loop {
        match sub.take() {
            Ok(Some((m, _))) => out.push(m),
            Ok(None) => break,
            Err(e) => panic!("{} could not be read: {e:?}", M::TYPE_NAME),
        }
    }
}

/// Polls `step` every 10 ms until it returns true or `timeout` passes.
pub fn poll_until(timeout: Duration, mut step: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if step() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

/// `-p name:=value` arguments for `spawn`.
pub fn params(pairs: &[(&str, String)]) -> Vec<String> {
    pairs.iter().flat_map(|(k, v)| ["-p".to_string(), format!("{k}:={v}")]).collect()
}

/// Starts `bin` with the parameters `pairs`.
pub fn spawn_with(bin: &'static str, exe: &str, domain: u16, pairs: &[(&str, String)]) -> Proc {
    let args = params(pairs);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    spawn(bin, exe, domain, &args)
}

/// The value of `key` in the newest /diagnostics status.
pub fn diagnostic(diags: &[inn3d_msgs::diagnostic_msgs::DiagnosticArray], key: &str) -> Option<String> {
    diags.last()?.status.first()?.values.iter().find(|v| v.key == key).map(|v| v.value.clone())
}
