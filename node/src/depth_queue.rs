//! The `depth` topic's recent images, waiting for their colour frame. A depth camera stamps its
//! registered depth with the colour frame's stamp (or within a few milliseconds), and both come
//! long before the detector's answer, so the depth is looked up when its frame is processed and
//! never holds a frame back: the one nearest the frame's stamp within `sync_slop` pairs, and a
//! frame without one keeps the size prior (counted). The queue is bounded oldest-first.

use std::collections::VecDeque;

use inn3d_model::depth::{DepthError, DepthImage};
use inn3d_msgs::sensor_msgs::Image;

#[derive(Debug)]
pub struct DepthQueue {
    images: VecDeque<Image>,
    capacity: usize,
    slop_ns: i64,
}

/// A depth message read in place, checked (each refusal has its counter kind).
pub fn depth_view(image: &Image) -> Result<DepthImage<'_>, DepthError> {
    let (width, height, step) = (image.width as usize, image.height as usize, image.step as usize);
    DepthImage::new(&image.data, width, height, step, &image.encoding, image.is_bigendian != 0)
}

impl DepthQueue {
    pub fn new(capacity: usize, slop_s: f64) -> DepthQueue {
        DepthQueue { images: VecDeque::new(), capacity: capacity.max(1), slop_ns: crate::sync::seconds_to_ns(slop_s) }
    }

    pub fn len(&self) -> usize {
        self.images.len()
    }

    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// Queues a checked depth image (a malformed one is refused with its reason); true when the
    /// full queue gave up its oldest to make room.
    pub fn push(&mut self, image: Image) -> Result<bool, DepthError> {
        depth_view(&image)?;
        let overflow = self.images.len() >= self.capacity;
        if overflow {
            self.images.pop_front();
        }
        self.images.push_back(image);
        Ok(overflow)
    }

    /// The depth image nearest `stamp_ns` within the slop, taken out; the ones stamped before it
    /// can pair with no later frame and are given up (counted in `given_up`).
    pub fn take_for(&mut self, stamp_ns: i64, given_up: &mut u64) -> Option<Image> {
        let nearest = self
            .images
            .iter()
            .enumerate()
            .map(|(i, d)| (i, d.header.stamp.as_nanos().abs_diff(stamp_ns)))
            .filter(|&(_, gap)| gap <= self.slop_ns as u64)
            .min_by_key(|&(_, gap)| gap)
            .map(|(i, _)| i)?;
        let image = self.images.remove(nearest).expect("index in range");
        let taken_stamp = image.header.stamp.as_nanos();
        let before = self.images.len();
        self.images.retain(|d| d.header.stamp.as_nanos() > taken_stamp);
        *given_up += (before - self.images.len()) as u64;
        Some(image)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inn3d_msgs::builtin_interfaces::Time;
    use inn3d_msgs::std_msgs::Header;

    fn depth(stamp_ms: i64, encoding: &str) -> Image {
        let ns = stamp_ms * 1_000_000;
        Image {
            header: Header {
                stamp: Time { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 },
                frame_id: "c".into(),
            },
            height: 2,
            width: 2,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: 4,
            data: vec![0x10; 8],
        }
    }

    #[test]
    fn the_nearest_depth_within_slop_pairs_and_older_ones_are_given_up() {
        let mut queue = DepthQueue::new(4, 0.05);
        for ms in [1000, 1100, 1200] {
            assert_eq!(queue.push(depth(ms, "16UC1")), Ok(false));
        }
        let mut given_up = 0;
        assert!(queue.take_for(1_500_000_000, &mut given_up).is_none(), "nothing within 50 ms");
        let taken = queue.take_for(1_110_000_000, &mut given_up).unwrap();
        assert_eq!(taken.header.stamp.as_nanos(), 1_100_000_000);
        assert_eq!((given_up, queue.len()), (1, 1), "the 1000 ms depth can pair with no later frame");
    }

    #[test]
    fn a_full_queue_drops_its_oldest_and_bad_depth_is_refused() {
        let mut queue = DepthQueue::new(2, 0.05);
        assert_eq!(queue.push(depth(0, "16UC1")), Ok(false));
        assert_eq!(queue.push(depth(100, "16UC1")), Ok(false));
        assert_eq!(queue.push(depth(200, "16UC1")), Ok(true));
        assert_eq!(queue.push(depth(300, "rgb8")).map_err(|e| e.kind()), Err("depth_encoding"));
        let mut short = depth(300, "32FC1");
        short.step = 8;
        assert_eq!(queue.push(short).map_err(|e| e.kind()), Err("depth_size"));
        assert_eq!(queue.len(), 2);
        let mut given_up = 0;
        assert!(queue.take_for(0, &mut given_up).is_none(), "the oldest went to make room");
    }
}
