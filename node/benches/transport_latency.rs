//! Frame handoff between two processes on one host, DDS (ros2-client, sensor_msgs/Image) vs
//! iceoryx2 (shared memory, `inn3d_node::shm::frames`): this process publishes rgb8 frames
//! stamped with the wall clock at sending, a child process (this binary again) receives them,
//! reads the first and last pixel byte, and takes `now − stamp`. Both subscribers block until a
//! sample is there (ros2-client's async take; iceoryx2's wake-up event), neither polls. CPU per frame is each process's
//! user + system time (getrusage) over the run, divided by the frames. Frames go at a rate both
//! transports keep up with, so the numbers are per-frame cost, not queueing.
//!
//! Run inside a loopback-only namespace (DDS multicasts):
//! `unshare -n bash -c 'ip link set lo up && cargo bench -p inn3d-node --bench transport_latency --offline'`

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::image::encode_rgb8;
use inn3d_node::ros;
use inn3d_node::shm::frames::{FramePublisher, FrameSubscriber};
use ros2_client::dds::{Context, ContextOptions};
use ros2_client::{NodeName, NodeOptions};

const DOMAIN: u16 = 77;
const FRAMES: usize = 150;
const WARMUP: usize = 10;
const RATE_HZ: f64 = 15.0;
const SIZES: [(usize, usize); 2] = [(640, 480), (1920, 1080)];

/// User + system CPU seconds of this process so far.
fn cpu_seconds() -> f64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `usage` is a valid, writable rusage.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

