//! From process start to the first answer, with a Cyclone DDS camera already running (issue 38,
//! item 5): `tests/peers/cyclone_peer.py --stream` publishes 640×480 frames with one detection
//! each at 10 Hz (Eclipse Cyclone DDS from PyPI `cyclonedds`, as a C++ camera driver on
//! rmw_cyclonedds would), then `inn3d_node` is started, and the time until the peer receives
//! the first Skeleton3DArray is taken; the same for the Python comparator
//! (`benches/python_node.py`). Each is started `--runs` times on a fresh domain.
//!
//! Run inside a loopback-only namespace (DDS multicasts):
//! `unshare -n bash -c 'ip link set lo up && cargo bench --workspace --bench startup --offline -- [--runs 3]'`
//! (`--frames-dir DIR` writes the peer's frames there and keeps them, to run it by hand).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{SystemTime, UNIX_EPOCH};

use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::scene::SceneMaker;

/// Cyclone on loopback, as in the interop tests (without it, Cyclone looks for a multicast
/// interface and matches only after seconds).
const CYCLONEDDS_URI: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces></General></Domain></CycloneDDS>";

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Eight frames for the peer: `frames.json` and the raw pixels.
fn write_frames(dir: &Path, model: ModelJson) {
    let mut maker = SceneMaker::new(model, 640, 480, 1, 77).expect("a 640x480 scene");
    let mut frames = Vec::new();
    for i in 0..8 {
        let header = Header { stamp: Time { sec: 1_700_000_000 + i, nanosec: 0 }, frame_id: "camera".into() };
        let mut scene = maker.next(&header).expect("a scene");
        let data_file = format!("frame_{i}.rgb");
        std::fs::write(dir.join(&data_file), std::mem::take(&mut scene.image.data)).expect("writing a frame");
        frames.push(serde_json::json!({"image": scene.image, "data_file": data_file, "detections": scene.detections}));
    }
    std::fs::write(dir.join("frames.json"), serde_json::to_string(&frames).expect("JSON")).expect("frames.json");
}

/// The peer's next JSON line's `key`.
fn read_time(lines: &mut impl Iterator<Item = std::io::Result<String>>, key: &str) -> Option<f64> {
    lines.find_map(|l| serde_json::from_str::<serde_json::Value>(&l.ok()?).ok()?.get(key)?.as_f64())
}

/// One start of `node` (a command for `domain`) beside a peer already streaming: seconds from
/// the node's spawn to the peer's first answer.
fn one_start(frames: &Path, domain: u32, node: impl FnOnce(u32) -> Command) -> Option<f64> {
    let python = repo().join(".venv/bin/python3");
    let mut peer = Command::new(&python)
        .arg(repo().join("tests/peers/cyclone_peer.py"))
        .args(["--domain", &domain.to_string(), "--distro", inn3d_node::ROS_DISTRO, "--stream"])
        .args(["--rate", "10", "--timeout", "30", "--frames"])
        .arg(frames)
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stdout(Stdio::piped())
        .spawn()
        .expect("starting cyclone_peer.py");
    let mut lines = BufReader::new(peer.stdout.take().expect("piped")).lines();
    if read_time(&mut lines, "streaming").is_none() {
        let _ = peer.kill();
        let _ = peer.wait();
        return None;
    }
    // Already running: a second of frames before the node starts.
    std::thread::sleep(std::time::Duration::from_secs(1));
    let started = unix_now();
    let mut child: Child = node(domain).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("starting a node");
    let first = read_time(&mut lines, "first_answer");
    let _ = child.kill();
    let _ = child.wait();
    let _ = peer.kill();
    let _ = peer.wait();
    first.map(|t| t - started)
}

fn main() {
    let runs: u32 = arg("--runs").map_or(3, |v| v.parse().expect("--runs N"));
    if !repo().join(".venv/bin/python3").exists() {
        println!("no .venv (the README's second command makes it): the Cyclone peer cannot run");
        return;
    }
    let model_dir = repo().join("models/chair_photo");
    let kept = arg("--frames-dir").map(PathBuf::from);
    let frames =
        kept.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("inn3d-startup-{}", std::process::id())));
    std::fs::create_dir_all(&frames).expect("a temp dir");
    write_frames(&frames, ModelJson::read(&model_dir.join(MODEL_JSON)).expect("the bundled model"));
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect().model_name;
    println!("First answer after process start, a Cyclone DDS camera already streaming 640x480 at 10 Hz; {cpu}\n");
    println!("| node | run | seconds to the first answer |");
    println!("|---|---|---|");
    for (who, k) in [("inn3d_node", 0), ("python_node.py (Cyclone DDS, onnxruntime)", 1)] {
        for run in 0..runs {
            let domain = 80 + 10 * k + run;
            let node = |domain: u32| {
                let mut c = match k {
                    0 => {
                        let mut c = Command::new(env!("CARGO_BIN_EXE_inn3d_node"));
                        c.args(["--ros-args", "-p", &format!("model_dir:={}", model_dir.display())]);
                        c
                    }
                    _ => {
                        let mut c = Command::new(repo().join(".venv/bin/python3"));
                        c.arg(repo().join("node/benches/python_node.py")).args([
                            "--domain",
                            &domain.to_string(),
                            "--model",
                            &model_dir.display().to_string(),
                        ]);
                        c.env("CYCLONEDDS_URI", CYCLONEDDS_URI);
                        c
                    }
                };
                c.env("ROS_DOMAIN_ID", domain.to_string());
                c
            };
            match one_start(&frames, domain, node) {
                Some(s) => println!("| {who} | {} | {s:.2} |", run + 1),
                None => println!("| {who} | {} | no answer within 30 s |", run + 1),
            }
        }
    }
    if kept.is_none() {
        std::fs::remove_dir_all(&frames).ok();
    }
}
