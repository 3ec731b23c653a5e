//! Several categories in one node (issue 37): one `inn3d_node` core serving four models
//! (`models: [chair_photo, sofa, table, bed]`) against four single-category cores, one process
//! each, at the same load: the same 960×480 frames (four rendered chairs side by side) at 10 Hz, each with four boxes (one of each
//! COCO class: chair, couch, dining table, bed), every single-category core lifting its own
//! class's box. The four single-category processes run at once, as four nodes on one robot
//! would. Per process: peak resident memory (`VmHWM`), p50 and p90 of a frame's time in the core
//! (`Inn3dNode::on_frame`: crops, inference, tracks, filter, messages) and its CPU per frame.
//! No DDS: transport costs each process the same, so it is left out of both sides (a DDS
//! participant adds about the same memory to each of the four).
//!
//! `cargo bench --workspace --bench categories -- [--frames 100] [--threads 2] [--json FILE]`;
//! the table is `inn3d_model::eval::process_load`'s, and `docs/results/categories.md` holds it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use inn3d_launch::ParamValue;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::eval::process_load::{CategoriesLoad, ProcessLoad};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::config::NodeConfig;
use inn3d_node::frame_input::InputFrame;
use inn3d_node::node::{Frame, FrameOutput, FrameSink, Inn3dNode, SendError};
use inn3d_node::pipeline::Pipeline;
use inn3d_node::scene::SceneMaker;

const RATE_HZ: f64 = 10.0;
const SCENES: usize = 8;
const MODELS: [(&str, &str); 4] =
    [("chair_photo", "chair"), ("sofa", "couch"), ("table", "dining table"), ("bed", "bed")];

/// Drops what the core sends.
struct Discard;

impl FrameSink for Discard {
    fn wants_debug_image(&self) -> bool {
        false
    }

    fn send(&mut self, _frame: &Frame, _output: FrameOutput) -> Result<(), SendError> {
        Ok(())
    }
}

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn status_mb(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok());
    kb.map_or(f64::NAN, |kb| kb / 1024.0)
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted.get(((sorted.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN)
}

/// ONNX Runtime's intra-op threads in every process (`--threads`, default 2 as the node's).
fn threads() -> i64 {
    arg("--threads").map_or(2, |v| v.parse().expect("--threads N"))
}

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models").join(name)
}

