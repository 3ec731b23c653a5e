//! Inference benchmark: the interpreter and the keypoint estimator of the shipped chair config
//! (random weights: speed does not depend on them) through ONNX Runtime and tract, per batch of
//! 1, 4 and 16, with the networks' FLOPs and the achieved GFLOP/s. Prints a markdown table.
//!
//! `cargo bench -p inn3d-model --bench inference` (needs onnxruntime: `scripts/test-all` puts it
//! in `.venv`). Times are medians over repeated runs after a warm-up; threads: ONNX Runtime's
//! default (all cores), tract single-threaded. Then the shipped chair model's whole answer
//! (`Predictor::predict`: estimator, decoding, interpreter) per object, with and without
//! test-time mirror averaging, in the same run; and the refinement after the interpreter
//! (`inn3d_model::refine`) per object, alone and beside the interpreter's own time.

use std::time::{Duration, Instant};

use inn3d_model::baseline::{self, BaselineConfig};
use inn3d_model::contract::{INTERPRETER_FILE, KEYPOINTS_FILE};
use inn3d_model::detect::{DetectOptions, Detector};
use inn3d_model::export::ModelExport;
use inn3d_model::infer::int8::Int8Mode;
use inn3d_model::infer::{self, Backend, Graph};
use inn3d_model::nn::flops::{interpreter_flops, keypoint_net_flops};
use inn3d_model::nn::{Interpreter, KeypointNet, NetworkConfig, ParamCodec, cpu_device};
use inn3d_model::predict::{Inference, Predictor};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::{Generator, SynthConfig};

mod common;
use common::median_of;

fn median_time(graph: &mut dyn Graph, batch: usize, budget: Duration) -> Duration {
    let input: Vec<f32> = (0..batch * graph.input_values()).map(|i| (i % 97) as f32 / 97.0).collect();
    let mut out = vec![Vec::new(); graph.output_names().len()];
    median_of(budget, || graph.run(&input, batch, &mut out).expect("run"))
}

fn main() {
    let skeleton = Skeleton::builtin("chair").expect("chair");
    let config = NetworkConfig::builtin("chair").expect("chair config");
    let device = cpu_device();
    let codec = ParamCodec::new(&skeleton);
    let k = skeleton.num_keypoints();
    let [hw, hh] = config.keypoints.heatmap_size();
    let interpreter = Interpreter::new(&config.interpreter, k, hw * hh, codec.len(), &device);
    let keypoints = KeypointNet::new(&config.keypoints, k, &device);
    let dir = tempfile::tempdir().expect("temp dir");
    ModelExport {
        skeleton: &skeleton,
        network: &config,
        interpreter: &interpreter,
        keypoint_net: Some(&keypoints),
        heatmap_sigma: 1.0,
        training: serde_json::Value::Null,
        metrics: serde_json::Value::Null,
    }
    .write(dir.path())
    .expect("export");

    let nets = [
        ("interpreter", INTERPRETER_FILE, interpreter_flops(&config.interpreter, k, hw * hh, codec.len())),
        ("keypoint estimator", KEYPOINTS_FILE, keypoint_net_flops(&config.keypoints, k)),
    ];
    // The optimisation baseline on one sample's heatmaps, in the same run, for the speed ratio.
    let generator =
        Generator::new(skeleton.clone(), SynthConfig { salt_pepper: 0.05, ..Default::default() }, 1).expect("synth");
    let geometry = generator.geometry();
    let config_b = BaselineConfig::for_heatmaps();
    let mut fits = Vec::new();
    for i in 0..40 {
        let s = generator.sample(i).expect("sample");
        let t = Instant::now();
        let _ = baseline::fit_heatmaps(&skeleton, &s.heatmaps, &geometry, &config_b);
        fits.push(t.elapsed());
    }
    fits.sort();
    let baseline_us = fits[fits.len() / 2].as_secs_f64() * 1e6;
    println!("Zhou-perp on one chair sample's heatmaps (median of 40, one thread): {:.0} µs", baseline_us);
    println!();
    println!("| network | MFLOP/sample | backend | batch | ms/batch | µs/sample | GFLOP/s | × faster than Zhou-perp |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, file, flops) in nets {
        for (backend, threads) in [(Backend::Ort, 0), (Backend::Tract, 1)] {
            let mut graph = match infer::load(&dir.path().join(file), backend, threads) {
                Ok(g) => g,
                Err(e) => {
                    println!("| {name} | | {backend:?} | | skipped: {e} | | | |");
                    continue;
                }
            };
            for batch in [1, 4, 16] {
                let t = median_time(graph.as_mut(), batch, Duration::from_secs(3));
                let secs = t.as_secs_f64();
                let per_sample_us = secs * 1e6 / batch as f64;
                // Only the interpreter does the baseline's job (heatmaps -> 3D).
                let ratio =
                    if file == INTERPRETER_FILE { format!("{:.0}", baseline_us / per_sample_us) } else { "–".into() };
                println!(
                    "| {name} | {:.2} | {} | {batch} | {:.3} | {:.1} | {:.1} | {ratio} |",
                    flops as f64 / 1e6,
                    graph.backend(),
                    secs * 1e3,
                    per_sample_us,
                    flops as f64 * batch as f64 / secs / 1e9,
                );
            }
        }
    }
    backbone_estimator_table(&skeleton, &config);
    shipped_estimator_table();
    mirror_averaging_table();
    refinement_table(&skeleton);
    detector_table();
}

