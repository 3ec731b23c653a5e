//! `mock_camera`: publishes frames at a fixed rate: `image` (rgb8), `detections`,
//! `camera_info`, and, for rendered scenes, the ground truth; the binary is
//! `MockCamera::start(&args)?.run()`.
//!
//! Rendered scenes (default): objects of the model's category drawn by `inn3d_model::render`
//! with another seed than training, one box per object (the region its input plane covers),
//! ground truth on `ground_truth/keypoints` (2D, image pixels) and `ground_truth/skeletons` (3D
//! keypoints in the object frame, alpha, rotation, 1/f). A folder (`image_dir`;
//! `image_max_side` scales larger photos down): its PNG/JPEG files in name order, with boxes
//! from `detections.json` when the folder has one. With `mesh_library` (`inn3d meshes import`)
//! the scenes show real furniture meshes of its `mesh_split` (default `test`: meshes no training
//! saw) instead of stick figures. `trajectory` (`orbit`, `dolly`, `shake`) keeps the same
//! objects in view along a smooth camera path with its truth, where `random` (the default) draws
//! new ones every frame. `transport: iceoryx2` sends the images over shared memory (the rest
//! stays on DDS). `bag: DIR` also writes everything it sends, ground truth included, to an MCAP
//! bag (`inn3d_bag eval DIR` scores a model on it). `depth: true` (rendered scenes) also
//! publishes `depth`, registered to `image`, from the renderer's depth buffer
//! (`crate::scene_depth`).

mod config;
mod source;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use inn3d_launch::{LaunchError, RosArgs};
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::MsgError;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;
use ros2_client::Publisher;

pub use config::{DepthSettings, MockCameraConfig, Transport, defaults};
use source::{Frame, Recorder, Source};

use crate::bag::{BagError, BagWriter};
use crate::config::ConfigError;
use crate::image_folder::{FolderError, ImageFolder};
use crate::live::{dds_error, publish};
use crate::ros::{self, RosError};
use crate::scene::{SceneError, SceneMaker, camera_info};
use crate::scene_depth::SceneDepth;
use crate::shm::{self, ShmError, frames::FramePublisher};

pub const NODE_NAME: &str = "mock_camera";

