//! Image → skeleton latency through the real DDS path: this process publishes 640×480 rgb8
//! images with 1 or 4 detections, `inn3d_node` (a separate process, the bundled chair model)
//! answers, and this process takes the time from publishing an image to receiving its
//! Skeleton3DArray (one clock: both ends are here). The model is the node's bundled chair
//! (`models/chair_photo`), or `INN3D_BENCH_MODEL=DIR`. Frames go at a rate the node keeps up with,
//! so the numbers are per-frame latency, not queueing. One node per ONNX Runtime setting
//! (intra-op threads 2 and 1, spin-waiting off and on: `inference_threads`,
//! `inference_spinning`), each with its CPU time per frame read from `/proc/<pid>/stat`
//! (user + system, over the measured frames and the waits between them).
//!
//! One more node at the default setting takes its frames over iceoryx2 shared memory instead
//! (`image_transport:=iceoryx2`; the detections and the answers stay on DDS): the same node
//! without the 900 KB frame's DDS serialization, fragmentation and reassembly. Each node's CPU is
//! also split by thread (its main loop, the ONNX Runtime pool, RustDDS's threads, the async
//! runtime) from `/proc/<pid>/task/*/stat`.
//!
//! Beside it, in the same run, the Python comparator `benches/python_node.py` (what a Python
//! user would write: Cyclone DDS, onnxruntime and numpy from the project's `.venv`, the same
//! graphs, crops and decoding) with the same two ONNX Runtime settings of 2 threads; its 2D
//! keypoints are checked against ours. Without `.venv` (the README's second command) its rows
//! are left out with a line saying so.
//!
//! Run inside a loopback-only namespace (DDS multicasts):
//! `unshare -n bash -c 'ip link set lo up && cargo bench --workspace --bench dds_latency --offline'`

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::proc_cpu::{process_cpu_seconds as cpu_seconds, stat_cpu_seconds};
use inn3d_node::ros;
use inn3d_node::scene::SceneMaker;
use inn3d_node::shm::frames::FramePublisher;
use ros2_client::dds::{Context, ContextOptions};
use ros2_client::{NodeName, NodeOptions};

const DOMAIN: u16 = 71;
const FRAMES: usize = 100;
const WARMUP: usize = 10;
const RATE_HZ: f64 = 5.0;
/// The iceoryx2 service of the frames for the node that takes them from shared memory.
const SHM_SERVICE: &str = "inn3d_bench/dds_latency/image";

/// The node's threads by what they do, from their names: the main thread (the loop: sync, crops,
/// decoding, messages, and its share of ONNX Runtime's work), RustDDS's participant and discovery
/// threads (receiving, reassembling and sending datagrams), the async runtime, and the unnamed
/// rest (ONNX Runtime's intra-op pools; they inherit the process's name). What threads that ended
/// used (the pipeline's per-frame crop thread) is in the process's total only: the table shows it
/// as the total less these.
const THREAD_GROUPS: [&str; 4] = ["main loop", "ONNX Runtime pool", "RustDDS", "async runtime"];

/// CPU seconds per [`THREAD_GROUPS`] entry of process `pid`, from `/proc/<pid>/task/*/stat`.
fn thread_cpu_seconds(pid: u32) -> [f64; 4] {
    let mut groups = [0.0; 4];
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return [f64::NAN; 4] };
    for task in tasks.flatten() {
        let path = task.path();
        let name = std::fs::read_to_string(path.join("comm")).unwrap_or_default();
        let group = if task.file_name().to_str() == Some(&pid.to_string()) {
            0
        } else if name.starts_with("RustDDS") {
            2
        } else if name.starts_with("smol") || name.starts_with("async-io") {
            3
        } else {
            1
        };
        groups[group] += stat_cpu_seconds(&path.join("stat").display().to_string());
    }
    groups
}

/// How the frames reach the node: the `image` topic over DDS, or an iceoryx2 service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Transport {
    Dds,
    Iceoryx2,
}

impl std::fmt::Display for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Transport::Dds => "DDS",
            Transport::Iceoryx2 => "iceoryx2",
        })
    }
}

/// Which node answers: ours, or the Python comparator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Implementation {
    Node,
    Python,
}

impl std::fmt::Display for Implementation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Implementation::Node => "inn3d_node",
            Implementation::Python => "Python",
        })
    }
}

/// One process under measurement: our node or the Python comparator, with its ONNX Runtime setting.
struct Subject {
    implementation: Implementation,
    threads: usize,
    spinning: bool,
    transport: Transport,
}

