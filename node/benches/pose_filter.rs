//! Steady poses (issue 37): the node's published poses along rendered camera paths (orbit, dolly,
//! hand-held shake; `inn3d_model::render::Trajectory`) with `smoothing` off and on, against the
//! exact truth of every frame, at 10 Hz stamps (`inn3d_node::trajectory_eval`: `Inn3dNode`
//! without transport). Per path and object: azimuth error, wrong views, jitter (the frame-to-frame
//! step beyond the truth's), translation error and jitter (crop-plane pixels: no camera_info, so
//! the poses are in the interpreter's units, as is the truth), lag, and what the gates held.
//!
//! `cargo bench -p inn3d-node --bench pose_filter -- [--frames 150] [--objects 4] [--seed 37] [--json FILE]
//! [--ros-args -p flip_hold_frames:=5 ...]` (the bundled chair, or `INN3D_BENCH_MODEL=DIR`; the
//! parameters go to both nodes).

use std::collections::BTreeMap;

use inn3d_launch::{ParamValue, RosArgs};
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::eval::steadiness::format_path_table;
use inn3d_model::render::Trajectory;
use inn3d_node::config::NodeConfig;
use inn3d_node::node::Inn3dNode;
use inn3d_node::pipeline::Pipeline;
use inn3d_node::scene::SceneMaker;
use inn3d_node::trajectory_eval::{path_row, run_path};

const RATE_HZ: f64 = 10.0;
/// The scenes' seed (`--seed`).
const SEED: u64 = 37;

/// A node with the defaults, the command line's `--ros-args -p name:=value`, and `smoothing`.
fn node(model_dir: &std::path::Path, smoothing: bool) -> Inn3dNode {
    // cargo adds `--bench` after our arguments.
    let args = RosArgs::parse(std::env::args().skip(1).filter(|a| a != "--bench")).expect("--ros-args");
    let mut params = args.resolve_parameters("/inn3d_node", NodeConfig::defaults()).expect("parameters");
    params.insert("smoothing".into(), ParamValue::Bool(smoothing));
    params.insert("debug_image".into(), ParamValue::Bool(false));
    let pipeline = Pipeline::new(model_dir, NodeConfig::from_params(&params).expect("defaults")).expect("model");
    Inn3dNode::new("/inn3d_node", params, pipeline)
}

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model_dir = std::env::var_os("INN3D_BENCH_MODEL")
        .map(|dir| repo.join(dir))
        .unwrap_or_else(|| inn3d_node::resolve_model_dir(None));
    let frames: usize = arg("--frames").map_or(150, |v| v.parse().expect("--frames N"));
    let objects: usize = arg("--objects").map_or(4, |v| v.parse().expect("--objects N"));
    let seed: u64 = arg("--seed").map_or(SEED, |v| v.parse().expect("--seed N"));
    let model = ModelJson::read(&model_dir.join(MODEL_JSON)).expect("model.json");
    let [pw, ph] = model.plane_size();
    let (width, height) = ((pw * objects).max(640), ph.max(480));
    let mut rows = Vec::new();
    let mut gates = BTreeMap::new();
    for trajectory in Trajectory::ALL {
        let scenes = || {
            SceneMaker::new(model.clone(), width, height, objects, seed)
                .expect("scene")
                .with_trajectory(trajectory, RATE_HZ)
        };
        let raw = run_path(&mut node(&model_dir, false), &mut scenes(), frames, RATE_HZ).expect("render");
        let mut filtering = node(&model_dir, true);
        let filtered = run_path(&mut filtering, &mut scenes(), frames, RATE_HZ).expect("render");
        let steps: BTreeMap<&str, u64> = filtering.stats().filter_steps.iter().map(|(k, v)| (k.as_str(), *v)).collect();
        gates.insert(trajectory.as_str(), steps);
        rows.extend((0..objects).map(|o| path_row(trajectory.as_str(), o, &raw, &filtered)));
    }
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect().summary();
    println!("pose filter on rendered paths: {frames} frames at {RATE_HZ} Hz per path, {objects} objects, {cpu}");
    print!("{}", format_path_table(&rows));
    for (path, steps) in &gates {
        println!("{path}: the gates' work {steps:?}");
    }
    if let Some(path) = arg("--json") {
        let json = serde_json::json!({
            "rate_hz": RATE_HZ, "frames": frames, "objects": objects, "seed": seed,
            "model": model.category, "cpu": cpu,
            "rows": rows, "gates": gates,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&json).unwrap() + "\n").expect("write --json");
        println!("wrote {path}");
    }
}
