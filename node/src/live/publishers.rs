//! The node's publishers: one DDS topic per output (remapped as `--ros-args -r` says), `/tf`
//! when `publish_tf` is set, and processed frames over iceoryx2 when a service is named.

use inn3d_launch::RosArgs;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::vision_msgs::Detection3DArray;
use inn3d_msgs::visualization_msgs::MarkerArray;
use ros2_client::QosProfile;
use ros2_client::dds::{Node, Publisher};

use super::StartError;
use crate::config::NodeConfig;
use crate::node::{Frame, FrameOutput, FrameSink, SendError};
use crate::qos::Endpoint;
use crate::reason::Reason;
use crate::ros;
use crate::shm::results::ResultsPublisher;

pub struct Publishers {
    keypoints: Publisher<ObjectKeypointsArray>,
    skeletons: Publisher<Skeleton3DArray>,
    detections_3d: Publisher<Detection3DArray>,
    markers: Publisher<MarkerArray>,
    debug_image: Publisher<Image>,
    diagnostics: Publisher<DiagnosticArray>,
    tf: Option<Publisher<TFMessage>>,
    /// Processed frames with their results, over iceoryx2.
    shm_results: Option<ResultsPublisher>,
}

impl Publishers {
    pub fn new(
        node: &mut Node,
        args: &RosArgs,
        config: &NodeConfig,
        node_name: &str,
    ) -> Result<Publishers, StartError> {
        let qos = ros::output_qos(10);
        let shm_results = match config.iceoryx2_results_service.as_str() {
            "" => None,
            service => {
                let publisher = ResultsPublisher::new(node_name, service)
                    .map_err(|source| StartError::Shm { what: "publishing results", source })?;
                tracing::info!(service, "processed frames to iceoryx2");
                Some(publisher)
            }
        };
        let namespace = node.namespace().to_string();
        // Each output with its QoS: ours, or the params file's `qos_overrides` for its topic.
        let topic = |name: &'static str, base: &QosProfile| {
            let topic = args.remap(name);
            (topic, config.qos.apply(&ros::absolute_name(&namespace, topic), Endpoint::Publisher, base.clone()))
        };
        let tf = match config.publish_tf {
            true => {
                let (name, qos) = topic("/tf", &qos);
                Some(ros::publisher(node, name, qos)?)
            }
            false => None,
        };
        let (keypoints, keypoints_qos) = topic("keypoints", &qos);
        let (skeletons, skeletons_qos) = topic("skeletons", &qos);
        let (detections_3d, detections_3d_qos) = topic("detections_3d", &qos);
        let (markers, markers_qos) = topic("markers", &qos);
        let (debug_image, debug_image_qos) = topic("debug_image", &ros::output_qos(2));
        let (diagnostics, diagnostics_qos) = topic("/diagnostics", &qos);
        Ok(Publishers {
            keypoints: ros::publisher(node, keypoints, keypoints_qos)?,
            skeletons: ros::publisher(node, skeletons, skeletons_qos)?,
            detections_3d: ros::publisher(node, detections_3d, detections_3d_qos)?,
            markers: ros::publisher(node, markers, markers_qos)?,
            debug_image: ros::publisher(node, debug_image, debug_image_qos)?,
            diagnostics: ros::publisher(node, diagnostics, diagnostics_qos)?,
            tf,
            shm_results,
        })
    }

    pub fn diagnostics(&self, msg: DiagnosticArray) {
        if let Err(e) = self.diagnostics.publish(msg) {
            tracing::debug!(error = ?e, "publishing diagnostics failed");
        }
    }

    /// A sink for one frame; `node` answers whether the debug overlay has subscribers.
    pub fn sink<'a>(&'a mut self, node: &'a Node) -> DdsSink<'a> {
        DdsSink { publishers: self, node }
    }
}

pub struct DdsSink<'a> {
    publishers: &'a mut Publishers,
    node: &'a Node,
}

impl FrameSink for DdsSink<'_> {
    fn wants_debug_image(&self) -> bool {
        self.publishers.debug_image.get_subscription_count(self.node) > 0
    }

    fn send(&mut self, frame: &Frame, output: FrameOutput) -> Result<(), SendError> {
        let p = &mut *self.publishers;
        let mut failed = Vec::new();
        publish("keypoints", &p.keypoints, output.keypoints, &mut failed);
        publish("skeletons", &p.skeletons, output.skeletons, &mut failed);
        publish("detections_3d", &p.detections_3d, output.detections_3d, &mut failed);
        publish("markers", &p.markers, output.markers, &mut failed);
        if let (Some(tf), Some(msg)) = (&p.tf, output.tf) {
            publish("tf", tf, msg, &mut failed);
        }
        if let Some(image) = output.debug_image {
            publish("debug_image", &p.debug_image, image, &mut failed);
        }
        if let Some(results) = &mut p.shm_results {
            let sent = frame.image.shm_parts().and_then(|(frame_header, rows)| {
                results.publish(frame_header, rows, &output.category, &output.records, output.inference_ms)
            });
            sent.map_err(|e| SendError { reason: Reason::ShmPublish, source: Box::new(e) })?;
        }
        match failed.is_empty() {
            true => Ok(()),
            false => Err(SendError { reason: Reason::PublishFailed, source: failed.join("; ").into() }),
        }
    }
}

/// Publishes `msg`; a failure (no space in a reliable writer's window, a message too large) is
/// noted in `failed` for the diagnostics, never fatal.
pub(crate) fn publish<M: serde::Serialize + std::fmt::Debug>(
    what: &str,
    publisher: &Publisher<M>,
    msg: M,
    failed: &mut Vec<String>,
) {
    if let Err(e) = publisher.publish(msg) {
        failed.push(format!("{what}: {e:?}"));
    }
}