impl Subject {
    fn spawn(&self, repo: &std::path::Path, model_dir: &std::path::Path) -> Option<std::process::Child> {
        let (threads, spinning) = (self.threads, self.spinning);
        let mut command = if self.implementation == Implementation::Python {
            let python = repo.join(".venv/bin/python3");
            if !python.exists() {
                return None;
            }
            let mut c = Command::new(python);
            c.arg(repo.join("node/benches/python_node.py"))
                .args(["--domain", &DOMAIN.to_string(), "--model", &model_dir.display().to_string()])
                .args(["--threads", &threads.to_string()]);
            if spinning {
                c.arg("--spinning");
            }
            c
        } else {
            let mut c = Command::new(env!("CARGO_BIN_EXE_inn3d_node"));
            c.args(["--ros-args", "-p", &format!("model_dir:={}", model_dir.display()), "-p", "input_depth:=2"])
                .args([
                    "-p",
                    &format!("inference_threads:={threads}"),
                    "-p",
                    &format!("inference_spinning:={spinning}"),
                ])
                .args(["-p", "diagnostics_period:=1.0"]);
            if self.transport == Transport::Iceoryx2 {
                c.args(["-p", "image_transport:=iceoryx2", "-p", &format!("iceoryx2_image_service:={SHM_SERVICE}")]);
            }
            c
        };
        let child = command
            .env("ROS_DOMAIN_ID", DOMAIN.to_string())
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .spawn()
            .expect("starting the node under measurement");
        Some(child)
    }
}

