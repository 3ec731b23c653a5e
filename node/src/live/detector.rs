//! The live detector: [`DetectorNode`] on ROS 2. `image` in (DDS, or iceoryx2 shared memory),
//! `detections` and
//! `/diagnostics` out, parameters over the parameter services. `inn3d_detector`'s `main` is
//! `LiveDetector::start(args)?.spin()`.

use std::sync::mpsc::Receiver;

use inn3d_launch::{ParamValue, RosArgs};
use inn3d_model::detect::Detector;
use inn3d_model::infer::Threads;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::vision_msgs::Detection2DArray;
use ros2_client::dds::{Node, Publisher, Subscription};

use super::inputs::{CountsBadMessages, image_source, receive_frames, take_all, watch_image_source};
use super::{StartError, Wakeup, dds_error, params};
use crate::detector::DetectorNode;
use crate::detector::config::{self, DetectorConfig, resolve_detector_dir};
use crate::frame_input::InputFrame;
use crate::qos::{Endpoint, QosOverrides};
use crate::ros;
use crate::shm::frames::FrameSubscriber;

pub const DETECTOR_NODE_NAME: &str = "inn3d_detector";

impl CountsBadMessages for DetectorNode {
    fn bad_message(&mut self, kind: &str, detail: &dyn std::fmt::Display) {
        self.on_bad_message(kind, detail);
    }
}

pub struct LiveDetector {
    core: DetectorNode,
    _ros_node: Node,
    /// Frames over DDS, or over iceoryx2 (`image_transport`).
    images: Option<Subscription<Image>>,
    shm_frames: Option<FrameSubscriber>,
    detections: Publisher<Detection2DArray>,
    diagnostics: Publisher<DiagnosticArray>,
    parameter_changes: Receiver<(String, ParamValue)>,
    wakeup: Wakeup,
}

impl LiveDetector {
    pub fn start(args: &RosArgs) -> Result<LiveDetector, StartError> {
        let fqn = args.fully_qualified_name(DETECTOR_NODE_NAME);
        let params = args.resolve_parameters(&fqn, DetectorConfig::defaults())?;
        let config = DetectorConfig::from_params(&params)?;
        let dir = resolve_detector_dir(config.detector_dir.as_deref());
        let backend = config.backend.parse().map_err(|source| StartError::Model { dir: dir.clone(), source })?;
        let threads = Threads { intra_op: config.inference_threads, spinning: config.inference_spinning };
        let detector =
            Detector::open(&dir, backend, threads).map_err(|source| StartError::Model { dir: dir.clone(), source })?;
        tracing::info!(detector = %dir.display(), network = detector.spec().network, backend = detector.backend(), "detector loaded");

        let context = ros::context_from_env()?;
        let mut wakeup = Wakeup::new().map_err(StartError::Wakeup)?;
        let (options, parameter_changes) = params::declare(&params, config::check_update, wakeup.waker());
        let mut ros_node = context.new_node(ros::node_name(&fqn)?, options).map_err(|e| dds_error("node", e))?;
        let overrides = QosOverrides::from_params(&params)?;
        let namespace = ros_node.namespace().to_string();
        let qos = |name: &str, endpoint: Endpoint, base| {
            overrides.apply(&ros::absolute_name(&namespace, name), endpoint, base)
        };
        let image = args.remap("image");
        let (mut images, shm_frames) = image_source(
            &mut ros_node,
            args,
            config.image_transport,
            &config.iceoryx2_image_service,
            qos(image, Endpoint::Subscription, ros::input_qos(false, config.input_depth)),
            DETECTOR_NODE_NAME,
        )?;
        watch_image_source(&mut wakeup, &mut images, &shm_frames).map_err(StartError::Wakeup)?;
        // Reliable, as other detectors publish: it matches best-effort readers (inn3d_node's default) too.
        let (detections, diagnostics) = (args.remap("detections"), args.remap("/diagnostics"));
        let detections =
            ros::publisher(&mut ros_node, detections, qos(detections, Endpoint::Publisher, ros::output_qos(10)))?;
        let diagnostics =
            ros::publisher(&mut ros_node, diagnostics, qos(diagnostics, Endpoint::Publisher, ros::output_qos(10)))?;
        let spinner = ros_node.spinner().map_err(|e| dds_error("the node's spinner", e))?;
        smol::spawn(spinner.spin()).detach();
        tracing::info!(node = %fqn, domain = context.domain_id(), "node started");
        let core = DetectorNode::new(&fqn, params, config, detector);
        Ok(LiveDetector {
            core,
            _ros_node: ros_node,
            images,
            shm_frames,
            detections,
            diagnostics,
            parameter_changes,
            wakeup,
        })
    }

    /// Serves until the process ends; between passes with nothing to do it waits for an image
    /// or a parameter change, or until diagnostics are due.
    pub fn spin(mut self) -> ! {
        loop {
            let busy = self.pass();
            if !busy {
                self.wakeup.idle(self.core.until_diagnostics());
            }
        }
    }

    fn pass(&mut self) -> bool {
        for (name, value) in self.parameter_changes.try_iter() {
            self.core.set_parameter(name, value);
        }
        let mut busy = false;
        if let Some(images) = &self.images {
            busy |= take_all(images, &mut self.core, "image_decode", |core, image| {
                let sequence = core.images_received();
                core.on_image(InputFrame::Dds(image, sequence))
            });
        }
        if let Some(frames) = &self.shm_frames {
            busy |= receive_frames(frames, &mut self.core, DetectorNode::on_image);
        }
        if let Some(frame) = self.core.take_frame()
            && let Some(msg) = self.core.on_frame(frame)
            && let Err(e) = self.detections.publish(msg)
        {
            tracing::debug!(error = ?e, "publish failed");
        }
        if let Some(msg) = self.core.diagnostics_due(ros::now) {
            let _ = self.diagnostics.publish(msg);
        }
        busy
    }
}