/// The COCO detector (`models/detector`, and the directory `INN3D_BENCH_DETECTOR` names for a
/// comparison in the same run) on a 640×480 frame: the whole `detect` (letterbox, graph, decoding,
/// suppression) per backend and ONNX Runtime thread count.
fn detector_table() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut dirs = vec![repo.join("models/detector")];
    dirs.extend(std::env::var_os("INN3D_BENCH_DETECTOR").map(|d| repo.join(d)));
    let (w, h) = (640, 480);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 7919) % 251) as u8).collect();
    let frame = inn3d_model::crop::Interleaved8::packed_rgb(&rgb, w, h).expect("frame");
    let options = DetectOptions::default();
    println!();
    println!("| detector, 640×480 frame | input | backend | threads | ms/frame |");
    println!("|---|---|---|---|---|");
    for dir in &dirs {
        for (backend, threads) in [(Backend::Ort, 1), (Backend::Ort, 2), (Backend::Tract, 1)] {
            let mut detector = match Detector::open(dir, backend, threads) {
                Ok(d) => d,
                Err(e) => {
                    println!("| {} | | {backend:?} | {threads} | skipped: {e} |", dir.display());
                    continue;
                }
            };
            let median = median_of(Duration::from_secs(3), || {
                detector.detect(&frame, &options).expect("detect");
            });
            let [iw, ih] = detector.spec().input.size;
            let name = dir.strip_prefix(&repo).unwrap_or(dir).display();
            println!("| {name} | {iw}×{ih} | {} | {threads} | {:.2} |", detector.backend(), median.as_secs_f64() * 1e3);
        }
    }
}

/// The keypoint estimator on the pretrained backbone (EfficientNet-Lite0 + the heatmap head,
/// random head weights) beside the paper's multi-scale CNN above, per batch, ONNX Runtime with 2
/// intra-op threads and tract on one, at the crop sizes of the crop-size study
/// (`scripts/crop-size-study`; tract only at the config's). Needs the converted weights
/// (`scripts/fetch-backbone`).
fn backbone_estimator_table(skeleton: &Skeleton, config: &NetworkConfig) {
    use inn3d_model::backbone::{DEFAULT_WEIGHTS, EfficientNetLite0};
    use inn3d_model::export::heatmap_head::backbone_keypoints_onnx;
    use inn3d_model::nn::HeatmapHead;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(DEFAULT_WEIGHTS);
    let backbone = match EfficientNetLite0::load(&path) {
        Ok(b) => b,
        Err(e) => {
            println!("\nestimator on the backbone: skipped ({e})");
            return;
        }
    };
    let levels = [(24, 4), (40, 8), (112, 16), (320, 32)];
    let head_config = config.keypoints.head.unwrap_or_default();
    let k = skeleton.num_keypoints();
    let dir = tempfile::tempdir().expect("temp dir");
    println!();
    println!("Keypoint estimator on the pretrained backbone (EfficientNet-Lite0, head {head_config:?}), float graph:");
    println!();
    println!("| input | backend | threads | batch | ms/batch | ms/crop |");
    println!("|---|---|---|---|---|---|");
    for [w, h] in CROP_SIZES {
        let head = HeatmapHead::new(&head_config, &levels, [h / 4, w / 4], k, &cpu_device());
        let onnx = backbone_keypoints_onnx(&backbone, &head, [w, h], k).expect("export");
        let file = dir.path().join(format!("keypoints_{w}x{h}.onnx"));
        std::fs::write(&file, onnx).expect("write");
        let backends: &[_] = if [w, h] == config.keypoints.input_size {
            &[(Backend::Ort, 2), (Backend::Tract, 1)]
        } else {
            &[(Backend::Ort, 2)]
        };
        for &(backend, threads) in backends {
            let Ok(mut graph) = infer::load(&file, backend, threads) else {
                println!("| {w}x{h} | {backend:?} | | | skipped | |");
                continue;
            };
            for batch in [1, 4] {
                let t = median_time(graph.as_mut(), batch, Duration::from_secs(3)).as_secs_f64() * 1e3;
                println!("| {w}x{h} | {} | {threads} | {batch} | {t:.2} | {:.2} |", graph.backend(), t / batch as f64);
            }
        }
    }
}

