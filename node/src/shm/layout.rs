//! The shared-memory layout of frames and results: `#[repr(C)]` user headers and records that a
//! C, C++ or Python iceoryx2 peer reads with its own struct of the same fields (README,
//! "Zero-copy frames over iceoryx2"; `tests/peers/iceoryx2_peer.py` is such a reader). The type
//! names are part of the contract: iceoryx2 only connects ports whose types have the same name,
//! size and alignment, so a layout change must change the name.

use iceoryx2::prelude::ZeroCopySend;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;

/// Bytes of `frame_id` in a [`FrameHeader`] (NUL-padded UTF-8; 63 bytes at most).
pub const FRAME_ID_BYTES: usize = 64;
/// Keypoints and shape coefficients an [`ObjectRecord`] has room for (the largest shipped
/// skeleton, sofa, has 14 keypoints and 6 coefficients).
pub const MAX_KEYPOINTS: usize = 16;
pub const MAX_ALPHA: usize = 8;
/// Where the pixel rows start in a results payload: after the records, rounded up to this.
pub const PIXELS_ALIGNMENT: usize = 64;

/// One camera frame: the user header of a `[u8]` sample whose payload is `height` rows of `step`
/// bytes (sensor_msgs/Image's data). 96 bytes, 8-aligned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("inn3d::FrameHeader")]
#[repr(C)]
pub struct FrameHeader {
    /// header.stamp
    pub stamp_sec: i32,
    pub stamp_nanosec: u32,
    /// Counts the publisher's frames from 0.
    pub sequence: u64,
    pub width: u32,
    pub height: u32,
    /// Bytes per row.
    pub step: u32,
    /// [`Encoding`] as its code.
    pub encoding: u32,
    /// header.frame_id, NUL-padded.
    pub frame_id: [u8; FRAME_ID_BYTES],
}

/// A processed frame: the user header of a `[u8]` sample whose payload holds `num_objects`
/// [`ObjectRecord`]s from offset 0, then the frame's pixel rows (as in [`FrameHeader`]) from
/// `pixels_offset`. 160 bytes, 8-aligned; the payload is 8-aligned too.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("inn3d::ResultsHeader")]
#[repr(C)]
pub struct ResultsHeader {
    /// The frame the results are of.
    pub frame: FrameHeader,
    pub num_objects: u32,
    /// `size_of::<ObjectRecord>()`: a reader checks it against its own struct.
    pub record_size: u32,
    pub pixels_offset: u64,
    pub pixels_len: u64,
    /// Keypoint estimator + interpreter time of the frame, milliseconds.
    pub inference_ms: f64,
    /// The model's category, NUL-padded; with several models, their categories joined by commas
    /// (an [`ObjectRecord`]'s `category_index` picks one).
    pub category: [u8; 32],
}

/// One lifted object, as the node publishes it on `skeletons` and `keypoints`: everything in
/// the camera optical frame (x right, y down, z forward; metres when `metric` is 1) or in image
/// pixels. 1,000 bytes, 8-aligned; unused keypoint and alpha slots are zero.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("inn3d::ObjectRecord")]
#[repr(C)]
pub struct ObjectRecord {
    /// Stable while the object stays in view (marker ids and /tf frames use it).
    pub track_id: u32,
    pub num_keypoints: u32,
    pub num_alpha: u32,
    /// 1: `position` and `points_3d` in metres (camera_info and a size prior); 0: crop units.
    pub metric: u32,
    /// Bit k set: keypoint k's heatmap peak is above `keypoint_score_threshold`.
    pub visible_mask: u32,
    /// Which of the header's comma-separated categories (`models`) the object is: 0 with one
    /// model. (This slot was reserved and zero before, so older readers still fit.)
    pub category_index: u32,
    pub detection_score: f64,
    pub confidence: f64,
    /// The detection box: centre x, centre y, width, height (image pixels).
    pub bbox: [f64; 4],
    /// Object pose in the camera frame: translation, and rotation as a quaternion x, y, z, w.
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    /// The interpreter's 1/f (paper Eq. 3), crop units.
    pub inv_focal: f64,
    /// Estimated 2D keypoints (image pixels) and their heatmap peaks.
    pub keypoints_2d: [[f64; 2]; MAX_KEYPOINTS],
    pub scores: [f64; MAX_KEYPOINTS],
    /// The 3D skeleton Y = Σ alpha_k B_k posed in the camera frame.
    pub points_3d: [[f64; 3]; MAX_KEYPOINTS],
    /// Shape coefficients alpha_k.
    pub alpha: [f64; MAX_ALPHA],
    /// detection_id of the input detection, NUL-padded.
    pub detection_id: [u8; 32],
}

