//! rosgraph_msgs: the simulated clock that bag playback publishes on `/clock`.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// rosgraph_msgs/msg/Clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
