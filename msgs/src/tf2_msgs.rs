//! tf2_msgs.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;

/// tf2_msgs/msg/TFMessage.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}
