//! The graphs at the node's duty cycle (issue 38, item 4): one model's whole answer
//! (`Predictor::predict`: the estimator graph, decoding, the interpreter graph) on ONNX Runtime,
//! back to back and at a camera's 10 Hz (a run, then sleep until the next frame is due), for
//! each way its idle intra-op threads may wait (`inference_spinning`: `false`, `during_run`,
//! `true`), at 1 and 2 intra-op threads and 1 and 4 objects. Per row: wall time of a run (p50)
//! and the process's CPU per frame (sleep included, so a spinning pool's idle burn shows). No
//! DDS and no node: the graphs alone, as the plain loop measured them.
//!
//! `cargo bench --workspace --bench graph_duty -- [--model chair_photo] [--frames 50] [--threads 1,2]`

use std::path::Path;
use std::time::{Duration, Instant};

use inn3d_model::infer::int8::Int8Mode;
use inn3d_model::infer::{Backend, Spinning, Threads};
use inn3d_model::predict::{Inference, Predictor};
use inn3d_node::proc_cpu::process_cpu_seconds;

const PERIOD: Duration = Duration::from_millis(100);

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn p50(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(f64::NAN)
}

/// Runs `frames` answers of `objects` crops, each `period` apart (zero: back to back); the p50
/// wall milliseconds of a run and the CPU milliseconds per frame.
fn measure(predictor: &mut Predictor, objects: usize, frames: usize, period: Duration) -> (f64, f64) {
    let [w, h] = predictor.input_size();
    let crops: Vec<f32> = (0..objects * 3 * w * h).map(|i| (i % 251) as f32 / 251.0).collect();
    for _ in 0..3 {
        predictor.predict(&crops, objects).expect("a warm-up run");
    }
    std::thread::sleep(period);
    let pid = std::process::id();
    let cpu_before = process_cpu_seconds(pid);
    let start = Instant::now();
    let mut wall = Vec::with_capacity(frames);
    for k in 0..frames {
        let due = start + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let run = Instant::now();
        predictor.predict(&crops, objects).expect("a run");
        wall.push(run.elapsed().as_secs_f64() * 1e3);
    }
    // The last frame's idle time belongs to it too (a spinning pool burns it).
    if let Some(wait) = (start + period * frames as u32).checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
    let cpu_ms = (process_cpu_seconds(pid) - cpu_before) * 1e3 / frames as f64;
    (p50(wall), cpu_ms)
}

fn main() {
    let model = arg("--model").unwrap_or_else(|| "chair_photo".into());
    let frames: usize = arg("--frames").map_or(50, |v| v.parse().expect("--frames N"));
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models").join(&model);
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect().model_name;
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("{model} on ONNX Runtime, {frames} frames per row, {cpu}, {cpus} CPUs\n");
    println!(
        "| intra-op threads | inference_spinning | objects | back to back: p50 ms | CPU ms/run | at 10 Hz: p50 ms | CPU ms/frame |"
    );
    println!("|---|---|---|---|---|---|---|");
    let threads_list = arg("--threads").unwrap_or_else(|| "1,2".into());
    for threads in threads_list.split(',').map(|t| t.parse::<usize>().expect("--threads N,M")) {
        for spinning in [Spinning::Off, Spinning::DuringRun, Spinning::Always] {
            let inference = Inference {
                backend: Backend::Ort,
                int8_estimator: Int8Mode::Auto,
                mirror_averaging: false,
                refinement: None,
                view_hypotheses: None,
            };
            let mut predictor =
                Predictor::open(&dir, inference, Threads { intra_op: threads, spinning }).expect("the model loads");
            for objects in [1, 4] {
                let (tight, tight_cpu) = measure(&mut predictor, objects, frames, Duration::ZERO);
                let (duty, duty_cpu) = measure(&mut predictor, objects, frames, PERIOD);
                println!(
                    "| {threads} | {} | {objects} | {tight:.1} | {tight_cpu:.1} | {duty:.1} | {duty_cpu:.1} |",
                    spinning.as_str()
                );
            }
        }
    }
}