const _: () = assert!(size_of::<FrameHeader>() == 96);
const _: () = assert!(size_of::<ResultsHeader>() == 160);
const _: () = assert!(size_of::<ObjectRecord>() == 1000);

/// All zeros (what a loaned sample's header holds before it is written).
macro_rules! zeroed_default {
    ($($t:ty),*) => {$(
        impl Default for $t {
            fn default() -> Self {
                bytemuck::Zeroable::zeroed()
            }
        }
    )*};
}
zeroed_default!(FrameHeader, ResultsHeader, ObjectRecord);

/// The pixel encodings a frame may have, with their codes in [`FrameHeader::encoding`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Rgb8 = 1,
    Bgr8 = 2,
    Rgba8 = 3,
    Bgra8 = 4,
    Mono8 = 5,
}

impl Encoding {
    pub const ALL: [Encoding; 5] = [Encoding::Rgb8, Encoding::Bgr8, Encoding::Rgba8, Encoding::Bgra8, Encoding::Mono8];

    /// sensor_msgs/image_encodings name.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Rgb8 => "rgb8",
            Encoding::Bgr8 => "bgr8",
            Encoding::Rgba8 => "rgba8",
            Encoding::Bgra8 => "bgra8",
            Encoding::Mono8 => "mono8",
        }
    }

    pub fn from_name(name: &str) -> Option<Encoding> {
        Encoding::ALL.into_iter().find(|e| e.name() == name)
    }

    pub fn from_code(code: u32) -> Option<Encoding> {
        Encoding::ALL.into_iter().find(|&e| e as u32 == code)
    }
}

/// `text` NUL-padded into `N` bytes; None when it does not fit (one byte stays NUL).
pub fn fixed_str<const N: usize>(text: &str) -> Option<[u8; N]> {
    let mut out = [0u8; N];
    (text.len() < N).then(|| {
        out[..text.len()].copy_from_slice(text.as_bytes());
        out
    })
}

/// The text before the first NUL (invalid UTF-8 replaced).
pub fn read_fixed_str(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

impl FrameHeader {
    /// The ROS header this frame carries.
    pub fn header(&self) -> Header {
        Header {
            stamp: Time { sec: self.stamp_sec, nanosec: self.stamp_nanosec },
            frame_id: read_fixed_str(&self.frame_id),
        }
    }

    /// The encoding's name ("" for a code this version does not know).
    pub fn encoding_name(&self) -> &'static str {
        Encoding::from_code(self.encoding).map_or("", Encoding::name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::offset_of;

    /// The offsets the README documents for other languages.
    #[test]
    fn layout_is_the_documented_one() {
        assert_eq!(offset_of!(FrameHeader, sequence), 8);
        assert_eq!(offset_of!(FrameHeader, encoding), 28);
        assert_eq!(offset_of!(FrameHeader, frame_id), 32);
        assert_eq!(offset_of!(ResultsHeader, num_objects), 96);
        assert_eq!(offset_of!(ResultsHeader, pixels_offset), 104);
        assert_eq!(offset_of!(ResultsHeader, category), 128);
        assert_eq!(offset_of!(ObjectRecord, detection_score), 24);
        assert_eq!(offset_of!(ObjectRecord, position), 72);
        assert_eq!(offset_of!(ObjectRecord, keypoints_2d), 136);
        assert_eq!(offset_of!(ObjectRecord, scores), 392);
        assert_eq!(offset_of!(ObjectRecord, points_3d), 520);
        assert_eq!(offset_of!(ObjectRecord, alpha), 904);
        assert_eq!(offset_of!(ObjectRecord, detection_id), 968);
        assert_eq!(align_of::<ObjectRecord>(), 8);
    }

    #[test]
    fn fixed_strings_round_trip_and_refuse_what_does_not_fit() {
        let b: [u8; 8] = fixed_str("cam").unwrap();
        assert_eq!(read_fixed_str(&b), "cam");
        assert!(fixed_str::<4>("four").is_none());
        for e in Encoding::ALL {
            assert_eq!(Encoding::from_code(e as u32), Some(e));
            assert_eq!(Encoding::from_name(e.name()), Some(e));
        }
    }
}
