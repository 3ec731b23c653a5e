//! `mock_camera`: publishes rendered scenes of known objects (the model's category, drawn by
//! `inn3d_model::render` with another seed than training) at a fixed rate: `image` (rgb8),
//! `detections` (one box per object: the region its input plane covers), `camera_info`, and the
//! ground truth on `ground_truth/keypoints` (2D, image pixels) and `ground_truth/skeletons`
//! (3D keypoints in the object frame, alpha, rotation, 1/f).
//!
//! `mock_camera --ros-args -p model_dir:=models/chair -p rate:=5.0 -p frames:=0`

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_model::export::{MODEL_JSON, ModelJson};
use inn3d_model::render::background::paint_background;
use inn3d_model::render::raster::Canvas;
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::synth::SynthConfig;

use inn3d_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion};
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray, Skeleton3D, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};
use inn3d_node::image::encode_rgb8;
use inn3d_node::pose::quaternion_xyzw;
use inn3d_node::{resolve_model_dir, ros};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ros2_client::{NodeName, NodeOptions};

fn defaults() -> BTreeMap<String, ParamValue> {
    use ParamValue::*;
    [
        ("model_dir", String("".into())),
        ("rate", Double(5.0)),
        ("frames", Integer(0)),
        ("width", Integer(640)),
        ("height", Integer(480)),
        ("objects", Integer(1)),
        ("seed", Integer(1000)),
        ("frame_id", String("camera_optical_frame".into())),
        ("focal_length", Double(525.0)),
        ("start_delay", Double(0.0)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,rustdds=warn,ros2_client=warn".into()),
        )
        .init();
    let args = RosArgs::parse(std::env::args().skip(1))?;
    let fqn = args.fully_qualified_name("mock_camera");
    let p = args.resolve_parameters(&fqn, defaults())?;
    let num = |k: &str| p[k].as_f64().with_context(|| format!("parameter {k} must be a number"));
    let int = |k: &str| p[k].as_i64().with_context(|| format!("parameter {k} must be an integer"));
    let model_dir = p["model_dir"].as_str().filter(|s| !s.is_empty()).map(std::path::PathBuf::from);
    let model_dir = resolve_model_dir(model_dir.as_deref());
    let model = ModelJson::read(&model_dir.join(MODEL_JSON))?;
    let (rate, frames, objects, seed) = (num("rate")?, int("frames")?, int("objects")?, int("seed")? as u64);
    let (width, height) = (int("width")? as usize, int("height")? as usize);
    let [pw, ph] = model.plane_size();
    let valid = rate.is_finite() && rate > 0.0 && (1..=4).contains(&objects);
    if !valid || width < pw * objects as usize || height < ph {
        bail!("rate > 0, objects in 1..=4, and width x height ≥ objects × the {pw}x{ph} input plane");
    }
    let frame_id = p["frame_id"].as_str().unwrap_or_default().to_string();
    let focal = num("focal_length")?;

    let renderer = Renderer::new(model.skeleton(), SynthConfig::default(), RenderConfig::default(), seed)?;
    let context = ros::context_from_env()?;
    let (ns, name) = fqn.rsplit_once('/').unwrap_or(("", "mock_camera"));
    let mut node = context.new_node(NodeName::new(if ns.is_empty() { "/" } else { ns }, name)?, NodeOptions::new())?;
    let sensor = ros::sensor_qos(5);
    let image_pub = ros::publisher::<Image>(&mut node, args.remap("image"), sensor.clone())?;
    let det_pub = ros::publisher::<Detection2DArray>(&mut node, args.remap("detections"), sensor.clone())?;
    let info_pub = ros::publisher::<CameraInfo>(&mut node, args.remap("camera_info"), sensor)?;
    let gt_kp_pub =
        ros::publisher::<ObjectKeypointsArray>(&mut node, args.remap("ground_truth/keypoints"), ros::output_qos(50))?;
    let gt_sk_pub =
        ros::publisher::<Skeleton3DArray>(&mut node, args.remap("ground_truth/skeletons"), ros::output_qos(50))?;
    smol::spawn(node.spinner()?.spin()).detach();
    std::thread::sleep(Duration::from_secs_f64(num("start_delay")?.max(0.0)));
    tracing::info!(category = %model.category, rate, frames, "mock camera publishing");

    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xCA3E);
    let mut index = 0u64;
    let mut i = 0i64;
    while frames <= 0 || i < frames {
        let header = Header { stamp: ros::now(), frame_id: frame_id.clone() };
        let mut canvas = Canvas::new(width, height);
        paint_background(&mut canvas, &mut rng);
        let mut detections = Vec::new();
        let mut gt_keypoints = Vec::new();
        let mut gt_skeletons = Vec::new();
        let slot = width / objects as usize;
        for o in 0..objects as usize {
            let r = renderer.render(index)?;
            index += 1;
            let ox = o * slot + rng.random_range(0..=slot - pw);
            let oy = rng.random_range(0..=height - ph);
            for row in 0..ph {
                let src = &r.rgb[row * pw * 3..(row + 1) * pw * 3];
                let dst = 3 * ((oy + row) * width + ox);
                canvas.rgb[dst..dst + pw * 3].copy_from_slice(src);
            }
            let id = format!("{i}-{o}");
            let bbox = BoundingBox2D {
                center: Pose2D { position: Point2D { x: (ox + pw / 2) as f64, y: (oy + ph / 2) as f64 }, theta: 0.0 },
                size_x: pw as f64,
                size_y: ph as f64,
            };
            detections.push(Detection2D {
                header: header.clone(),
                results: vec![ObjectHypothesisWithPose {
                    hypothesis: ObjectHypothesis { class_id: model.category.clone(), score: 1.0 },
                    pose: PoseWithCovariance::default(),
                }],
                bbox,
                id: id.clone(),
            });
            let s = &r.sample;
            gt_keypoints.push(ObjectKeypoints {
                header: header.clone(),
                detection_id: id.clone(),
                category: model.category.clone(),
                names: model.keypoint_names.clone(),
                points: s
                    .keypoints_2d
                    .column_iter()
                    .map(|c| Point2D { x: c[0] + ox as f64, y: c[1] + oy as f64 })
                    .collect(),
                scores: vec![1.0; s.keypoints_2d.ncols()],
                visible: r.visible.clone(),
                bbox,
                confidence: 1.0,
            });
            let [x, y, z, w] = quaternion_xyzw(&s.params.rotation());
            gt_skeletons.push(Skeleton3D {
                header: header.clone(),
                detection_id: id,
                category: model.category.clone(),
                names: model.keypoint_names.clone(),
                points: s.keypoints_3d.column_iter().map(|c| Point { x: c[0], y: c[1], z: c[2] }).collect(),
                edges: model.edges.iter().flat_map(|&[a, b]| [a as u32, b as u32]).collect(),
                alpha: s.params.alpha.iter().copied().collect(),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point {
                            x: s.params.translation.x,
                            y: s.params.translation.y,
                            z: s.params.translation.z,
                        },
                        orientation: Quaternion { x, y, z, w },
                    },
                    covariance: [0.0; 36],
                },
                inv_focal: s.params.inv_focal,
                confidence: 1.0,
                metric: false,
            });
        }
        // Ground truth first, so a subscriber has it when the node's answer arrives.
        let _ = gt_kp_pub.publish(ObjectKeypointsArray { header: header.clone(), objects: gt_keypoints });
        let _ = gt_sk_pub.publish(Skeleton3DArray { header: header.clone(), skeletons: gt_skeletons });
        let _ = info_pub.publish(camera_info(header.clone(), width, height, focal));
        let _ = det_pub.publish(Detection2DArray { header: header.clone(), detections });
        let _ = image_pub.publish(encode_rgb8(header, width, height, canvas.rgb));
        i += 1;
        let next = start + period * i as u32;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    // Let reliable samples drain before the participant goes away.
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}

fn camera_info(header: Header, width: usize, height: usize, f: f64) -> CameraInfo {
    let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
    CameraInfo {
        header,
        height: height as u32,
        width: width as u32,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..CameraInfo::default()
    }
}
