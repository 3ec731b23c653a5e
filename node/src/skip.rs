//! Why the pipeline skipped a detection: one variant per reason, named in diagnostics as
//! `skipped_<as_str()>` (the same keys `ImageError::kind` gives malformed images).

/// A detection (or a frame's whole batch) the pipeline did not answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SkipReason {
    /// Its class is not in `class_ids`.
    UnknownClass,
    /// Its score is not a finite number in [0, 1].
    BadScore,
    /// Its score is below `min_detection_score`.
    LowScore,
    /// Its box is empty, NaN, outside the frame or implausibly large.
    BadBox,
    /// More detections than `max_objects`.
    TooManyObjects,
    /// The networks failed on the batch.
    InferenceError,
    /// The networks answered with a non-finite number.
    NonFiniteOutput,
}

impl SkipReason {
    /// The diagnostics key (after `skipped_`).
    pub fn as_str(self) -> &'static str {
        match self {
            SkipReason::UnknownClass => "unknown_class",
            SkipReason::BadScore => "bad_score",
            SkipReason::LowScore => "low_score",
            SkipReason::BadBox => "bad_box",
            SkipReason::TooManyObjects => "too_many_objects",
            SkipReason::InferenceError => "inference_error",
            SkipReason::NonFiniteOutput => "non_finite_output",
        }
    }
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
