//! The node's subscriptions: `image` (over DDS, or iceoryx2 shared memory), `detections`,
//! `camera_info`, with `use_depth` `depth`, and with `use_sim_time` `/clock`. Each poll hands
//! everything waiting to the node, bounded per input so a reader that keeps failing cannot
//! starve the others.

use inn3d_launch::RosArgs;
use inn3d_msgs::RosMessage;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::rosgraph_msgs::Clock;
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::vision_msgs::Detection2DArray;
use ros2_client::QosProfile;
use ros2_client::dds::rustdds::DomainParticipant;
use ros2_client::dds::{Node, Subscription};

use super::StartError;
use crate::config::{ImageTransport, InputReliability, NodeConfig};
use crate::frame_input::InputFrame;
use crate::node::Inn3dNode;
use crate::qos::Endpoint;
use crate::reason::{Input, Reason};
use crate::ros;
use crate::shm::{self, frames::FrameSubscriber};

/// At most this many messages of one input per poll.
const MAX_TAKEN: usize = 1000;

pub struct Inputs {
    images: Option<Subscription<Image>>,
    shm_frames: Option<FrameSubscriber>,
    detections: Subscription<Detection2DArray>,
    camera_info: Subscription<CameraInfo>,
    depth: Option<Subscription<Image>>,
    clock: Option<Subscription<Clock>>,
    /// The latest /clock (use_sim_time).
    pub sim_now: Option<Time>,
}

impl Inputs {
    pub fn new(
        participant: &DomainParticipant,
        node: &mut Node,
        args: &RosArgs,
        config: &NodeConfig,
        node_name: &str,
    ) -> Result<Inputs, StartError> {
        let qos = ros::input_qos(config.input_reliability == InputReliability::Reliable, config.input_depth);
        let namespace = node.namespace().to_string();
        let qos_of = |topic: &str, base: QosProfile| {
            config.qos.apply(&ros::absolute_name(&namespace, topic), Endpoint::Subscription, base)
        };
        let image_qos = qos_of(args.remap("image"), qos.clone());
        let service = &config.iceoryx2_image_service;
        let (images, shm_frames) =
            image_source(participant, node, args, config.image_transport, service, image_qos, node_name)?;
        // use_sim_time: the node's clock is /clock (rosgraph_msgs/Clock, as `ros2 bag play
        // --clock` and `inn3d_bag play --clock` publish it). ros2-client's own sim time listens
        // for another type.
        let clock = match config.use_sim_time {
            true => Some(ros::subscribe::<Clock>(node, "/clock", qos_of("/clock", ros::input_qos(false, 1)))?),
            false => None,
        };
        let (detections, camera_info) = (args.remap("detections"), args.remap("camera_info"));
        let depth = match config.use_depth {
            true => {
                let depth = args.remap("depth");
                Some(ros::subscribe_bounded::<Image>(participant, node, depth, qos_of(depth, qos.clone()))?)
            }
            false => None,
        };
        Ok(Inputs {
            depth,
            images,
            shm_frames,
            detections: ros::subscribe(node, detections, qos_of(detections, qos.clone()))?,
            camera_info: ros::subscribe(node, camera_info, qos_of(camera_info, qos))?,
            clock,
            sim_now: None,
        })
    }

    /// Makes every input wake `wakeup` when it has data: the DDS subscriptions, and the iceoryx2
    /// frames' listener.
    pub fn watch(&mut self, wakeup: &mut super::Wakeup) -> std::io::Result<()> {
        watch_image_source(wakeup, &mut self.images, &self.shm_frames)?;
        wakeup.watch(&mut self.detections)?;
        wakeup.watch(&mut self.camera_info)?;
        if let Some(depth) = &mut self.depth {
            wakeup.watch(depth)?;
        }
        if let Some(clock) = &mut self.clock {
            wakeup.watch(clock)?;
        }
        Ok(())
    }