/// One measured process: `models` (names) in one core, frames of four boxes from `start` (unix
/// seconds), printed as one JSON line.
fn child(models: &[&str], frames: usize, start: f64) {
    let mut params = NodeConfig::defaults();
    params.insert("debug_image".into(), ParamValue::Bool(false));
    params.insert("inference_threads".into(), ParamValue::Integer(threads()));
    let dirs: Vec<PathBuf> = models.iter().map(|m| bundled(m)).collect();
    if dirs.len() > 1 {
        params.insert("models".into(), ParamValue::StringArray(models.iter().map(|m| m.to_string()).collect()));
    } else {
        // A single-category node lifts its own class's box only, as its params file would say.
        let class = MODELS.iter().find(|(m, _)| *m == models[0]).map(|(_, class)| class.to_string());
        params.insert("class_ids".into(), ParamValue::StringArray(class.into_iter().collect()));
    }
    let config = NodeConfig::from_params(&params).expect("defaults");
    let pipeline = Pipeline::with_models(&dirs, config).expect("models");
    let mut node = Inn3dNode::new("/inn3d_node", params, pipeline);
    let chair = ModelJson::read(&bundled("chair_photo").join(MODEL_JSON)).expect("model.json");
    let mut scenes = SceneMaker::new(chair, 960, 480, MODELS.len(), 37).expect("scene");
    let scene = |k: usize, scenes: &mut SceneMaker| {
        let stamp = Time::from_nanos(1_000_000_000 + (k as f64 / RATE_HZ * 1e9) as i64);
        let mut scene = scenes.next(&Header { stamp, frame_id: "camera_optical_frame".into() }).expect("render");
        for (d, (_, class)) in scene.detections.detections.iter_mut().zip(MODELS) {
            d.results[0].hypothesis.class_id = class.into();
        }
        scene
    };
    // Warm-up (the first inferences allocate), then wait for the common start.
    for k in 0..3 {
        let s = scene(k, &mut scenes);
        node.on_detections(s.detections);
        node.on_image(InputFrame::Dds(s.image, k as u64));
        let frame = node.take_frame().expect("a paired frame");
        node.on_frame(frame, &mut Discard);
    }
    // A few scenes, played in turn with the stamps of their frames (what they hold in memory is
    // the bench's, not the node's).
    let scenes: Vec<_> = (0..SCENES).map(|k| scene(k, &mut scenes)).map(|s| (s.image, s.detections)).collect();
    let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64();
    assert!(now < start, "a process was not ready by the common start: frames would not overlap");
    std::thread::sleep(Duration::from_secs_f64(start - now));
    let cpu_before = inn3d_node::proc_cpu::process_cpu_seconds(std::process::id());
    let began = Instant::now();
    let mut times = Vec::with_capacity(frames);
    for k in 0..frames {
        let (mut image, mut detections) = scenes[k % SCENES].clone();
        let stamp = Time::from_nanos(1_000_000_000 + ((k + 3) as f64 / RATE_HZ * 1e9) as i64);
        (image.header.stamp, detections.header.stamp) = (stamp, stamp);
        let due = Duration::from_secs_f64(k as f64 / RATE_HZ);
        std::thread::sleep(due.saturating_sub(began.elapsed()));
        node.on_detections(detections);
        node.on_image(InputFrame::Dds(image, (k + 3) as u64));
        let t = Instant::now();
        if let Some(frame) = node.take_frame() {
            node.on_frame(frame, &mut Discard);
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let cpu_ms = (inn3d_node::proc_cpu::process_cpu_seconds(std::process::id()) - cpu_before) * 1e3 / frames as f64;
    let frame_ms = times.clone();
    times.sort_by(f64::total_cmp);
    let load = ProcessLoad {
        models: models.iter().map(|m| m.to_string()).collect(),
        objects_per_frame: node.stats().objects_out as f64 / (frames + 3) as f64,
        peak_rss_mb: status_mb("VmHWM:"),
        p50_ms: quantile(&times, 0.5),
        p90_ms: quantile(&times, 0.9),
        cpu_ms_per_frame: cpu_ms,
        frame_ms,
    };
    let line = serde_json::to_string(&load).expect("json");
    println!("{line}");
}

fn run(children: &[Vec<&str>], frames: usize) -> Vec<ProcessLoad> {
    let exe = std::env::current_exe().expect("own path");
    // Loading four models takes seconds: every process starts its frames at once, later.
    let start = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64() + 20.0;
    let spawned: Vec<_> = children
        .iter()
        .map(|models| {
            Command::new(&exe)
                .args(["--child", &models.join(","), "--frames", &frames.to_string(), "--start", &start.to_string()])
                .args(["--threads", &threads().to_string()])
                .stdout(std::process::Stdio::piped())
                .spawn()
                .expect("spawn a child")
        })
        .collect();
    spawned
        .into_iter()
        .map(|c| {
            let out = c.wait_with_output().expect("child");
            assert!(out.status.success(), "a child failed");
            let text = String::from_utf8_lossy(&out.stdout);
            serde_json::from_str(text.lines().last().expect("a line")).expect("json")
        })
        .collect()
}

fn main() {
    let frames: usize = arg("--frames").map_or(100, |v| v.parse().expect("--frames N"));
    if let Some(models) = arg("--child") {
        let start: f64 = arg("--start").expect("--start").parse().expect("--start SECONDS");
        return child(&models.split(',').collect::<Vec<_>>(), frames, start);
    }
    let singles: Vec<Vec<&str>> = MODELS.iter().map(|(m, _)| vec![*m]).collect();
    let single = run(&singles, frames);
    let multi = run(&[MODELS.iter().map(|(m, _)| *m).collect()], frames).remove(0);
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect().model_name;
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let load = CategoriesLoad {
        rate_hz: RATE_HZ,
        frames,
        threads: threads() as usize,
        cpu: format!("{cpu}, {cpus} CPUs; 960×480 frames of 4 boxes (chair, couch, dining table, bed)"),
        single,
        multi,
    };
    print!("{}", load.format_table());
    if let Some(path) = arg("--json") {
        std::fs::write(&path, serde_json::to_string_pretty(&load).expect("json")).expect("write --json");
    }
}
