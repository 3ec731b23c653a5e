//! `mock_camera`: publishes frames at a fixed rate: `image` (rgb8), `detections`,
//! `camera_info`, and, for rendered scenes, the ground truth.
//!
//! Rendered scenes (default): objects of the model's category drawn by `inn3d_model::render`
//! with another seed than training, one box per object (the region its input plane covers),
//! ground truth on `ground_truth/keypoints` (2D, image pixels) and `ground_truth/skeletons` (3D
//! keypoints in the object frame, alpha, rotation, 1/f). A folder (`image_dir`; `image_max_side` scales larger photos down): its PNG/JPEG
//! files in name order, with boxes from `detections.json` when the folder has one. With
//! `mesh_library` (`inn3d meshes import`) the scenes show real furniture meshes of its
//! `mesh_split` (default `test`: meshes no training saw) instead of stick figures.
//!
//! `mock_camera --ros-args -p model_dir:=models/chair -p rate:=5.0 -p frames:=0`
//! `-p trajectory:=orbit` (or `dolly`, `shake`) keeps the same objects in view along a smooth
//! camera path with its truth, where `random` (the default) draws new ones every frame.
//! `mock_camera --ros-args -p image_dir:=photos -p frames:=0` (frames 0: forever; a folder loops)
//! `mock_camera --ros-args -p transport:=iceoryx2` sends the images over iceoryx2 shared memory
//! (service `iceoryx2_service`, default `inn3d/<image topic>`); the rest stays on DDS.
//! `-p bag:=DIR` also writes everything it sends, ground truth included, to an MCAP bag
//! (`inn3d_bag eval DIR` scores a model on it).
//! `-p depth:=true` (rendered scenes) also publishes `depth`, registered to `image`, from the
//! renderer's depth buffer (`depth_encoding`: `16UC1` millimetres or `32FC1` metres), each
//! object at a true size within ±30 % of `object_size` (0: the category's typical size) and a
//! wall behind (`inn3d_node::scene_depth`).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use inn3d_launch::{ParamValue, RosArgs};
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::depth::DepthEncoding;
use inn3d_model::meshes::MeshSplit;
use inn3d_model::metric_pose::typical_diagonal;
use inn3d_model::render::{MeshSource, RenderConfig};
use inn3d_msgs::RosMessage;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use inn3d_node::bag::BagWriter;
use inn3d_node::image_folder::ImageFolder;
use inn3d_node::scene::{SceneMaker, camera_info};
use inn3d_node::scene_depth::SceneDepth;
use inn3d_node::shm::{self, frames::FramePublisher};
use inn3d_node::{resolve_model_dir, ros};
use ros2_client::NodeOptions;

/// What one published frame carries.
struct Frame {
    image: Image,
    detections: Option<Detection2DArray>,
    depth: Option<Image>,
    ground_truth: Option<(ObjectKeypointsArray, Skeleton3DArray)>,
}

enum Source {
    Scenes(Box<SceneMaker>),
    Folder(ImageFolder),
}

impl Source {
    fn describe(&self) -> String {
        match self {
            Source::Scenes(s) => format!("rendered {} scenes", s.model().category),
            Source::Folder(f) => format!("{} images of {}", f.len(), f.dir().display()),
        }
    }

    /// Frame `i`; a folder ends after its last file unless `repeat`.
    fn next(&mut self, header: &Header, i: usize, repeat: bool) -> Result<Option<Frame>> {
        Ok(match self {
            Source::Scenes(maker) => {
                let s = maker.next(header)?;
                Some(Frame {
                    image: s.image,
                    detections: Some(s.detections),
                    depth: s.depth,
                    ground_truth: Some((s.keypoints, s.skeletons)),
                })
            }
            Source::Folder(folder) if repeat || i < folder.len() => {
                let (image, detections) = folder.frame(i % folder.len(), header)?;
                Some(Frame { image, detections, depth: None, ground_truth: None })
            }
            Source::Folder(_) => None,
        })
    }
}

/// The bag `-p bag:=DIR` writes, if any: each message under its absolute topic name, at its stamp.
struct Recorder(Option<BagWriter>);

