//! The stages of one frame's way through the node, as `/diagnostics` times them
//! (`stage_<name>_ms_mean` and `_max`).

/// A stage of a frame, from its arrival to its messages sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// From arrival until the frame is taken: waiting for its detections, and behind the frame
    /// before it.
    Wait,
    /// Checking the detections and sampling their crops.
    Crop,
    /// The keypoint estimator's graph.
    Estimator,
    /// Decoding the heatmaps, the interpreter's graph and the projection.
    Lift,
    /// Placing each skeleton in the camera frame.
    Pose,
    /// The track filters (`smoothing`).
    Filter,
    /// Building the output messages (and the overlay).
    Messages,
    /// Handing them to the sink.
    Publish,
}

impl Stage {
    /// The name in `/diagnostics`.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Wait => "wait",
            Stage::Crop => "crop",
            Stage::Estimator => "estimator",
            Stage::Lift => "lift",
            Stage::Pose => "pose",
            Stage::Filter => "filter",
            Stage::Messages => "messages",
            Stage::Publish => "publish",
        }
    }
}
