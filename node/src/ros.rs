//! ros2-client plumbing: a context on `ROS_DOMAIN_ID` (ros2-client's `Context::new` always uses
//! domain 0), topics named after our message types, and the QoS profiles we use.

use inn3d_msgs::RosMessage;
use ros2_client::dds::rustdds::policy::ResourceLimits;
use ros2_client::dds::rustdds::{DomainParticipant, QosPolicies, QosPolicyBuilder, TopicKind};
use ros2_client::dds::{Context, ContextOptions, Node, Publisher, Subscription};
use ros2_client::qos::{History, Reliability};
use ros2_client::{MessageTypeName, Name, QosProfile, ServiceMapping};

#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error("ROS_DOMAIN_ID={0:?}: expected an integer in 0..=232")]
    DomainId(String),
    #[error("topic name {name:?}: {reason}")]
    Name { name: String, reason: String },
    #[error("{what}: {reason}")]
    Dds { what: String, reason: String },
}

/// How the lifecycle services' requests and replies are laid out on DDS, which differs by the
/// caller's RMW: `enhanced` (DDS-RPC's enhanced mapping: rmw_fastrtps, rmw_connextdds, and
/// ros2-client) or `cyclone` (rmw_cyclonedds_cpp's own: a client id and sequence number before
/// each request). One server cannot answer both (the same topics, different payloads).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceWire {
    Enhanced,
    Cyclone,
}

impl ServiceWire {
    /// The `service_mapping` parameter's values.
    pub const CHOICES: [(&'static str, ServiceWire); 2] =
        [("enhanced", ServiceWire::Enhanced), ("cyclone", ServiceWire::Cyclone)];

    pub fn mapping(self) -> ServiceMapping {
        match self {
            ServiceWire::Enhanced => ServiceMapping::Enhanced,
            ServiceWire::Cyclone => ServiceMapping::Cyclone,
        }
    }
}

/// The domain id from `ROS_DOMAIN_ID` (0 when unset or empty), as rcl reads it.
pub fn domain_id_from_env() -> Result<u16, RosError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => {
            v.trim().parse::<u16>().ok().filter(|d| *d <= 232).ok_or(RosError::DomainId(v))
        }
        _ => Ok(0),
    }
}

pub fn context_from_env() -> Result<Context, RosError> {
    let domain = domain_id_from_env()?;
    Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| RosError::Dds { what: format!("DDS participant on domain {domain}"), reason: e.to_string() })
}

/// A plain (unmanaged) node named `fully_qualified` on `ROS_DOMAIN_ID`, with default options,
/// and its context: what the camera stand-in and the bag tools join the graph as.
pub fn plain_node(fully_qualified: &str) -> Result<(Context, Node), RosError> {
    let context = context_from_env()?;
    let node = context
        .new_node(node_name(fully_qualified)?, ros2_client::NodeOptions::new())
        .map_err(|e| RosError::Dds { what: "node".into(), reason: format!("{e:?}") })?;
    Ok((context, node))
}

/// The NodeName of a fully qualified node name (`/ns/name`, as `RosArgs::fully_qualified_name`
/// gives it).
pub fn node_name(fully_qualified: &str) -> Result<ros2_client::NodeName, RosError> {
    let (ns, name) = fully_qualified.rsplit_once('/').unwrap_or(("", fully_qualified));
    ros2_client::NodeName::new(if ns.is_empty() { "/" } else { ns }, name)
        .map_err(|e| RosError::Name { name: fully_qualified.into(), reason: format!("{e:?}") })
}

/// Sensor-data style input QoS: best effort (or reliable), keep last `depth`.
pub fn input_qos(reliable: bool, depth: usize) -> QosProfile {
    let base = if reliable { QosProfile::publisher_default() } else { QosProfile::subscription_default() };
    base.history(History::KeepLast { depth: depth.max(1) })
}

/// Outputs: reliable, keep last `depth`, waiting up to 100 ms for a full send window.
pub fn output_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: depth.max(1) })
}

/// Best effort, for publishers of sensor data (the mock camera).
pub fn sensor_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: depth.max(1) })
}

