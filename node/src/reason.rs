//! Why an input was skipped or dropped: one enum for the live node, the detector and the bag
//! evaluation. [`Reason::key`] is its name in `/diagnostics` (`skipped_<key>`) and in a bag
//! report's `skipped`; those names are what users and tests read, so they do not change.

use std::fmt;

use inn3d_model::depth::{DepthError, NoDepthFit};
use inn3d_model::lifter::SkipReason;

use crate::image::ImageError;
use crate::sync::SyncEvent;

/// An input topic, as a reason names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Input {
    Image,
    CameraInfo,
    Detections,
    Depth,
    Clock,
    /// A bag's ground-truth keypoints or skeletons.
    GroundTruth,
}

impl Input {
    pub fn as_str(self) -> &'static str {
        match self {
            Input::Image => "image",
            Input::CameraInfo => "camera_info",
            Input::Detections => "detections",
            Input::Depth => "depth",
            Input::Clock => "clock",
            Input::GroundTruth => "ground_truth",
        }
    }
}

/// Why something was not used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    /// A live message that does not decode (truncated or corrupt CDR): `<input>_decode`.
    Undecodable(Input),
    /// A failed shared-memory receive.
    ShmReceive,
    /// A failed shared-memory publish of the results.
    ShmPublish,
    /// A DDS publish that failed.
    PublishFailed,
    /// `CameraInfo.K` unset or not finite.
    CameraInfoInvalid,
    /// An image message that cannot be read as a frame.
    Image(Fault),
    /// A depth image that cannot be read.
    Depth(Fault),
    /// An object whose pose depth could not scale (it keeps the size prior).
    NoDepthFit(NoDepthFit),
    /// A depth image no frame took (older than the frame it would pair with).
    DepthWithoutImage,
    /// A frame without a depth image within `sync_slop` (size prior).
    DepthUnpaired,
    /// A depth image of another size than its frame's (size prior).
    DepthSizeMismatch,
    /// Pairing (`sync`): an image without detections, detections without an image, and either
    /// too far in stamp from the other (`max_stamp_skew`).
    ImageWithoutDetections,
    DetectionsWithoutImage,
    ImageStampSkewed,
    DetectionsStampSkewed,
    /// A `frame_id` over the node's limit.
    FrameIdTooLong,
    /// A ready frame dropped for a newer one (load shedding).
    DroppedOverload,
    /// The detector's graph failed on a frame.
    DetectionFailed,
    /// A box the lifter did not lift.
    Skipped(SkipReason),
    /// Bag evaluation: images, detections or truth still unpaired when the bag ends.
    UnpairedAtEnd,
    /// Bag evaluation: an image stamped before the one before it.
    OutOfOrderImage,
    /// Bag evaluation: a message of a type the topic's reader does not read.
    UnsupportedType {
        topic: String,
        type_name: String,
    },
    /// Bag evaluation: a message that does not decode.
    CorruptCdr(Input),
    /// Bag evaluation: a topic the evaluation does not read.
    UnusedTopic(String),
    /// Bag evaluation: a CompressedImage that does not decode, by its format.
    CompressedImageUndecodable(String),
}

/// What is wrong with an image or depth message (`ImageError`, `DepthError` by kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    Encoding,
    Empty,
    Step,
    Size,
}

impl Fault {
    fn as_str(self) -> &'static str {
        match self {
            Fault::Encoding => "encoding",
            Fault::Empty => "empty",
            Fault::Step => "step",
            Fault::Size => "size",
        }
    }
}

impl From<&ImageError> for Reason {
    fn from(e: &ImageError) -> Reason {
        Reason::Image(match e {
            ImageError::Encoding(_) => Fault::Encoding,
            ImageError::Empty { .. } => Fault::Empty,
            ImageError::Step { .. } => Fault::Step,
            ImageError::Size { .. } => Fault::Size,
        })
    }
}

impl From<&DepthError> for Reason {
    fn from(e: &DepthError) -> Reason {
        Reason::Depth(match e {
            DepthError::Encoding(_) => Fault::Encoding,
            DepthError::Empty { .. } => Fault::Empty,
            DepthError::Step { .. } => Fault::Step,
            DepthError::Size { .. } => Fault::Size,
        })
    }
}

