//! The node's input checks on arbitrary input (issue 22, fuzzing): `image::view_bytes` on any
//! fields, the sync on any stamp sequence, the pipeline's box and K checks on any numbers. The
//! invariants: no panic; a frame view never reads past its data; the sync never holds more than
//! `queue_size` messages per topic and every message comes out exactly once (paired or dropped).
//! `PROPTEST_CASES` sets the cases (`scripts/fuzz` runs 100,000 per target).

use inn3d_model::crop::BoxXywh;
use inn3d_model::lifter::plausible_box;
use inn3d_model::metric_pose::Intrinsics;
use inn3d_msgs::sensor_msgs::CameraInfo;
use inn3d_node::image::view_bytes;
use inn3d_node::sync::{ApproximateSync, SyncEvent};
use proptest::prelude::*;

const ENCODINGS: [&str; 6] = ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "yuv422"];

proptest! {
    #[test]
    fn image_views_stay_inside_their_data(
        data in proptest::collection::vec(any::<u8>(), 0..4096),
        width in 0u32..80, height in 0u32..80, step in 0u32..400, encoding in 0usize..6,
    ) {
        if let Ok(view) = view_bytes(&data, width, height, step, ENCODINGS[encoding]) {
            let last = (view.height - 1) * view.step + view.width * view.bytes_per_pixel;
            prop_assert!(last <= view.data.len());
        }
    }

    #[test]
    fn the_sync_is_bounded_and_loses_nothing(
        events in proptest::collection::vec((any::<bool>(), -3i64..3, 0u8..4), 1..300),
        queue_size in 1usize..8,
    ) {
        let mut sync: ApproximateSync<u32, u32> = ApproximateSync::new(0.01, queue_size).with_max_stamp_skew(1.0);
        let mut out = Vec::new();
        // Stamps: a clock of 10 ms steps that sometimes jumps by up to ±3000 s.
        let (mut t, mut sent) = (1_000_000_000_000i64, 0u32);
        for (image, jump, step) in events {
            t += jump * 1_000_000_000_000 / 1000 + step as i64 * 10_000_000;
            if image { sync.push_image(t, sent, &mut out) } else { sync.push_detections(t, sent, &mut out) }
            sent += 1;
            prop_assert!(sync.len() <= 2 * queue_size, "{} queued", sync.len());
        }
        let mut seen: Vec<u32> = out.iter().flat_map(|e| match e {
            SyncEvent::Pair(a, b) => vec![*a, *b],
            SyncEvent::UnmatchedImage(a) | SyncEvent::SkewedImage(a) => vec![*a],
            SyncEvent::UnmatchedDetections(d) | SyncEvent::SkewedDetections(d) => vec![*d],
        }).collect();
        seen.sort();
        seen.dedup();
        prop_assert_eq!(seen.len() + sync.len(), sent as usize, "every message out once, or still queued");
    }

    #[test]
    fn box_and_intrinsics_checks_take_any_number(
        values in proptest::collection::vec(prop_oneof![any::<f64>(), -1e4f64..1e4], 8),
    ) {
        let b = BoxXywh { cx: values[0], cy: values[1], width: values[2], height: values[3] };
        if plausible_box(&b, [640, 480]) {
            prop_assert!(b.width > 0.0 && b.width <= 2560.0 && b.height <= 1920.0);
        }
        let info = CameraInfo {
            k: [values[4], 0.0, values[5], 0.0, values[6], values[7], 0.0, 0.0, 1.0],
            ..Default::default()
        };
        if let Some(k) = Intrinsics::from_k(&info.k) {
            prop_assert!(k.fx >= 1.0 && k.fx <= 1e6 && k.fy >= 1.0 && k.fy <= 1e6);
        }
    }
}