fn type_name<M: RosMessage>() -> MessageTypeName {
    let (pkg, name) = M::TYPE_NAME.split_once("/msg/").expect("TYPE_NAME is pkg/msg/Name");
    MessageTypeName::new(pkg, name)
}

/// `name` resolved against the node's namespace. ros2-client 0.12.1 turns a relative name in
/// the root namespace into `rt//name`, which no other ROS 2 node subscribes to, so every name
/// is made absolute here.
pub fn absolute_name(namespace: &str, name: &str) -> String {
    if name.starts_with('/') { name.to_string() } else { format!("{}/{name}", namespace.trim_end_matches('/')) }
}

/// `name` resolved against the node's namespace, as text and as a ROS name.
fn resolved(node: &Node, name: &str) -> Result<(String, Name), RosError> {
    let absolute = absolute_name(node.namespace(), name);
    let parsed =
        Name::parse(&absolute).map_err(|e| RosError::Name { name: absolute.clone(), reason: e.to_string() })?;
    Ok((absolute, parsed))
}

fn topic<M: RosMessage>(
    node: &Node,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
    let (name, parsed) = resolved(node, name)?;
    node.create_topic(&parsed, type_name::<M>(), qos)
        .map_err(|e| RosError::Dds { what: format!("topic {name}"), reason: e.to_string() })
}

pub fn subscribe<M: RosMessage + 'static>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, RosError> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_subscription::<M>(&t, Some(qos))
        .map_err(|e| RosError::Dds { what: format!("subscription {name}"), reason: e.to_string() })
}

/// [`subscribe`] for large messages (camera frames, depth): the topic's cache in this process
/// holds at most the history's depth. rustdds keeps every topic's samples in one cache per
/// participant up to the topic's ResourceLimits (64 samples without one), whatever the readers'
/// KeepLast depth, and copies the ones older than 5 s there to new buffers: for a 640×480 rgb8
/// camera that was 59 MB held and one more frame copy per frame (`docs/benchmarks.md`, "Where
/// the node's CPU goes"). ros2-client's QoS profile has no resource limits, so the topic is
/// made here, on the node's `participant`, with them; the reader inherits them.
pub fn subscribe_bounded<M: RosMessage + 'static>(
    participant: &DomainParticipant,
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, RosError> {
    let (absolute, parsed) = resolved(node, name)?;
    let dds_name = parsed.to_dds_name("rt", &node_name(&node.fully_qualified_name())?, "");
    let mut dds_qos: QosPolicies = (&qos).into();
    if let History::KeepLast { depth } = qos.history {
        let depth = depth.clamp(1, i32::MAX as usize) as i32;
        let limits = ResourceLimits { max_samples: depth, max_instances: 1, max_samples_per_instance: depth };
        dds_qos = dds_qos.modify_by(&QosPolicyBuilder::new().resource_limits(limits).build());
    }
    let topic = participant
        .create_topic(dds_name, type_name::<M>().dds_msg_type(), &dds_qos, TopicKind::NoKey)
        .map_err(|e| RosError::Dds { what: format!("topic {absolute}"), reason: e.to_string() })?;
    node.create_subscription::<M>(&topic, Some(qos))
        .map_err(|e| RosError::Dds { what: format!("subscription {absolute}"), reason: e.to_string() })
}

pub fn publisher<M: RosMessage>(node: &mut Node, name: &str, qos: QosProfile) -> Result<Publisher<M>, RosError> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_publisher::<M>(&t, Some(qos))
        .map_err(|e| RosError::Dds { what: format!("publisher {name}"), reason: e.to_string() })
}

/// Wall-clock now as a ROS time.
pub fn now() -> inn3d_msgs::builtin_interfaces::Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    inn3d_msgs::builtin_interfaces::Time::from_nanos(d.as_nanos() as i64)
}

#[cfg(test)]
mod tests {
    #[test]
    fn relative_names_resolve_against_the_namespace() {
        assert_eq!(super::absolute_name("/", "keypoints"), "/keypoints");
        assert_eq!(super::absolute_name("/robot", "ground_truth/keypoints"), "/robot/ground_truth/keypoints");
        assert_eq!(super::absolute_name("/robot", "/diagnostics"), "/diagnostics");
    }
}