fn wall_ns() -> i64 {
    ros::now().as_nanos()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn service(width: usize) -> String {
    format!("inn3d/bench{}/{width}", std::process::id())
}

/// The child: receive until FRAMES + WARMUP frames came or nothing came for 3 s; print one line
/// `received latency_ms... | cpu_s`.
#[derive(Default)]
struct Received {
    count: usize,
    latencies_ms: Vec<f64>,
}

impl Received {
    fn record(&mut self, stamp_ns: i64, first: u8, last: u8) {
        let latency = (wall_ns() - stamp_ns) as f64 * 1e-6;
        std::hint::black_box((first, last));
        self.count += 1;
        if self.count > WARMUP {
            self.latencies_ms.push(latency);
        }
    }
}

fn subscriber(transport: &str, width: usize, service_name: &str) {
    let mut got = Received::default();
    let mut last_frame = Instant::now();
    let cpu_start;
    match transport {
        "dds" => {
            let context = Context::with_options(ContextOptions::new().domain_id(DOMAIN)).unwrap();
            let mut node = context.new_node(NodeName::new("/", "bench_sub").unwrap(), NodeOptions::new()).unwrap();
            let topic = format!("/bench_image_{width}");
            let sub = ros::subscribe::<Image>(&mut node, &topic, ros::sensor_qos(2)).unwrap();
            smol::spawn(node.spinner().unwrap().spin()).detach();
            println!("ready");
            cpu_start = cpu_seconds();
            while got.count < FRAMES + WARMUP && last_frame.elapsed() < Duration::from_secs(3) {
                // Blocks until the reader has a sample (ros2-client's async take), at most 1 s.
                let next = smol::block_on(smol::future::or(async { Some(sub.async_take().await) }, async {
                    smol::Timer::after(Duration::from_secs(1)).await;
                    None
                }));
                if let Some(Ok((img, _))) = next {
                    got.record(img.header.stamp.as_nanos(), img.data[0], img.data[img.data.len() - 1]);
                    last_frame = Instant::now();
                }
            }
        }
        _ => {
            let sub = FrameSubscriber::new("bench_sub", service_name).unwrap();
            println!("ready");
            cpu_start = cpu_seconds();
            while got.count < FRAMES + WARMUP && last_frame.elapsed() < Duration::from_secs(3) {
                match sub.receive().unwrap() {
                    Some(frame) => {
                        let bytes = frame.bytes();
                        got.record(frame.header().stamp.as_nanos(), bytes[0], bytes[bytes.len() - 1]);
                        last_frame = Instant::now();
                    }
                    // Blocks until the publisher's wake-up event, at most 1 s.
                    None => {
                        sub.wait(Duration::from_secs(1)).unwrap();
                    }
                }
            }
        }
    }
    let cpu = cpu_seconds() - cpu_start;
    let list: Vec<String> = got.latencies_ms.iter().map(|l| format!("{l:.4}")).collect();
    println!("{} {} | {cpu}", got.count, list.join(" "));
    std::io::stdout().flush().unwrap();
}

struct Row {
    received: usize,
    p50: f64,
    p99: f64,
    pub_cpu_ms: f64,
    sub_cpu_ms: f64,
}

fn run(transport: &str, width: usize, height: usize) -> Row {
    let service_name = service(width);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--subscriber", transport, &width.to_string(), &service_name])
        .stdout(Stdio::piped())
        .spawn()
        .expect("starting the subscriber");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "ready");

    let image =
        encode_rgb8(Header::default(), width, height, (0..width * height * 3).map(|i| (i % 251) as u8).collect());
    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let mut send: Box<dyn FnMut(&Image)> = match transport {
        "dds" => {
            let context = Context::with_options(ContextOptions::new().domain_id(DOMAIN)).unwrap();
            let mut node = context.new_node(NodeName::new("/", "bench_pub").unwrap(), NodeOptions::new()).unwrap();
            let topic = format!("/bench_image_{width}");
            let publisher = ros::publisher::<Image>(&mut node, &topic, ros::sensor_qos(2)).unwrap();
            smol::spawn(node.spinner().unwrap().spin()).detach();
            std::thread::sleep(Duration::from_secs(2)); // discovery
            Box::new(move |img: &Image| {
                // The participant and node live as long as the publisher.
                let _ = (&context, &node);
                let _ = publisher.publish(img.clone());
            })
        }
        _ => {
            let mut publisher = FramePublisher::new("bench_pub", &service_name).unwrap();
            publisher.reserve(image.data.len()).unwrap();
            std::thread::sleep(Duration::from_millis(200));
            Box::new(move |img: &Image| {
                publisher.publish(img).unwrap();
            })
        }
    };
    let cpu_start = cpu_seconds();
    let start = Instant::now();
    let mut frame = image;
    for i in 0..FRAMES + WARMUP {
        frame.header.stamp = ros::now();
        send(&frame);
        if let Some(wait) = (start + period * (i as u32 + 1)).checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    let pub_cpu = cpu_seconds() - cpu_start;
    let line = lines.next().expect("subscriber result").unwrap();
    child.wait().unwrap();
    let (data, cpu) = line.split_once(" | ").unwrap();
    let mut fields = data.split_whitespace();
    let received: usize = fields.next().unwrap().parse().unwrap();
    let mut latencies: Vec<f64> = fields.map(|f| f.parse().unwrap()).collect();
    latencies.sort_by(f64::total_cmp);
    let sub_cpu: f64 = cpu.trim().parse().unwrap();
    let frames = (FRAMES + WARMUP) as f64;
    Row {
        received,
        p50: percentile(&latencies, 0.5),
        p99: percentile(&latencies, 0.99),
        pub_cpu_ms: pub_cpu / frames * 1e3,
        sub_cpu_ms: sub_cpu / received.max(1) as f64 * 1e3,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--subscriber") {
        return subscriber(&args[i + 1], args[i + 2].parse().unwrap(), &args[i + 3]);
    }
    println!(
        "frame handoff between two processes, {} frames at {RATE_HZ} Hz after {WARMUP} warm-up (DDS: loopback, best effort)",
        FRAMES
    );
    println!("| transport | frame | received | p50 ms | p99 ms | publisher CPU ms/frame | subscriber CPU ms/frame |");
    println!("|---|---|---|---|---|---|---|");
    for (width, height) in SIZES {
        for transport in ["dds", "iceoryx2"] {
            let r = run(transport, width, height);
            println!(
                "| {transport} | {width}×{height} rgb8 | {}/{} | {:.3} | {:.3} | {:.3} | {:.3} |",
                r.received,
                FRAMES + WARMUP,
                r.p50,
                r.p99,
                r.pub_cpu_ms,
                r.sub_cpu_ms
            );
        }
    }
}