fn main() {
    use Implementation::{Node, Python};
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // The bundled chair model (the node's default), or another with INN3D_BENCH_MODEL=DIR.
    let model_dir = std::env::var_os("INN3D_BENCH_MODEL")
        .map(|dir| repo.join(dir)) // relative to the repository, not to node/ where benches run
        .unwrap_or_else(|| inn3d_node::resolve_model_dir(None));
    let context = Context::with_options(ContextOptions::new().domain_id(DOMAIN)).expect("DDS context");
    let mut node = context.new_node(NodeName::new("/", "inn3d_bench").unwrap(), NodeOptions::new()).unwrap();
    let image_pub = ros::publisher::<Image>(&mut node, "/image", ros::sensor_qos(2)).unwrap();
    let mut shm_pub = FramePublisher::new("inn3d_bench", SHM_SERVICE).expect("iceoryx2 frame publisher");
    let det_pub = ros::publisher::<Detection2DArray>(&mut node, "/detections", ros::sensor_qos(2)).unwrap();
    let answers = ros::subscribe::<Skeleton3DArray>(&mut node, "/skeletons", ros::output_qos(50)).unwrap();
    let diagnostics = ros::subscribe::<DiagnosticArray>(&mut node, "/diagnostics", ros::output_qos(50)).unwrap();
    let keypoints = ros::subscribe::<ObjectKeypointsArray>(&mut node, "/keypoints", ros::output_qos(50)).unwrap();
    smol::spawn(node.spinner().unwrap().spin()).detach();

    let model = ModelJson::read(&model_dir.join(MODEL_JSON)).unwrap();
    let mut maker = SceneMaker::new(model, 640, 480, 1, 7000).unwrap();
    let header = Header { stamp: Time::default(), frame_id: "camera_optical_frame".into() };
    let scene = maker.next(&header).unwrap();
    shm_pub.reserve(scene.image.data.len()).expect("iceoryx2 samples for the frames");

    println!(
        "image → skeleton latency over DDS (loopback, 640×480 rgb8, {FRAMES} frames at {RATE_HZ} Hz after {WARMUP} warm-up)"
    );
    println!(
        "| node | frames over | inference_threads | inference_spinning | objects | answered | p50 ms | p90 ms | p99 ms | max ms | CPU ms/frame |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut stage_rows = Vec::new();
    let mut thread_rows = Vec::new();
    let mut summary: BTreeMap<(Implementation, bool, usize), (f64, f64)> = BTreeMap::new();
    // The first answer's 2D keypoints of each implementation, per object count (the frames are alike).
    let mut first_keypoints: BTreeMap<(Implementation, usize), Vec<f64>> = BTreeMap::new();
    use Transport::{Dds, Iceoryx2};
    let subjects = [
        (Node, 2, false, Dds),
        (Node, 2, true, Dds),
        (Node, 1, false, Dds),
        (Node, 1, true, Dds),
        (Node, 2, false, Iceoryx2),
        (Python, 2, false, Dds),
        (Python, 2, true, Dds),
    ]
    .map(|(implementation, threads, spinning, transport)| Subject { implementation, threads, spinning, transport });
    for subject in &subjects {
        let (threads, spinning, transport) = (subject.threads, subject.spinning, subject.transport);
        let Some(mut node_proc) = subject.spawn(&repo, &model_dir) else {
            println!(
                "| {} | {transport} | {threads} | {spinning} | – | not run: no .venv (pip install -r requirements-dev.txt) | | | | | |",
                subject.implementation
            );
            continue;
        };
        // Discovery and model loading (Python's imports take longer).
        std::thread::sleep(Duration::from_secs(if subject.implementation == Python { 7 } else { 4 }));
        for objects in [1usize, 4] {
            // The scene's box, and copies shifted across the image for more objects.
            let mut detections = scene.detections.clone();
            let first = detections.detections[0].clone();
            detections.detections = (0..objects)
                .map(|k| {
                    let mut d = first.clone();
                    d.bbox.center.position.x = 120.0 + 133.0 * k as f64;
                    d.id = format!("{k}");
                    d
                })
                .collect();
            let mut sent: BTreeMap<i64, Instant> = BTreeMap::new();
            let mut cpu_start = None;
            let mut threads_start = [f64::NAN; 4];
            let mut latencies = Vec::new();
            // Per stage, the node's per-second means over the measured frames.
            let mut stages: BTreeMap<String, Vec<f64>> = BTreeMap::new();
            let start = Instant::now();
            for i in 0..FRAMES + WARMUP {
                let stamp = ros::now();
                let mut image = scene.image.clone();
                image.header.stamp = stamp;
                detections.header.stamp = stamp;
                detections.detections.iter_mut().for_each(|d| d.header.stamp = stamp);
                let published = Instant::now();
                det_pub.publish(detections.clone()).unwrap();
                match transport {
                    Dds => image_pub.publish(image).unwrap(),
                    Iceoryx2 => _ = shm_pub.publish(&image).expect("publishing a frame over iceoryx2"),
                }
                if i >= WARMUP {
                    sent.insert(stamp.as_nanos(), published);
                }
                if i + 1 == WARMUP {
                    cpu_start = Some(cpu_seconds(node_proc.id()));
                    threads_start = thread_cpu_seconds(node_proc.id());
                }
                let next = start + Duration::from_secs_f64((i + 1) as f64 / RATE_HZ);
                while Instant::now() < next {
                    while let Ok(Some((answer, _))) = answers.take() {
                        if let Some(t) = sent.remove(&answer.header.stamp.as_nanos()) {
                            assert_eq!(answer.skeletons.len(), objects);
                            latencies.push(t.elapsed().as_secs_f64() * 1e3);
                        }
                    }
                    while let Ok(Some((k, _))) = keypoints.take() {
                        let points = k.objects.iter().flat_map(|o| o.points.iter().flat_map(|p| [p.x, p.y]));
                        first_keypoints.entry((subject.implementation, objects)).or_insert_with(|| points.collect());
                    }
                    while let Ok(Some((d, _))) = diagnostics.take() {
                        if i < WARMUP + 5 {
                            continue; // windows that may hold warm-up frames
                        }
                        for kv in d.status.iter().flat_map(|s| &s.values) {
                            let stage = kv.key.strip_prefix("stage_").and_then(|k| k.strip_suffix("_ms_mean"));
                            if let (Some(stage), Ok(ms)) = (stage, kv.value.parse::<f64>()) {
                                stages.entry(stage.to_string()).or_default().push(ms);
                            }
                        }
                    }
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
            latencies.sort_by(f64::total_cmp);
            let q = |p: f64| {
                latencies.get(((latencies.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN)
            };
            let cpu_ms = (cpu_seconds(node_proc.id()) - cpu_start.unwrap_or(f64::NAN)) * 1e3 / FRAMES as f64;
            let threads_end = thread_cpu_seconds(node_proc.id());
            let per_thread =
                std::array::from_fn::<f64, 4, _>(|g| (threads_end[g] - threads_start[g]) * 1e3 / FRAMES as f64);
            println!(
                "| {} | {transport} | {threads} | {spinning} | {objects} | {}/{FRAMES} | {:.1} | {:.1} | {:.1} | {:.1} | {cpu_ms:.1} |",
                subject.implementation,
                latencies.len(),
                q(0.5),
                q(0.9),
                q(0.99),
                latencies.last().copied().unwrap_or(f64::NAN)
            );
            let mean = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let stage_means: BTreeMap<String, f64> = stages.iter().map(|(k, v)| (k.clone(), mean(v))).collect();
            if threads == 2 && transport == Dds {
                summary.insert((subject.implementation, spinning, objects), (q(0.5), cpu_ms));
            }
            if subject.implementation == Node {
                // The graphs: the estimator, and `lift` (decoding, the interpreter, the projection)
                // as an upper bound on the interpreter graph.
                let graphs: f64 =
                    ["estimator", "lift"].iter().map(|s| stage_means.get(*s).copied().unwrap_or(f64::NAN)).sum();
                thread_rows.push((transport, threads, spinning, objects, per_thread, cpu_ms, graphs));
                stage_rows.push((transport, threads, spinning, objects, stage_means, q(0.5), graphs));
            }
        }
        let _ = node_proc.kill();
        let _ = node_proc.wait();
    }
    // Where a frame's time goes inside the node (its /diagnostics stage means), against the
    // latency measured here: the rest is DDS delivery of the image in and the answer out.
    const STAGES: [&str; 7] = ["wait", "crop", "estimator", "lift", "pose", "messages", "publish"];
    println!();
    println!("per-stage means inside the node, ms (from its /diagnostics), and the rest of the p50 latency");
    println!(
        "| frames over | inference_threads | inference_spinning | objects | {} | sum | p50 latency | outside the node | outside the graphs |",
        STAGES.join(" | ")
    );
    println!("|---|---|---|---|{}---|---|---|---|", "---|".repeat(STAGES.len()));
    for (transport, threads, spinning, objects, means, p50, graphs) in stage_rows {
        let values: Vec<f64> = STAGES.iter().map(|s| means.get(*s).copied().unwrap_or(f64::NAN)).collect();
        let sum: f64 = values.iter().sum();
        let cells: Vec<String> = values.iter().map(|v| format!("{v:.2}")).collect();
        println!(
            "| {transport} | {threads} | {spinning} | {objects} | {} | {sum:.2} | {p50:.1} | {:.1} | {:.1} |",
            cells.join(" | "),
            p50 - sum,
            p50 - graphs
        );
    }
    // Where the node's CPU goes, by thread, against the graphs' wall time in the node.
    println!();
    println!("inn3d_node's CPU per frame by thread, ms (from /proc/<pid>/task), against its graphs' time");
    println!(
        "| frames over | inference_threads | inference_spinning | objects | {} | ended threads | CPU ms/frame | graphs ms (estimator + lift) | CPU / graphs |",
        THREAD_GROUPS.join(" | ")
    );
    println!("|---|---|---|---|{}---|---|---|---|", "---|".repeat(THREAD_GROUPS.len()));
    for (transport, threads, spinning, objects, per_thread, cpu_ms, graphs) in thread_rows {
        let cells: Vec<String> = per_thread.iter().map(|v| format!("{v:.2}")).collect();
        println!(
            "| {transport} | {threads} | {spinning} | {objects} | {} | {:.2} | {cpu_ms:.1} | {graphs:.2} | {:.2}× |",
            cells.join(" | "),
            cpu_ms - per_thread.iter().sum::<f64>(),
            cpu_ms / graphs
        );
    }
    // The lead over Python at 2 threads, per spinning setting and object count, and whether the
    // two computed the same keypoints.
    println!();
    println!("inn3d_node against the Python comparator (2 intra-op threads, same run)");
    println!("| inference_spinning | objects | p50 Python / node | CPU Python / node | max keypoint difference px |");
    println!("|---|---|---|---|---|");
    for spinning in [false, true] {
        for objects in [1usize, 4] {
            let (Some(n), Some(p)) =
                (summary.get(&(Node, spinning, objects)), summary.get(&(Python, spinning, objects)))
            else {
                continue;
            };
            let difference = match (first_keypoints.get(&(Node, objects)), first_keypoints.get(&(Python, objects))) {
                (Some(a), Some(b)) if a.len() == b.len() => {
                    format!("{:.2e}", a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max))
                }
                _ => "–".to_string(),
            };
            println!("| {spinning} | {objects} | {:.2}× | {:.2}× | {difference} |", p.0 / n.0, p.1 / n.1);
        }
    }
}