/// What keeps the camera from starting or sending.
#[derive(Debug, thiserror::Error)]
pub enum MockCameraError {
    #[error("reading the camera's arguments and parameters")]
    Arguments(#[from] LaunchError),
    #[error("the camera's parameters")]
    Config(#[from] ConfigError),
    #[error("the model directory")]
    Model(#[from] inn3d_model::ModelError),
    #[error("rendering a scene")]
    Scene(#[from] SceneError),
    #[error("the image folder")]
    Folder(#[from] FolderError),
    #[error(transparent)]
    Ros(#[from] RosError),
    #[error("the bag")]
    Bag(#[from] BagError),
    #[error("encoding a message for the bag")]
    Message(#[from] MsgError),
    #[error("images over iceoryx2")]
    Shm(#[from] ShmError),
    #[error("the Ctrl-C handler")]
    Signal(#[from] ctrlc::Error),
}

/// The camera's publishers, one per topic (the image's is unused with iceoryx2).
struct Publishers {
    image: Publisher<Image>,
    shm: Option<FramePublisher>,
    detections: Publisher<Detection2DArray>,
    camera_info: Publisher<CameraInfo>,
    depth: Option<Publisher<Image>>,
    keypoints: Publisher<ObjectKeypointsArray>,
    skeletons: Publisher<Skeleton3DArray>,
}

/// The topics' absolute names, for the bag: image, detections, camera_info, the two ground
/// truths and depth.
struct Topics([String; 6]);

pub struct MockCamera {
    config: MockCameraConfig,
    source: Source,
    publishers: Publishers,
    topics: Topics,
    recorder: Recorder,
    /// Set by Ctrl-C or SIGTERM while a bag is written, so the bag is closed cleanly.
    stop: Arc<AtomicBool>,
    /// Samples DDS or iceoryx2 refused to send (logged with the first and every 100th).
    failed_sends: u64,
    /// The DDS node the publishers belong to: it must live as long as they send.
    _node: ros2_client::Node,
}

impl MockCamera {
    /// Reads the parameters, loads the model's description and joins the graph with every
    /// publisher; returns after `start_delay`.
    pub fn start(args: &RosArgs) -> Result<MockCamera, MockCameraError> {
        let fqn = args.fully_qualified_name(NODE_NAME);
        let config = MockCameraConfig::from_params(&args.resolve_parameters(&fqn, defaults())?)?;
        let model_dir = crate::resolve_model_dir(config.model_dir.as_deref());
        let model = ModelJson::read(&model_dir.join(MODEL_JSON))?;
        let (_context, mut node) = ros::plain_node(&fqn)?;
        let topic = |name: &str| ros::absolute_name(node.namespace(), args.remap(name));
        let topics = Topics(
            ["image", "detections", "camera_info", "ground_truth/keypoints", "ground_truth/skeletons", "depth"]
                .map(topic),
        );
        let depth = config.depth(&model);
        let publishers = Publishers::new(&mut node, args, &config, depth.is_some())?;
        let recorder = Recorder(config.bag.as_deref().map(BagWriter::create).transpose()?);
        let stop = Arc::new(AtomicBool::new(false));
        if recorder.0.is_some() {
            let flag = stop.clone();
            ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))?;
        }
        smol::spawn(node.spinner().map_err(|e| dds_error("the node's spinner", e))?.spin()).detach();
        std::thread::sleep(Duration::from_secs_f64(config.start_delay));
        let source = source(&config, model, depth)?;
        tracing::info!(
            source = source.describe(),
            rate = config.rate,
            frames = config.frames,
            "mock camera publishing"
        );
        Ok(MockCamera { config, source, publishers, topics, recorder, stop, failed_sends: 0, _node: node })
    }

    /// Sends frames at the rate until `frames` are sent, a folder ends, or Ctrl-C with a bag;
    /// then closes the bag.
    pub fn run(mut self) -> Result<(), MockCameraError> {
        let period = Duration::from_secs_f64(1.0 / self.config.rate);
        let (start, frames) = (Instant::now(), self.config.frames);
        let mut i = 0u64;
        while (frames == 0 || i < frames) && !self.stop.load(Ordering::SeqCst) {
            let header = Header { stamp: ros::now(), frame_id: self.config.frame_id.clone() };
            let Some(frame) = self.source.next(&header, i as usize, frames == 0)? else { break };
            self.send(header, frame)?;
            i += 1;
            if let Some(wait) = (start + period * i as u32).checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        if let Some(bag) = self.recorder.0.take() {
            let messages = bag.messages();
            let path = bag.finish()?;
            tracing::info!(bag = %path.display(), messages, "bag written");
        }
        tracing::info!(frames = i, failed_sends = self.failed_sends, "mock camera done");
        // Let reliable samples drain before the participant goes away.
        std::thread::sleep(Duration::from_millis(300));
        Ok(())
    }

    /// One frame on every topic (ground truth first, so a subscriber has it when the node's
    /// answer arrives), each recorded in the bag where there is one.
    fn send(&mut self, header: Header, frame: Frame) -> Result<(), MockCameraError> {
        let stamp = header.stamp.as_nanos();
        let [image, detections, info, keypoints, skeletons, depth] = &self.topics.0;
        let p = &mut self.publishers;
        let mut failed = Vec::new();
        if let Some((k, s)) = frame.ground_truth {
            self.recorder.record(keypoints, stamp, &k)?;
            self.recorder.record(skeletons, stamp, &s)?;
            publish("ground_truth/keypoints", &p.keypoints, k, &mut failed);
            publish("ground_truth/skeletons", &p.skeletons, s, &mut failed);
        }
        let (w, h) = (frame.image.width as usize, frame.image.height as usize);
        let camera = camera_info(header, w, h, self.config.focal_length);
        self.recorder.record(info, stamp, &camera)?;
        publish("camera_info", &p.camera_info, camera, &mut failed);
        if let (Some(d), Some(publisher)) = (frame.depth, &p.depth) {
            self.recorder.record(depth, stamp, &d)?;
            publish("depth", publisher, d, &mut failed);
        }
        if let Some(d) = frame.detections {
            self.recorder.record(detections, stamp, &d)?;
            publish("detections", &p.detections, d, &mut failed);
        }
        self.recorder.record(image, stamp, &frame.image)?;
        match &mut p.shm {
            Some(publisher) => {
                if let Err(e) = publisher.publish(&frame.image) {
                    failed.push(format!("image over iceoryx2: {e}"));
                }
            }
            None => publish("image", &p.image, frame.image, &mut failed),
        }
        for reason in failed {
            self.failed_sends += 1;
            if self.failed_sends % 100 == 1 {
                tracing::warn!(reason, failed_sends = self.failed_sends, "a sample was not sent");
            }
        }
        Ok(())
    }
}

impl Publishers {
    fn new(
        node: &mut ros2_client::Node,
        args: &RosArgs,
        config: &MockCameraConfig,
        depth: bool,
    ) -> Result<Publishers, MockCameraError> {
        let sensor = ros::sensor_qos(5);
        let shm = match config.transport {
            Transport::Dds => None,
            Transport::Iceoryx2 => {
                let service = match config.iceoryx2_service.as_str() {
                    "" => shm::service_for_topic(args.remap("image")),
                    name => name.to_string(),
                };
                let mut publisher = FramePublisher::new(NODE_NAME, &service)?;
                // Room for this size now: a /dev/shm that is too small is an error at start-up.
                publisher.reserve(config.width * config.height * 3)?;
                tracing::info!(service, "images over iceoryx2");
                Some(publisher)
            }
        };
        let truth = ros::output_qos(50);
        Ok(Publishers {
            image: ros::publisher(node, args.remap("image"), sensor.clone())?,
            shm,
            detections: ros::publisher(node, args.remap("detections"), sensor.clone())?,
            camera_info: ros::publisher(node, args.remap("camera_info"), sensor.clone())?,
            depth: depth.then(|| ros::publisher(node, args.remap("depth"), sensor)).transpose()?,
            keypoints: ros::publisher(node, args.remap("ground_truth/keypoints"), truth.clone())?,
            skeletons: ros::publisher(node, args.remap("ground_truth/skeletons"), truth)?,
        })
    }
}

/// Rendered scenes (with depth where asked, along a trajectory where one is set), or the folder.
fn source(
    config: &MockCameraConfig,
    model: ModelJson,
    depth: Option<DepthSettings>,
) -> Result<Source, MockCameraError> {
    if let Some(dir) = &config.image_dir {
        let folder = ImageFolder::open(dir, &model.category)?.with_max_side(config.image_max_side);
        return Ok(Source::Folder(folder));
    }
    let (w, h) = (config.width, config.height);
    let mut maker = SceneMaker::with_render(model, w, h, config.objects, config.seed, config.render.clone())?;
    if let Some(d) = depth {
        maker = maker.with_depth(SceneDepth::new(config.focal_length, d.object_size, d.encoding));
    }
    if let Some(path) = config.trajectory {
        maker = maker.with_trajectory(path, config.rate);
    }
    Ok(Source::Scenes(Box::new(maker)))
}
