//! The live detector: [`DetectorNode`] on ROS 2. `image` in (DDS, or iceoryx2 shared memory),
//! `detections` and
//! `/diagnostics` out, parameters over the parameter services. `inn3d_detector`'s `main` is
//! `LiveDetector::start(args)?.spin()`.

use inn3d_launch::RosArgs;
use inn3d_model::detect::Detector;
use inn3d_model::infer::Threads;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::vision_msgs::Detection2DArray;
use ros2_client::dds::{Publisher, Subscription};

use super::inputs::{CountsBadMessages, image_source, receive_frames, take_all, watch_image_source};
use super::lifecycle::{Managed, Steps};
use super::{Shell, StartError, join, params};
use crate::detector::DetectorNode;
use crate::detector::config::{self, DetectorConfig, resolve_detector_dir};
use crate::frame_input::InputFrame;
use crate::lifecycle::Step;
use crate::qos::{Endpoint, QosOverrides};
use crate::reason::{Input, Reason};
use crate::ros;
use crate::shm::frames::FrameSubscriber;

pub const DETECTOR_NODE_NAME: &str = "inn3d_detector";

impl CountsBadMessages for DetectorNode {
    fn bad_message(&mut self, reason: Reason, detail: &dyn std::fmt::Display) {
        self.on_bad_message(reason, detail);
    }
}

pub struct LiveDetector {
    managed: Managed,
    node: ManagedDetector,
}

/// Everything of the live detector but its lifecycle: what the lifecycle's steps change.
struct ManagedDetector {
    shell: Shell,
    /// From configure to cleanup: the detector and the node's behaviour.
    core: Option<DetectorNode>,
    /// While active: frames in, detections and diagnostics out.
    io: Option<DetectorIo>,
}

struct DetectorIo {
    /// Frames over DDS, or over iceoryx2 (`image_transport`).
    images: Option<Subscription<Image>>,
    shm_frames: Option<FrameSubscriber>,
    detections: Publisher<Detection2DArray>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl LiveDetector {
    /// Joins the ROS graph with the parameter and lifecycle services; with `autostart`,
    /// configures (loads the detector) and activates (subscribes and publishes).
    pub fn start(args: &RosArgs) -> Result<LiveDetector, StartError> {
        let fqn = args.fully_qualified_name(DETECTOR_NODE_NAME);
        let params = args.resolve_parameters(&fqn, DetectorConfig::defaults())?;
        let config = DetectorConfig::from_params(&params)?;
        let (shell, managed) = join(args, fqn, params, config.service_mapping, config::check_update)?;
        let node = ManagedDetector { shell, core: None, io: None };
        let mut live = LiveDetector { managed, node };
        if config.autostart {
            live.managed.autostart(&mut live.node)?;
        }
        Ok(live)
    }

    /// Serves until the node is shut down (`Managed::spin`).
    pub fn spin(mut self) {
        self.managed.spin(&mut self.node);
    }
}

impl Steps for ManagedDetector {
    /// While active: frames in, the newest through the detector, diagnostics when due.
    fn serve(&mut self) -> bool {
        let (Some(core), Some(io)) = (&mut self.core, &self.io) else { return false };
        let mut busy = false;
        if let Some(images) = &io.images {
            busy |= take_all(images, core, Input::Image, |core, image| {
                let sequence = core.images_received();
                core.on_image(InputFrame::Dds(image, sequence))
            });
        }
        if let Some(frames) = &io.shm_frames {
            busy |= receive_frames(frames, core, DetectorNode::on_image);
        }
        if let Some(frame) = core.take_frame()
            && let Some(msg) = core.on_frame(frame)
            && let Err(e) = io.detections.publish(msg)
        {
            tracing::debug!(error = ?e, "publish failed");
        }
        if let Some(msg) = core.diagnostics_due(ros::now) {
            let _ = io.diagnostics.publish(msg);
        }
        busy
    }

    fn parameters(&mut self) -> bool {
        let core = self.core.as_mut().map(|core| |name, value| core.set_parameter(name, value));
        params::take_changes(&self.shell.parameter_changes, &mut self.shell.params, core, config::check_update)
    }

    fn idle(&mut self) {
        let timeout = match (&self.core, &self.io) {
            (Some(core), Some(_)) => core.until_diagnostics(),
            _ => super::IDLE_WAIT,
        };
        self.shell.wakeup.idle(timeout);
    }

    fn step(&mut self, step: Step) -> Result<(), StartError> {
        match step {
            Step::Configure => {
                let config = DetectorConfig::from_params(&self.shell.params)?;
                let dir = resolve_detector_dir(config.detector_dir.as_deref());
                let model = |source| StartError::Model { dir: dir.clone(), source };
                let backend = config.backend.parse().map_err(model)?;
                let threads = Threads { intra_op: config.inference_threads, spinning: config.inference_spinning };
                let detector = Detector::open(&dir, backend, threads).map_err(model)?;
                tracing::info!(detector = %dir.display(), network = detector.spec().network, backend = detector.backend(), "detector loaded");
                self.core = Some(DetectorNode::new(&self.shell.fqn, self.shell.params.clone(), config, detector));
            }
            Step::Activate => {
                let Some(config) = self.core.as_ref().map(|core| core.config().clone()) else { return Ok(()) };
                self.io = Some(self.subscribe(&config)?);
            }
            Step::Deactivate => self.io = None,
            Step::Cleanup | Step::Shutdown => {
                self.io = None;
                if let Some(core) = self.core.take() {
                    self.shell.params = core.params().clone();
                }
            }
        }
        Ok(())
    }
}

impl ManagedDetector {
    /// The frames in and the detections and diagnostics out, with the QoS the parameters give.
    fn subscribe(&mut self, config: &DetectorConfig) -> Result<DetectorIo, StartError> {
        let (args, ros_node) = (&self.shell.args, &mut self.shell.ros_node);
        let overrides = QosOverrides::from_params(&self.shell.params)?;
        let namespace = ros_node.namespace().to_string();
        let qos = |name: &str, endpoint: Endpoint, base| {
            overrides.apply(&ros::absolute_name(&namespace, name), endpoint, base)
        };
        let image = args.remap("image");
        let (mut images, shm_frames) = image_source(
            &self.shell.participant,
            ros_node,
            args,
            config.image_transport,
            &config.iceoryx2_image_service,
            qos(image, Endpoint::Subscription, ros::input_qos(false, config.input_depth)),
            DETECTOR_NODE_NAME,
        )?;
        watch_image_source(&mut self.shell.wakeup, &mut images, &shm_frames).map_err(StartError::Wakeup)?;
        // Reliable, as other detectors publish: it matches best-effort readers (inn3d_node's default) too.
        let (detections, diagnostics) = (args.remap("detections"), args.remap("/diagnostics"));
        let detections =
            ros::publisher(ros_node, detections, qos(detections, Endpoint::Publisher, ros::output_qos(10)))?;
        let diagnostics =
            ros::publisher(ros_node, diagnostics, qos(diagnostics, Endpoint::Publisher, ros::output_qos(10)))?;
        Ok(DetectorIo { images, shm_frames, detections, diagnostics })
    }
}