impl Reason {
    /// The name in `/diagnostics` (after `skipped_`) and in bag reports.
    pub fn key(&self) -> String {
        let fixed = match self {
            Reason::Undecodable(input) => return format!("{}_decode", input.as_str()),
            Reason::Image(fault) => return format!("image_{}", fault.as_str()),
            Reason::Depth(fault) => return format!("depth_{}", fault.as_str()),
            Reason::NoDepthFit(why) => why.kind(),
            Reason::Skipped(why) => why.as_str(),
            Reason::UnsupportedType { topic, type_name } => return format!("unsupported_type:{topic}:{type_name}"),
            Reason::CorruptCdr(input) => return format!("corrupt_cdr:{}", input.as_str()),
            Reason::UnusedTopic(topic) => return format!("unused_topic:{topic}"),
            Reason::CompressedImageUndecodable(format) => return format!("compressed_image_undecodable:{format}"),
            Reason::ShmReceive => "iceoryx2_receive",
            Reason::ShmPublish => "iceoryx2_publish",
            Reason::PublishFailed => "publish_failed",
            Reason::CameraInfoInvalid => "camera_info_invalid",
            Reason::DepthWithoutImage => "depth_without_image",
            Reason::DepthUnpaired => "depth_unpaired",
            Reason::DepthSizeMismatch => "depth_size_mismatch",
            Reason::ImageWithoutDetections => "image_without_detections",
            Reason::DetectionsWithoutImage => "detections_without_image",
            Reason::ImageStampSkewed => "image_stamp_skewed",
            Reason::DetectionsStampSkewed => "detections_stamp_skewed",
            Reason::FrameIdTooLong => "frame_id_too_long",
            Reason::DroppedOverload => "dropped_overload",
            Reason::DetectionFailed => "detection_failed",
            Reason::UnpairedAtEnd => "unpaired_at_end",
            Reason::OutOfOrderImage => "out_of_order_image",
        };
        fixed.to_string()
    }

    /// Why a pairing event leaves an input unused (none for a pair).
    pub fn of_sync<I, D>(event: &SyncEvent<I, D>) -> Option<Reason> {
        match event {
            SyncEvent::Pair(..) => None,
            SyncEvent::UnmatchedImage(_) => Some(Reason::ImageWithoutDetections),
            SyncEvent::UnmatchedDetections(_) => Some(Reason::DetectionsWithoutImage),
            SyncEvent::SkewedImage(_) => Some(Reason::ImageStampSkewed),
            SyncEvent::SkewedDetections(_) => Some(Reason::DetectionsStampSkewed),
        }
    }

    /// What the reason means, for the log line of a skipped input.
    pub fn describe(&self) -> &'static str {
        match self {
            Reason::ImageWithoutDetections => "no detections within sync_slop",
            Reason::ImageStampSkewed => "image stamp too far from the detections' (max_stamp_skew)",
            Reason::DetectionsWithoutImage => "no image within sync_slop",
            Reason::DetectionsStampSkewed => "detections' stamp too far from the image's (max_stamp_skew)",
            Reason::CameraInfoInvalid => "CameraInfo.K is unset or not finite",
            Reason::DepthUnpaired => "no depth image within sync_slop of the frame: size prior",
            _ => "",
        }
    }
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.key())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_the_names_diagnostics_and_bag_reports_have_always_used() {
        assert_eq!(Reason::Undecodable(Input::CameraInfo).key(), "camera_info_decode");
        assert_eq!(Reason::Image(Fault::Step).key(), "image_step");
        assert_eq!(Reason::Depth(Fault::Size).key(), "depth_size");
        assert_eq!(Reason::NoDepthFit(NoDepthFit::TooFewReadings).key(), "depth_too_few_readings");
        assert_eq!(Reason::Skipped(SkipReason::LowScore).key(), "low_score");
        assert_eq!(Reason::CorruptCdr(Input::GroundTruth).key(), "corrupt_cdr:ground_truth");
        let t = Reason::UnsupportedType { topic: "/camera/image".into(), type_name: "std_msgs/msg/String".into() };
        assert_eq!(t.key(), "unsupported_type:/camera/image:std_msgs/msg/String");
        assert_eq!(Reason::ShmReceive.key(), "iceoryx2_receive");
        let e = ImageError::Step { step: 1, width: 4, bytes_per_pixel: 3 };
        assert_eq!(Reason::from(&e).key(), "image_step");
        assert_eq!(Reason::from(&DepthError::Encoding("rgb8".into())).key(), "depth_encoding");
    }

    #[test]
    fn every_unpaired_sync_event_has_its_reason() {
        let events: [SyncEvent<(), ()>; 5] = [
            SyncEvent::Pair((), ()),
            SyncEvent::UnmatchedImage(()),
            SyncEvent::UnmatchedDetections(()),
            SyncEvent::SkewedImage(()),
            SyncEvent::SkewedDetections(()),
        ];
        let keys: Vec<Option<String>> = events.iter().map(|e| Reason::of_sync(e).map(|r| r.key())).collect();
        assert_eq!(keys[0], None);
        assert_eq!(
            keys[1..].iter().flatten().map(String::as_str).collect::<Vec<_>>(),
            ["image_without_detections", "detections_without_image", "image_stamp_skewed", "detections_stamp_skewed"]
        );
    }
}
