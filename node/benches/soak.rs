//! Soak and overload (issue 22): `inn3d_node` processes (the bundled chair model) fed over real
//! DDS by this process, which takes every answer's latency on one clock.
//!
//! 0. **Start-up**: the nodes start while frames already come; how soon each answers its first.
//! 1. **Soak**: `--cameras` mock cameras (default 4) at 30 Hz, one node per camera as a robot
//!    would run them (each pair on its own domain), for `--minutes` (default 10). Per node:
//!    answered / sent, what it dropped and skipped by reason (its `/diagnostics`), p50 / p99
//!    latency, and its resident memory after the warm-up, half-way, at its peak and at the end.
//! 2. **Overload**: one camera at three times the rate one node serves (measured first: the
//!    frames per second it answers when offered 400),
//!    for `--overload-seconds` (default 20); then frames at 30 Hz again: how long until they are
//!    answered (the target: within two frame periods) and how many of the first ten are.
//!
//! The process exits non-zero when a node dies or answers nothing after the overload; the
//! numbers themselves are printed, not asserted. Run inside a loopback-only namespace (DDS
//! multicasts); `.ci/run` runs a short version:
//! `unshare -n bash -c 'ip link set lo up && cargo bench --workspace --bench soak --offline -- --minutes 10'`
//!
//! `INN3D_SOAK_NODE=PATH` runs another build of the node (an A/B of allocators, say) in the same
//! bench.

use std::collections::BTreeMap;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::Skeleton3DArray;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::ros;
use inn3d_node::scene::SceneMaker;
use ros2_client::dds::{Context, ContextOptions};
use ros2_client::{Node, NodeName, NodeOptions, Publisher, Subscription};

const DOMAIN_BASE: u16 = 81;
const CAMERA_HZ: f64 = 30.0;