/// The crops (width, height) of the crop-size study (`scripts/crop-size-study`), 3:4 like the
/// input plane, each a multiple of 4 (the heatmaps are the stride-4 grid).
const CROP_SIZES: [[usize; 2]; 4] = [[96, 128], [120, 160], [144, 192], [192, 256]];

/// The shipped estimators' float and int8 graphs (`scripts/quantize-estimator`) through ONNX
/// Runtime with 2 threads, per batch.
fn shipped_estimator_table() {
    use inn3d_model::contract::{MODEL_JSON, ModelJson};
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    println!();
    println!("CPU: {}", inn3d_model::infer::cpu::CpuInt8::detect().summary());
    println!("| shipped estimator | graph | batch | ms/batch | ms/crop |");
    println!("|---|---|---|---|---|");
    for name in ["chair_photo", "sofa"] {
        let dir = models.join(name);
        let Some(graph) = ModelJson::read(&dir.join(MODEL_JSON)).ok().and_then(|j| j.graphs.keypoints) else {
            continue;
        };
        let int8 = graph.int8.map(|q| (format!("int8 {:?}", q.scheme), q.file));
        let files = std::iter::once(("float".to_string(), graph.file.clone())).chain(int8);
        for (precision, file) in files {
            let Ok(mut graph) = infer::load(&dir.join(&file), Backend::Ort, 2) else {
                println!("| models/{name} | {precision} | | skipped | |");
                continue;
            };
            for batch in [1, 4] {
                let t = median_time(graph.as_mut(), batch, Duration::from_secs(3)).as_secs_f64() * 1e3;
                println!("| models/{name} | {precision} | {batch} | {t:.2} | {:.2} |", t / batch as f64);
            }
        }
    }
}

/// The refinement after the interpreter per object: LM from a perturbed answer to exact and to
/// noisy keypoints (scores as weights), median over 200 synthetic chairs, one thread.
fn refinement_table(skeleton: &Skeleton) {
    use inn3d_model::camera::project;
    use inn3d_model::refine::Refinement;
    let generator = Generator::new(skeleton.clone(), SynthConfig::default(), 9).expect("synth");
    let refinement = Refinement::default();
    println!();
    println!(
        "| refinement ({} iterations at most) | objects | median µs/object | p90 µs/object |",
        refinement.iterations
    );
    println!("|---|---|---|---|");
    for (name, noise) in [("exact keypoints", 0.0), ("keypoints ± 3 px", 3.0)] {
        let mut times = Vec::new();
        for i in 0..200 {
            let truth = generator.sample(i).expect("sample").params;
            let mut x = project(skeleton, &truth).expect("projects");
            for (j, v) in x.iter_mut().enumerate() {
                *v += noise * (((j * 7 + i as usize * 13) % 11) as f64 / 5.0 - 1.0);
            }
            let mut start = truth.clone();
            start.angles.azimuth += 0.1;
            start.alpha[1] += 0.1 * start.alpha[0];
            let weights = vec![0.8f32; skeleton.num_keypoints()];
            let t = Instant::now();
            std::hint::black_box(refinement.refine(skeleton, &start, &x, &weights));
            times.push(t.elapsed());
        }
        times.sort();
        let us = |q: usize| times[q * times.len() / 100].as_secs_f64() * 1e6;
        println!("| {name} | {} | {:.0} | {:.0} |", times.len(), us(50), us(90));
    }
}

/// The shipped chair's `predict` per batch, plain and with mirror averaging (same inputs).
fn mirror_averaging_table() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair");
    println!();
    println!("| models/chair predict | backend | objects | plain ms | mirror averaging ms | ratio |");
    println!("|---|---|---|---|---|---|");
    for (backend, threads) in [(Backend::Ort, 0), (Backend::Tract, 1)] {
        let timed = |mirror_averaging: bool, batch: usize| -> Option<(String, Duration)> {
            let mut p = Predictor::open(
                &dir,
                Inference {
                    backend,
                    int8_estimator: Int8Mode::On,
                    mirror_averaging,
                    refinement: None,
                    view_hypotheses: None,
                },
                threads,
            )
            .map_err(|e| println!("| | {backend:?} | | skipped: {e} | | |"))
            .ok()?;
            let crops: Vec<f32> = (0..batch * p.crop_values()).map(|i| (i % 89) as f32 / 89.0).collect();
            let median = median_of(Duration::from_secs(3), || {
                p.predict(&crops, batch).expect("predict");
            });
            Some((p.backend().to_string(), median))
        };
        for batch in [1, 2, 4] {
            let (Some((name, plain)), Some((_, mirrored))) = (timed(false, batch), timed(true, batch)) else { break };
            println!(
                "| | {name} | {batch} | {:.2} | {:.2} | {:.2} |",
                plain.as_secs_f64() * 1e3,
                mirrored.as_secs_f64() * 1e3,
                mirrored.as_secs_f64() / plain.as_secs_f64()
            );
        }
    }
}
