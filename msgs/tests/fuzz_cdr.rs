//! CDR decoding of every message type the node and the bag readers take in, on arbitrary bytes
//! (issue 22, fuzzing): no panic, no allocation beyond the input's own size, a typed error.
//! `PROPTEST_CASES` sets how many cases (CI: the default 256 per target; `scripts/fuzz` runs
//! 100,000). Regressions found are kept as explicit cases below.

use inn3d_msgs::RosMessage;
use inn3d_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use inn3d_msgs::vision_msgs::Detection2DArray;
use proptest::prelude::*;

/// Decodes `bytes` as `T`; the invariant is only that it returns.
fn decode<T: RosMessage>(bytes: &[u8]) -> bool {
    T::from_cdr(bytes).is_ok()
}

fn all_inputs(bytes: &[u8]) {
    decode::<Image>(bytes);
    decode::<CompressedImage>(bytes);
    decode::<CameraInfo>(bytes);
    decode::<Detection2DArray>(bytes);
}

/// Found by the first fuzz run: a length field of 4 GiB in a 12-byte message. `cdr` 0.2 zero-
/// filled a buffer of that size before it looked at the input; now it is an error at once.
#[test]
fn a_huge_length_field_is_an_error_not_an_allocation() {
    let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
    bytes.extend(0u32.to_le_bytes()); // header.stamp.sec
    bytes.extend(0u32.to_le_bytes()); // nanosec
    bytes.extend(u32::MAX.to_le_bytes()); // frame_id length
    for decoded in [decode::<Image>(&bytes), decode::<Detection2DArray>(&bytes), decode::<CameraInfo>(&bytes)] {
        assert!(!decoded);
    }
    assert!(Image::from_cdr(&bytes).unwrap_err().to_string().contains("sensor_msgs/msg/Image"));
}

#[test]
fn valid_messages_still_round_trip() {
    let image =
        Image { height: 2, width: 3, encoding: "rgb8".into(), step: 9, data: vec![7; 18], ..Default::default() };
    assert_eq!(Image::from_cdr(&image.to_cdr().unwrap()).unwrap(), image);
    assert!(Image::from_cdr(&[0x00]).is_err());
    assert!(Image::from_cdr(&[0x00, 0x02, 0, 0]).unwrap_err().to_string().contains("not plain CDR"));
}

proptest! {
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        all_inputs(&bytes);
    }

    /// Bytes behind a valid little-endian header, so decoding gets past the first check.
    #[test]
    fn arbitrary_bodies(body in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
        bytes.extend(body);
        all_inputs(&bytes);
    }

    /// A valid image with some bytes changed: deep decoding paths, lengths near the real ones.
    #[test]
    fn mutated_images(flips in proptest::collection::vec((0usize..200, any::<u8>()), 1..8)) {
        let image = Image { height: 4, width: 4, encoding: "rgb8".into(), step: 12, data: vec![1; 48], ..Default::default() };
        let mut bytes = image.to_cdr().unwrap();
        for (at, value) in flips {
            let n = bytes.len();
            bytes[at % n] = value;
        }
        all_inputs(&bytes);
    }
}