impl Recorder {
    fn record<M: RosMessage>(&mut self, topic: &str, stamp_ns: i64, msg: &M) -> Result<()> {
        if let Some(bag) = &mut self.0 {
            bag.write(topic, M::TYPE_NAME, stamp_ns.max(0) as u64, &msg.to_cdr()?)?;
        }
        Ok(())
    }
}

/// How scenes are drawn: stick figures, or with `mesh_library` the meshes of its `mesh_split`
/// (`inn3d meshes import`; the held-out test meshes by default).
fn scene_render(p: &BTreeMap<String, ParamValue>) -> Result<RenderConfig> {
    let Some(library) = p["mesh_library"].as_str().filter(|s| !s.is_empty()) else {
        return Ok(RenderConfig::default());
    };
    let split = p["mesh_split"].as_str().unwrap_or_default();
    let split = split.parse::<MeshSplit>().map_err(|e| anyhow::anyhow!("parameter mesh_split: {e}"))?;
    let meshes = MeshSource { library: library.into(), split, probability: 1.0 };
    Ok(RenderConfig { meshes: Some(meshes), ..RenderConfig::default() })
}

/// The depth images `-p depth:=true` asks for (none for a folder of photos, which has no depth).
fn scene_depth(p: &BTreeMap<String, ParamValue>, model: &ModelJson, focal: f64) -> Result<Option<SceneDepth>> {
    if !p["depth"].as_bool().context("parameter depth must be true or false")? {
        return Ok(None);
    }
    if p["image_dir"].as_str().is_some_and(|s| !s.is_empty()) {
        bail!("parameter depth: photos from image_dir have no depth");
    }
    let encoding = p["depth_encoding"].as_str().unwrap_or_default();
    let encoding = DepthEncoding::from_ros(encoding)
        .with_context(|| format!("parameter depth_encoding must be 16UC1 or 32FC1 (got {encoding:?})"))?;
    let size = p["object_size"].as_f64().context("parameter object_size must be a number")?;
    let size = match size {
        s if s > 0.0 && s.is_finite() => s,
        _ => typical_diagonal(&model.category).unwrap_or(1.0),
    };
    Ok(Some(SceneDepth::new(focal, size, encoding)))
}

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
        ("image_dir", String("".into())),
        ("image_max_side", Integer(0)),
        ("mesh_library", String("".into())),
        ("mesh_split", String("test".into())),
        ("trajectory", String("random".into())),
        ("transport", String("dds".into())),
        ("iceoryx2_service", String("".into())),
        ("bag", String("".into())),
        ("depth", Bool(false)),
        ("depth_encoding", String("16UC1".into())),
        ("object_size", Double(0.0)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn main() -> Result<()> {
    inn3d_node::logging::init("info,rustdds=warn,ros2_client=warn");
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
    if !(rate.is_finite() && rate > 0.0) {
        bail!("parameter rate must be > 0 (got {rate})");
    }
    let image_dir = p["image_dir"].as_str().filter(|s| !s.is_empty()).map(std::path::PathBuf::from);
    let frame_id = p["frame_id"].as_str().unwrap_or_default().to_string();
    let focal = num("focal_length")?;

    let context = ros::context_from_env()?;
    let mut node = context.new_node(ros::node_name(&fqn)?, NodeOptions::new())?;
    let topic = |name: &str| ros::absolute_name(node.namespace(), args.remap(name));
    let topics =
        ["image", "detections", "camera_info", "ground_truth/keypoints", "ground_truth/skeletons", "depth"].map(topic);
    let mut recorder = Recorder(match p["bag"].as_str().unwrap_or_default() {
        "" => None,
        dir => Some(BagWriter::create(std::path::Path::new(dir))?),
    });
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if recorder.0.is_some() {
        // Ctrl-C or SIGTERM ends the stream and closes the bag cleanly.
        let flag = stop.clone();
        ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst))?;
    }
    let sensor = ros::sensor_qos(5);
    let image_pub = ros::publisher::<Image>(&mut node, args.remap("image"), sensor.clone())?;
    let mut shm_pub = match p["transport"].as_str() {
        Some("dds") => None,
        Some("iceoryx2") => {
            let service = match p["iceoryx2_service"].as_str().unwrap_or_default() {
                "" => shm::service_for_topic(args.remap("image")),
                name => name.to_string(),
            };
            let mut publisher = FramePublisher::new("mock_camera", &service)?;
            // Room for this size now: a /dev/shm that is too small is an error at start-up.
            publisher.reserve(width * height * 3)?;
            tracing::info!(service, "images over iceoryx2");
            Some(publisher)
        }
        other => bail!("parameter transport must be dds or iceoryx2 (got {other:?})"),
    };
    let det_pub = ros::publisher::<Detection2DArray>(&mut node, args.remap("detections"), sensor.clone())?;
    let info_pub = ros::publisher::<CameraInfo>(&mut node, args.remap("camera_info"), sensor.clone())?;
    let depth = scene_depth(&p, &model, focal)?;
    let depth_pub = match depth {
        Some(_) => Some(ros::publisher::<Image>(&mut node, args.remap("depth"), sensor)?),
        None => None,
    };
    let gt_kp_pub =
        ros::publisher::<ObjectKeypointsArray>(&mut node, args.remap("ground_truth/keypoints"), ros::output_qos(50))?;
    let gt_sk_pub =
        ros::publisher::<Skeleton3DArray>(&mut node, args.remap("ground_truth/skeletons"), ros::output_qos(50))?;
    smol::spawn(node.spinner()?.spin()).detach();
    std::thread::sleep(Duration::from_secs_f64(num("start_delay")?.max(0.0)));

    let mut source = match image_dir {
        Some(dir) => {
            let max_side = usize::try_from(int("image_max_side")?).context("parameter image_max_side must be ≥ 0")?;
            Source::Folder(ImageFolder::open(&dir, &model.category)?.with_max_side(max_side))
        }
        None => {
            let render = scene_render(&p)?;
            let mut maker = SceneMaker::with_render(model, width, height, objects as usize, seed, render)?;
            if let Some(depth) = depth {
                maker = maker.with_depth(depth);
            }
            Source::Scenes(Box::new(match p["trajectory"].as_str().unwrap_or_default() {
                "random" => maker,
                path => maker.with_trajectory(path.parse().context("parameter trajectory (or random)")?, rate),
            }))
        }
    };
    tracing::info!(source = source.describe(), rate, frames, "mock camera publishing");
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut i = 0i64;
    while (frames <= 0 || i < frames) && !stop.load(std::sync::atomic::Ordering::SeqCst) {
        let header = Header { stamp: ros::now(), frame_id: frame_id.clone() };
        let Some(frame) = source.next(&header, i as usize, frames <= 0)? else { break };
        // Ground truth first, so a subscriber has it when the node's answer arrives.
        let stamp = header.stamp.as_nanos();
        if let Some((keypoints, skeletons)) = frame.ground_truth {
            recorder.record(&topics[3], stamp, &keypoints)?;
            recorder.record(&topics[4], stamp, &skeletons)?;
            let _ = gt_kp_pub.publish(keypoints);
            let _ = gt_sk_pub.publish(skeletons);
        }
        let (w, h) = (frame.image.width as usize, frame.image.height as usize);
        let info = camera_info(header.clone(), w, h, focal);
        recorder.record(&topics[2], stamp, &info)?;
        let _ = info_pub.publish(info);
        if let (Some(depth), Some(publisher)) = (frame.depth, &depth_pub) {
            recorder.record(&topics[5], stamp, &depth)?;
            let _ = publisher.publish(depth);
        }
        if let Some(detections) = frame.detections {
            recorder.record(&topics[1], stamp, &detections)?;
            let _ = det_pub.publish(detections);
        }
        recorder.record(&topics[0], stamp, &frame.image)?;
        match &mut shm_pub {
            Some(publisher) => {
                if let Err(e) = publisher.publish(&frame.image) {
                    tracing::warn!(error = %e, "frame not sent over iceoryx2");
                }
            }
            None => {
                let _ = image_pub.publish(frame.image);
            }
        }
        i += 1;
        let next = start + period * i as u32;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    if let Some(bag) = recorder.0.take() {
        let messages = bag.messages();
        let path = bag.finish()?;
        tracing::info!(bag = %path.display(), messages, "bag written");
    }
    // Let reliable samples drain before the participant goes away.
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}