/// Resident memory of process `pid`, MB (`VmRSS` of `/proc/<pid>/status`).
fn rss_mb(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok());
    kb.map_or(f64::NAN, |kb| kb / 1024.0)
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted.get(((sorted.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN)
}

/// One camera's publishers, its node's answers and what was measured of them.
struct Camera {
    _context: Context,
    _node: Node,
    image_pub: Publisher<Image>,
    det_pub: Publisher<Detection2DArray>,
    answers: Subscription<Skeleton3DArray>,
    diagnostics: Subscription<DiagnosticArray>,
    process: Child,
    /// Stamp (ns) → when it was published, for frames not yet answered.
    pending: BTreeMap<i64, Instant>,
    sent: usize,
    latencies: Vec<f64>,
    last_diagnostics: Option<DiagnosticArray>,
    rss: Vec<f64>,
}

impl Camera {
    fn start(domain: u16, model_dir: &std::path::Path) -> Camera {
        let context = Context::with_options(ContextOptions::new().domain_id(domain)).expect("DDS context");
        let mut node = context.new_node(NodeName::new("/", "inn3d_soak").unwrap(), NodeOptions::new()).unwrap();
        let image_pub = ros::publisher::<Image>(&mut node, "/image", ros::sensor_qos(2)).unwrap();
        let det_pub = ros::publisher::<Detection2DArray>(&mut node, "/detections", ros::sensor_qos(2)).unwrap();
        let answers = ros::subscribe::<Skeleton3DArray>(&mut node, "/skeletons", ros::output_qos(200)).unwrap();
        let diagnostics = ros::subscribe::<DiagnosticArray>(&mut node, "/diagnostics", ros::output_qos(50)).unwrap();
        smol::spawn(node.spinner().unwrap().spin()).detach();
        let process = Command::new(node_binary())
            .args(["--ros-args", "-p", &format!("model_dir:={}", model_dir.display())])
            .args(["-p", "diagnostics_period:=1.0"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .spawn()
            .expect("starting inn3d_node");
        Camera {
            _context: context,
            _node: node,
            image_pub,
            det_pub,
            answers,
            diagnostics,
            process,
            pending: BTreeMap::new(),
            sent: 0,
            latencies: Vec::new(),
            last_diagnostics: None,
            rss: Vec::new(),
        }
    }

    /// Publishes one frame stamped now; `counted`: its answer's latency is kept.
    fn publish(&mut self, image: &Image, detections: &Detection2DArray, counted: bool) {
        let stamp = ros::now();
        let mut image = image.clone();
        let mut detections = detections.clone();
        image.header.stamp = stamp;
        detections.header.stamp = stamp;
        detections.detections.iter_mut().for_each(|d| d.header.stamp = stamp);
        self.det_pub.publish(detections).unwrap();
        self.image_pub.publish(image).unwrap();
        if counted {
            self.pending.insert(stamp.as_nanos(), Instant::now());
            self.sent += 1;
        }
    }

    /// Takes every answer and diagnostics message that arrived; the latencies of the answered
    /// frames that were counted.
    fn poll(&mut self) -> Vec<f64> {
        let mut new = Vec::new();
        while let Ok(Some((answer, _))) = self.answers.take() {
            if let Some(t) = self.pending.remove(&answer.header.stamp.as_nanos()) {
                new.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        while let Ok(Some((d, _))) = self.diagnostics.take() {
            self.last_diagnostics = Some(d);
        }
        self.latencies.extend(&new);
        new
    }

    /// Forgets what was measured (after a warm-up or between phases).
    fn reset(&mut self) {
        self.pending.clear();
        self.sent = 0;
        self.latencies.clear();
        self.rss.clear();
    }

    fn alive(&mut self) -> bool {
        matches!(self.process.try_wait(), Ok(None))
    }

    /// The node's counters of dropped and skipped input, from its last `/diagnostics`.
    fn dropped(&self) -> String {
        let Some(d) = &self.last_diagnostics else { return "no /diagnostics".into() };
        let counters: Vec<String> = d
            .status
            .iter()
            .flat_map(|s| &s.values)
            .filter(|kv| kv.key.starts_with("skipped_") || kv.key.starts_with("sync_"))
            .filter(|kv| kv.value != "0")
            .map(|kv| format!("{} {}", kv.key.trim_start_matches("skipped_"), kv.value))
            .collect();
        if counters.is_empty() { "none".into() } else { counters.join(", ") }
    }

    fn row(&mut self, name: &str) -> String {
        self.latencies.sort_by(f64::total_cmp);
        let middle = self.rss.get(self.rss.len() / 2).copied().unwrap_or(f64::NAN);
        let (first, peak, last) = (
            self.rss.first().copied().unwrap_or(f64::NAN),
            self.rss.iter().copied().fold(f64::NAN, f64::max),
            self.rss.last().copied().unwrap_or(f64::NAN),
        );
        format!(
            "| {name} | {}/{} | {:.1} | {:.1} | {} | {first:.0} | {middle:.0} | {peak:.0} | {last:.0} | {:+.1} % |",
            self.latencies.len(),
            self.sent,
            quantile(&self.latencies, 0.5),
            quantile(&self.latencies, 0.99),
            self.dropped(),
            100.0 * (last / first - 1.0)
        )
    }
}

impl Drop for Camera {
    fn drop(&mut self) {
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

/// `--name VALUE` of the command line, or `default`.
fn arg(name: &str, default: f64) -> f64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)?.parse().ok()).unwrap_or(default)
}

/// Runs `cameras` for `seconds`, each publishing at `rate_hz`, sampling memory every second.
fn run(cameras: &mut [Camera], image: &Image, detections: &Detection2DArray, rate_hz: f64, seconds: f64) {
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut next_frame = start;
    let mut next_sample = start;
    while start.elapsed().as_secs_f64() < seconds {
        let now = Instant::now();
        if now >= next_frame {
            cameras.iter_mut().for_each(|c| c.publish(image, detections, true));
            next_frame += period;
        }
        if now >= next_sample {
            cameras.iter_mut().for_each(|c| c.rss.push(rss_mb(c.process.id())));
            next_sample += Duration::from_secs(1);
        }
        cameras.iter_mut().for_each(|c| {
            c.poll();
        });
        std::thread::sleep(Duration::from_micros(500));
    }
}

/// Waits up to `timeout` for the answers still pending.
fn settle(cameras: &mut [Camera], timeout: Duration) {
    let start = Instant::now();
    while start.elapsed() < timeout && cameras.iter().any(|c| !c.pending.is_empty()) {
        cameras.iter_mut().for_each(|c| {
            c.poll();
        });
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The node under test: this build's, or `INN3D_SOAK_NODE`.
fn node_binary() -> std::path::PathBuf {
    std::env::var_os("INN3D_SOAK_NODE").map_or_else(|| env!("CARGO_BIN_EXE_inn3d_node").into(), Into::into)
}

fn main() {
    let minutes = arg("--minutes", 10.0);
    let overload_seconds = arg("--overload-seconds", 20.0);
    let count = arg("--cameras", 4.0) as usize;
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model_dir = repo.join("models/chair");
    let model = ModelJson::read(&model_dir.join(MODEL_JSON)).unwrap();
    let mut maker = SceneMaker::new(model, 640, 480, 1, 7000).unwrap();
    let header = Header { stamp: Time::default(), frame_id: "camera_optical_frame".into() };
    let scene = maker.next(&header).unwrap();
    let (image, detections) = (scene.image.clone(), scene.detections.clone());
    let mut failed = Vec::new();

    // Start-up: frames at the camera's rate from the moment the nodes start; the first answer.
    let started = Instant::now();
    let mut cameras: Vec<Camera> = (0..count).map(|i| Camera::start(DOMAIN_BASE + i as u16, &model_dir)).collect();
    let mut first_answer = vec![f64::NAN; count];
    while started.elapsed() < Duration::from_secs(20) && first_answer.iter().any(|t| t.is_nan()) {
        for (c, first) in cameras.iter_mut().zip(&mut first_answer) {
            c.publish(&image, &detections, true);
            if !c.poll().is_empty() && first.is_nan() {
                *first = started.elapsed().as_secs_f64();
            }
        }
        std::thread::sleep(Duration::from_secs_f64(1.0 / CAMERA_HZ));
    }
    let firsts: Vec<String> = first_answer.iter().map(|t| format!("{t:.2} s")).collect();
    println!(
        "start-up: {count} nodes started at once, frames at {CAMERA_HZ} Hz from then on; first answer after {}",
        firsts.join(", ")
    );
    if first_answer.iter().any(|t| t.is_nan()) {
        failed.push("a node answered nothing within 20 s of its start".to_string());
    }
    run(&mut cameras, &image, &detections, CAMERA_HZ, 3.0);
    settle(&mut cameras, Duration::from_secs(2));
    cameras.iter_mut().for_each(Camera::reset);

    println!(
        "soak: {count} cameras at {CAMERA_HZ} Hz (640×480 rgb8, one chair each), one inn3d_node per camera, {minutes} min ({})",
        node_binary().display()
    );
    println!(
        "| node | answered/sent | p50 ms | p99 ms | dropped and skipped (its /diagnostics) | RSS MB after warm-up | half-way | peak | end | end vs after warm-up |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    run(&mut cameras, &image, &detections, CAMERA_HZ, minutes * 60.0);
    settle(&mut cameras, Duration::from_secs(3));
    std::thread::sleep(Duration::from_millis(1200)); // one more /diagnostics period
    for (i, c) in cameras.iter_mut().enumerate() {
        c.poll();
        println!("{}", c.row(&format!("camera {i}")));
        if !c.alive() {
            failed.push(format!("the node of camera {i} died during the soak"));
        }
    }
    cameras.truncate(1);

    // What one node serves: the rate it answers when offered more than it can take.
    let camera = &mut cameras[..1];
    camera[0].reset();
    run(camera, &image, &detections, 400.0, 3.0);
    let serve_hz = (camera[0].latencies.len() as f64 / 3.0).max(1.0);
    settle(camera, Duration::from_secs(2));
    let overload_hz = 3.0 * serve_hz;
    camera[0].reset();
    run(camera, &image, &detections, overload_hz, overload_seconds);
    let during = (camera[0].latencies.len(), camera[0].sent);
    let overload_row = camera[0].row("camera 0, overloaded");

    // Recovery: frames at the camera's rate again, answered how soon?
    let (_, pending_before) = (camera[0].poll(), camera[0].pending.len());
    camera[0].pending.clear();
    let after = Instant::now();
    let mut first_answer_ms = f64::NAN;
    let mut answered_of_ten = 0;
    for _ in 0..10 {
        camera[0].publish(&image, &detections, true);
        let next = Instant::now() + Duration::from_secs_f64(1.0 / CAMERA_HZ);
        while Instant::now() < next {
            for _ in camera[0].poll() {
                answered_of_ten += 1;
                if first_answer_ms.is_nan() {
                    first_answer_ms = after.elapsed().as_secs_f64() * 1e3;
                }
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline && !camera[0].pending.is_empty() {
        for _ in camera[0].poll() {
            answered_of_ten += 1;
            if first_answer_ms.is_nan() {
                first_answer_ms = after.elapsed().as_secs_f64() * 1e3;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(1200));
    camera[0].poll();
    println!();
    println!(
        "overload: one node answers {serve_hz:.0} frames/s when offered 400/s; three times that, {overload_hz:.0} Hz, for {overload_seconds} s: answered {}/{}, the node dropped what it could not serve oldest-first (dropped_overload; the rest never reached it: DDS keep-last depth 2), {pending_before} unanswered when it ended",
        during.0, during.1
    );
    println!(
        "| node | answered/sent | p50 ms | p99 ms | dropped and skipped (its /diagnostics) | RSS MB at the start | half-way | peak | end | end vs start |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!("{overload_row}");
    let periods = first_answer_ms / (1000.0 / CAMERA_HZ);
    println!(
        "recovery: then 10 frames at {CAMERA_HZ} Hz: the first answer {first_answer_ms:.1} ms after the overload ended ({periods:.1} frame periods); {answered_of_ten} of the 10 answered; node now: {}",
        camera[0].dropped()
    );
    if answered_of_ten == 0 {
        failed.push("no frame answered after the overload".into());
    }
    if !camera[0].alive() {
        failed.push("the node died during the overload".into());
    }
    if !failed.is_empty() {
        eprintln!("soak failed: {}", failed.join("; "));
        std::process::exit(1);
    }
}