    /// Hands every waiting message to `node`, camera_info, detections and depth before images (a
    /// frame and its detections and depth that arrive together pair in one pass). True when
    /// anything arrived.
    pub fn poll(&mut self, node: &mut Inn3dNode) -> bool {
        let mut busy = take_all(&self.camera_info, node, Input::CameraInfo, |n, info| n.on_camera_info(&info));
        busy |= take_all(&self.detections, node, Input::Detections, Inn3dNode::on_detections);
        if let Some(depth) = &self.depth {
            busy |= take_all(depth, node, Input::Depth, Inn3dNode::on_depth);
        }
        if let Some(images) = &self.images {
            busy |= take_all(images, node, Input::Image, |n, image| {
                let sequence = n.images_received();
                n.on_image(InputFrame::Dds(image, sequence))
            });
        }
        if let Some(frames) = &self.shm_frames {
            busy |= receive_frames(frames, node, Inn3dNode::on_image);
        }
        if let Some(clock) = &self.clock {
            let mut latest = None;
            busy |= take_all(clock, node, Input::Clock, |_, c| latest = Some(c.clock));
            self.sim_now = latest.or(self.sim_now);
        }
        busy
    }
}

/// A node that counts the messages it could not decode.
pub(crate) trait CountsBadMessages {
    fn bad_message(&mut self, reason: Reason, detail: &dyn std::fmt::Display);
}

impl CountsBadMessages for Inn3dNode {
    fn bad_message(&mut self, reason: Reason, detail: &dyn std::fmt::Display) {
        self.on_bad_message(reason, detail);
    }
}

/// Hands every waiting message of `sub` to `f`; a message that does not decode (truncated or
/// corrupt CDR) is counted as undecodable `input` and skipped. True when anything arrived.
pub(crate) fn take_all<M: RosMessage + 'static, N: CountsBadMessages>(
    sub: &Subscription<M>,
    node: &mut N,
    input: Input,
    mut f: impl FnMut(&mut N, M),
) -> bool {
    let mut any = false;
    for _ in 0..MAX_TAKEN {
        match sub.take() {
            Ok(Some((m, _))) => {
                any = true;
                f(node, m);
            }
            Ok(None) => return any,
            Err(e) => {
                any = true;
                node.bad_message(Reason::Undecodable(input), &format!("{e:?}"));
            }
        }
    }
    any
}

/// Hands every frame waiting in shared memory to `f` (bounded by what a subscriber may
/// borrow); a failed receive is counted. True when any came.
pub(crate) fn receive_frames<N: CountsBadMessages>(
    frames: &FrameSubscriber,
    node: &mut N,
    mut f: impl FnMut(&mut N, InputFrame),
) -> bool {
    if let Err(e) = frames.clear_wakeups() {
        node.bad_message(Reason::ShmReceive, &e);
    }
    let mut any = false;
    for _ in 0..shm::SUBSCRIBER_BUFFER {
        match frames.receive() {
            Ok(Some(frame)) => {
                any = true;
                f(node, InputFrame::Shm(frame));
            }
            Ok(None) => break,
            Err(e) => {
                node.bad_message(Reason::ShmReceive, &e);
                break;
            }
        }
    }
    any
}

/// Makes the frames of [`image_source`] wake `wakeup`: the image subscription, or the iceoryx2
/// listener.
pub(crate) fn watch_image_source(
    wakeup: &mut super::Wakeup,
    images: &mut Option<Subscription<Image>>,
    frames: &Option<FrameSubscriber>,
) -> std::io::Result<()> {
    if let Some(images) = images {
        wakeup.watch(images)?;
    }
    if let Some(frames) = frames {
        wakeup.watch_fd(frames.wake_fd())?;
    }
    Ok(())
}

/// Where a node's frames come from: the `image` topic (remapped) with `qos`, or the iceoryx2
/// service `service` ("": the one of the remapped `image` topic) for a node named `node_name`.
pub(crate) fn image_source(
    participant: &DomainParticipant,
    node: &mut Node,
    args: &RosArgs,
    transport: ImageTransport,
    service: &str,
    qos: ros2_client::QosProfile,
    node_name: &str,
) -> Result<(Option<Subscription<Image>>, Option<FrameSubscriber>), StartError> {
    let topic = args.remap("image");
    if transport == ImageTransport::Dds {
        return Ok((Some(ros::subscribe_bounded::<Image>(participant, node, topic, qos)?), None));
    }
    let service = match service {
        "" => shm::service_for_topic(topic),
        name => name.to_string(),
    };
    let frames = FrameSubscriber::new(node_name, &service)
        .map_err(|source| StartError::Shm { what: "subscribing to frames", source })?;
    tracing::info!(service, "frames from iceoryx2");
    Ok((None, Some(frames)))
}
