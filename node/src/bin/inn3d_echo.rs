//! `inn3d_echo`: prints the node's answers one line per object (keypoints seen and their scores,
//! PCK@0.1 against `ground_truth/keypoints` when a mock camera publishes it, pose, confidence)
//! and writes each `debug_image` as a PNG: what `ros2 topic echo` would show, made readable.
//!
//! `inn3d_echo --ros-args -p frames:=20 -p out_dir:=runs/demo`

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_msgs::RosMessage;
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::Image;
use inn3d_node::bag_eval::pck;
use inn3d_node::ros;
use ros2_client::NodeOptions;
use ros2_client::dds::Subscription;

fn defaults() -> BTreeMap<String, ParamValue> {
    use ParamValue::*;
    [("frames", Integer(0)), ("out_dir", String("".into())), ("timeout", Double(0.0))]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
}

/// What arrived for one stamp.
#[derive(Default)]
struct Answer {
    keypoints: Option<ObjectKeypointsArray>,
    skeletons: Option<Skeleton3DArray>,
    truth: Option<ObjectKeypointsArray>,
}

fn main() -> Result<()> {
    inn3d_node::logging::init("warn,inn3d_echo=info");
    let args = RosArgs::parse(std::env::args().skip(1))?;
    let fqn = args.fully_qualified_name("inn3d_echo");
    let p = args.resolve_parameters(&fqn, defaults())?;
    let frames = p["frames"].as_i64().context("parameter frames must be an integer")?.max(0) as usize;
    let timeout = p["timeout"].as_f64().context("parameter timeout must be a number")?;
    let out_dir = p["out_dir"].as_str().filter(|s| !s.is_empty()).map(PathBuf::from);
    if let Some(dir) = &out_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }

    let context = ros::context_from_env()?;
    let mut node = context.new_node(ros::node_name(&fqn)?, NodeOptions::new())?;
    let qos = ros::output_qos(50);
    let keypoints_sub = ros::subscribe::<ObjectKeypointsArray>(&mut node, args.remap("keypoints"), qos.clone())?;
    let skeletons_sub = ros::subscribe::<Skeleton3DArray>(&mut node, args.remap("skeletons"), qos.clone())?;
    let truth_sub =
        ros::subscribe::<ObjectKeypointsArray>(&mut node, args.remap("ground_truth/keypoints"), qos.clone())?;
    let overlay_sub = ros::subscribe::<Image>(&mut node, args.remap("debug_image"), ros::output_qos(2))?;
    smol::spawn(node.spinner()?.spin()).detach();

    let start = Instant::now();
    let mut pending: BTreeMap<i64, Answer> = BTreeMap::new();
    let (mut printed, mut overlays, mut pck_sum, mut pck_n) = (0usize, 0usize, 0.0, 0usize);
    while frames == 0 || printed < frames {
        if timeout > 0.0 && start.elapsed().as_secs_f64() > timeout {
            tracing::warn!(printed, timeout, "timed out");
            break;
        }
        for k in take(&keypoints_sub) {
            let stamp = k.header.stamp.as_nanos();
            pending.entry(stamp).or_default().keypoints = Some(k);
        }
        for s in take(&skeletons_sub) {
            let stamp = s.header.stamp.as_nanos();
            pending.entry(stamp).or_default().skeletons = Some(s);
        }
        for t in take(&truth_sub) {
            let stamp = t.header.stamp.as_nanos();
            pending.entry(stamp).or_default().truth = Some(t);
        }
        for image in take(&overlay_sub) {
            if let Some(dir) = &out_dir {
                let path = dir.join(format!("overlay_{:04}.png", overlays));
                let saved = image::save_buffer(&path, &image.data, image.width, image.height, image::ColorType::Rgb8);
                match saved {
                    Ok(()) => overlays += 1,
                    Err(e) => tracing::warn!(path = %path.display(), error = %e, "could not write the overlay"),
                }
            }
        }
        let complete: Vec<i64> =
            pending.iter().filter(|(_, a)| a.keypoints.is_some() && a.skeletons.is_some()).map(|(s, _)| *s).collect();
        for stamp in complete {
            let answer = pending.remove(&stamp).expect("listed");
            for (sum, n) in print_frame(printed, &answer) {
                pck_sum += sum;
                pck_n += n;
            }
            printed += 1;
        }
        // Ground truth with no answer after a while: the frame was dropped on the way.
        pending.retain(|&stamp, _| ros::now().as_nanos() - stamp < 10_000_000_000);
        std::thread::sleep(Duration::from_millis(5));
    }
    let pck = if pck_n > 0 {
        format!(", mean PCK@0.1 {:.3} over {pck_n} objects", pck_sum / pck_n as f64)
    } else {
        String::new()
    };
    let written = out_dir.map(|d| format!(", {overlays} overlays in {}", d.display())).unwrap_or_default();
    println!("inn3d_echo: {printed} frames{pck}{written}");
    Ok(())
}

fn take<M: RosMessage + 'static>(sub: &Subscription<M>) -> Vec<M> {
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, _))) => out.push(m),
            Ok(None) => return out,
            Err(e) => tracing::warn!(topic = M::TYPE_NAME, error = ?e, "undecodable message skipped"),
        }
    }
}

/// Prints one line per object; returns (PCK, 1) for each object with ground truth.
fn print_frame(index: usize, answer: &Answer) -> Vec<(f64, usize)> {
    let (Some(keypoints), Some(skeletons)) = (&answer.keypoints, &answer.skeletons) else { return Vec::new() };
    let stamp = keypoints.header.stamp.as_nanos() as f64 * 1e-9;
    println!(
        "frame {index} stamp {stamp:.3} frame_id {:?}: {} object(s)",
        keypoints.header.frame_id,
        keypoints.objects.len()
    );
    let truth: BTreeMap<&str, &ObjectKeypoints> =
        answer.truth.iter().flat_map(|t| t.objects.iter().map(|o| (o.detection_id.as_str(), o))).collect();
    let mut pcks = Vec::new();
    for (k, s) in keypoints.objects.iter().zip(&skeletons.skeletons) {
        let visible = k.visible.iter().filter(|&&v| v).count();
        let mean_score = k.scores.iter().map(|&s| s as f64).sum::<f64>() / k.scores.len().max(1) as f64;
        let pck = truth.get(k.detection_id.as_str()).map(|t| pck(k, t));
        pcks.extend(pck.map(|p| (p, 1)));
        let p = &s.pose.pose.position;
        let q = &s.pose.pose.orientation;
        println!(
            "  {} [{}] keypoints {visible}/{} visible, mean score {mean_score:.2}{} | position ({:.2}, {:.2}, {:.2}) {} | orientation xyzw ({:.2}, {:.2}, {:.2}, {:.2}) | confidence {:.2}",
            k.category,
            k.detection_id,
            k.points.len(),
            pck.map(|p| format!(", PCK@0.1 {p:.2}")).unwrap_or_default(),
            p.x,
            p.y,
            p.z,
            if s.metric { "m" } else { "(crop units: no camera_info)" },
            q.x,
            q.y,
            q.z,
            q.w,
            s.confidence,
        );
    }
    pcks
}
