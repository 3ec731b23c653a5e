//! Bags to and from DDS. Recording: a typed subscription per topic whose messages are stored as
//! the CDR that ros2-client decoded them from (re-encoded: byte-identical,
//! `msgs/tests/cdr_interop.rs`). Playback: a typed publisher per topic that decodes the stored
//! CDR and publishes it. ros2-client publishes and takes typed messages only, hence the decode.

use inn3d_msgs::RosMessage;
use inn3d_msgs::diagnostic_msgs::DiagnosticArray;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::rosgraph_msgs::Clock;
use inn3d_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use inn3d_msgs::tf2_msgs::TFMessage;
use inn3d_msgs::vision_msgs::{Detection2DArray, Detection3DArray};
use inn3d_msgs::visualization_msgs::MarkerArray;
use ros2_client::dds::{Node, Publisher, Subscription};

use crate::ros;

/// The topics of the inn3d pipeline and their types (what `inn3d_bag record` takes by default).
pub const PIPELINE_TOPICS: &[(&str, &str)] = &[
    ("/image", Image::TYPE_NAME),
    ("/detections", Detection2DArray::TYPE_NAME),
    ("/camera_info", CameraInfo::TYPE_NAME),
    ("/ground_truth/keypoints", ObjectKeypointsArray::TYPE_NAME),
    ("/ground_truth/skeletons", Skeleton3DArray::TYPE_NAME),
    ("/keypoints", ObjectKeypointsArray::TYPE_NAME),
    ("/skeletons", Skeleton3DArray::TYPE_NAME),
    ("/detections_3d", Detection3DArray::TYPE_NAME),
    ("/markers", MarkerArray::TYPE_NAME),
    ("/diagnostics", DiagnosticArray::TYPE_NAME),
    ("/tf", TFMessage::TYPE_NAME),
];

/// Calls `$f::<M>($args)` for the message type `M` named `$type_name`.
macro_rules! dispatch {
    ($type_name:expr, $f:ident, $node:expr, $topic:expr) => {
        match $type_name {
            t if t == Image::TYPE_NAME => $f::<Image>($node, $topic),
            t if t == CompressedImage::TYPE_NAME => $f::<CompressedImage>($node, $topic),
            t if t == CameraInfo::TYPE_NAME => $f::<CameraInfo>($node, $topic),
            t if t == Detection2DArray::TYPE_NAME => $f::<Detection2DArray>($node, $topic),
            t if t == Detection3DArray::TYPE_NAME => $f::<Detection3DArray>($node, $topic),
            t if t == MarkerArray::TYPE_NAME => $f::<MarkerArray>($node, $topic),
            t if t == DiagnosticArray::TYPE_NAME => $f::<DiagnosticArray>($node, $topic),
            t if t == TFMessage::TYPE_NAME => $f::<TFMessage>($node, $topic),
            t if t == ObjectKeypointsArray::TYPE_NAME => $f::<ObjectKeypointsArray>($node, $topic),
            t if t == Skeleton3DArray::TYPE_NAME => $f::<Skeleton3DArray>($node, $topic),
            t if t == Clock::TYPE_NAME => $f::<Clock>($node, $topic),
            other => Err(TopicError::UnknownType { topic: $topic.to_string(), type_name: other.to_string() }),
        }
    };
}

/// One message as it arrived: topic, type, CDR bytes.
pub type Received = (String, &'static str, Vec<u8>);
/// Appends a topic's waiting messages; returns how many could not be read.
type TakeFn = dyn FnMut(&mut Vec<Received>) -> u64;
/// Decodes and publishes one stored message.
type PublishFn = dyn Fn(&[u8]) -> Result<(), TopicError>;

/// A topic could not be recorded or played, or one message not published.
#[derive(Debug, thiserror::Error)]
pub enum TopicError {
    #[error("{topic}: type {type_name} is not one inn3d records or plays")]
    UnknownType { topic: String, type_name: String },
    #[error("{topic}: creating its DDS endpoint")]
    Endpoint {
        topic: String,
        #[source]
        source: ros::RosError,
    },
    #[error("a stored message does not decode")]
    Decode(#[source] inn3d_msgs::MsgError),
    #[error("publish failed: the send window is full")]
    SendWindowFull,
}

/// Takes every waiting message of one topic; errors (undecodable samples) are counted.
pub struct TopicReader {
    pub topic: String,
    take: Box<TakeFn>,
}

impl TopicReader {
    /// Subscribes `topic` as `type_name` (best effort, so it matches every publisher).
    pub fn new(node: &mut Node, topic: &str, type_name: &str) -> Result<TopicReader, TopicError> {
        fn typed<M: RosMessage + 'static>(node: &mut Node, topic: &str) -> Result<TopicReader, TopicError> {
            let sub: Subscription<M> = ros::subscribe::<M>(node, topic, ros::input_qos(false, 100))
                .map_err(|source| TopicError::Endpoint { topic: topic.into(), source })?;
            let name = topic.to_string();
            let take = Box::new(move |out: &mut Vec<Received>| {
                let mut errors = 0;
                loop {
                    match sub.take() {
                        Ok(Some((m, _))) => match m.to_cdr() {
                            Ok(bytes) => out.push((name.clone(), M::TYPE_NAME, bytes)),
                            Err(_) => errors += 1,
                        },
                        Ok(None) => return errors,
                        Err(_) => errors += 1,
                    }
                }
            });
            Ok(TopicReader { topic: topic.into(), take })
        }
        dispatch!(type_name, typed, node, topic)
    }

    /// Appends what arrived to `out`; returns how many samples could not be read.
    pub fn take(&mut self, out: &mut Vec<Received>) -> u64 {
        (self.take)(out)
    }
}

/// Publishes stored CDR messages of one topic.
pub struct TopicWriter {
    pub topic: String,
    publish: Box<PublishFn>,
}

impl TopicWriter {
    /// A publisher of `topic` as `type_name`: reliable, keep last 10 (matches every subscriber).
    pub fn new(node: &mut Node, topic: &str, type_name: &str) -> Result<TopicWriter, TopicError> {
        fn typed<M: RosMessage + 'static>(node: &mut Node, topic: &str) -> Result<TopicWriter, TopicError> {
            let publisher: Publisher<M> = ros::publisher::<M>(node, topic, ros::output_qos(10))
                .map_err(|source| TopicError::Endpoint { topic: topic.into(), source })?;
            let publish = Box::new(move |data: &[u8]| {
                let m = M::from_cdr(data).map_err(TopicError::Decode)?;
                publisher.publish(m).map(|_| ()).map_err(|_| TopicError::SendWindowFull)
            });
            Ok(TopicWriter { topic: topic.into(), publish })
        }
        dispatch!(type_name, typed, node, topic)
    }

    /// Decodes and publishes one stored message.
    pub fn publish(&self, data: &[u8]) -> Result<(), TopicError> {
        (self.publish)(data)
    }
}

/// The type of `topic` in the pipeline's table.
pub fn pipeline_type(topic: &str) -> Option<&'static str> {
    PIPELINE_TOPICS.iter().find(|(t, _)| *t == topic).map(|(_, ty)| *ty)
}
