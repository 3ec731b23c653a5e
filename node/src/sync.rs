//! Approximate time synchronisation of images and detection arrays by `header.stamp`
//! (message_filters' ApproximateTime in spirit, for two topics): an image is paired with the
//! detection array whose stamp is nearest within `slop`; exact stamps pair at once. An image
//! that cannot be paired any more (detections newer than its stamp + slop have arrived, or the
//! queue overflowed) is dropped and counted.

use std::collections::VecDeque;

/// A pair ready for processing, or a message given up on.
#[derive(Debug, PartialEq)]
pub enum SyncEvent<I, D> {
    Pair(I, D),
    /// An image without detections (no match within slop, or pushed out of the queue).
    UnmatchedImage(I),
    /// A detection array no image arrived for.
    UnmatchedDetections(D),
}

/// Two queues keyed by stamp (nanoseconds).
#[derive(Debug)]
pub struct ApproximateSync<I, D> {
    slop_ns: i64,
    queue_size: usize,
    images: VecDeque<(i64, I)>,
    detections: VecDeque<(i64, D)>,
}

impl<I, D> ApproximateSync<I, D> {
    pub fn new(slop_s: f64, queue_size: usize) -> ApproximateSync<I, D> {
        ApproximateSync {
            slop_ns: (slop_s.max(0.0) * 1e9) as i64,
            queue_size: queue_size.max(1),
            images: VecDeque::new(),
            detections: VecDeque::new(),
        }
    }

    /// Messages waiting for a partner.
    pub fn len(&self) -> usize {
        self.images.len() + self.detections.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn push_image(&mut self, stamp_ns: i64, image: I, out: &mut Vec<SyncEvent<I, D>>) {
        self.images.push_back((stamp_ns, image));
        self.settle(out);
    }

    pub fn push_detections(&mut self, stamp_ns: i64, detections: D, out: &mut Vec<SyncEvent<I, D>>) {
        self.detections.push_back((stamp_ns, detections));
        self.settle(out);
    }

    /// Pairs what can be paired and gives up on what cannot.
    fn settle(&mut self, out: &mut Vec<SyncEvent<I, D>>) {
        while let Some(&(t_img, _)) = self.images.front() {
            // The nearest detection array within slop.
            let best = self
                .detections
                .iter()
                .enumerate()
                .filter(|(_, (t, _))| (t - t_img).abs() <= self.slop_ns)
                .min_by_key(|(_, (t, _))| (t - t_img).abs())
                .map(|(i, (t, _))| (i, *t));
            let newest_detection = self.detections.back().map(|(t, _)| *t);
            match best {
                // Pair now if exact, or if nothing nearer can still arrive (a newer array exists
                // past the image's stamp, or the image would be pushed out of the queue).
                Some((i, t))
                    if t == t_img
                        || newest_detection.is_some_and(|n| n >= t_img)
                        || self.images.len() > self.queue_size =>
                {
                    // Older detection arrays than the chosen one can no longer pair with anything.
                    for _ in 0..i {
                        let (_, d) = self.detections.pop_front().expect("index in range");
                        out.push(SyncEvent::UnmatchedDetections(d));
                    }
                    let (_, d) = self.detections.pop_front().expect("chosen array");
                    let (_, img) = self.images.pop_front().expect("front image");
                    out.push(SyncEvent::Pair(img, d));
                }
                Some(_) => break,
                None => {
                    let expired = newest_detection.is_some_and(|n| n > t_img + self.slop_ns);
                    if expired || self.images.len() > self.queue_size {
                        let (_, img) = self.images.pop_front().expect("front image");
                        out.push(SyncEvent::UnmatchedImage(img));
                    } else {
                        break;
                    }
                }
            }
        }
        // Detection arrays older than every queued image by more than slop cannot pair.
        while let Some(&(t_det, _)) = self.detections.front() {
            let oldest_image = self.images.front().map(|(t, _)| *t);
            let stale = oldest_image.is_some_and(|t| t_det < t - self.slop_ns);
            if stale || self.detections.len() > self.queue_size {
                let (_, d) = self.detections.pop_front().expect("front");
                out.push(SyncEvent::UnmatchedDetections(d));
            } else {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs(events: &[SyncEvent<u32, u32>]) -> Vec<(u32, u32)> {
        events.iter().filter_map(|e| if let SyncEvent::Pair(a, b) = e { Some((*a, *b)) } else { None }).collect()
    }

    #[test]
    fn exact_stamps_pair_immediately_in_either_order() {
        let mut s = ApproximateSync::new(0.01, 5);
        let mut out = Vec::new();
        s.push_image(100, 1, &mut out);
        assert!(out.is_empty());
        s.push_detections(100, 10, &mut out);
        s.push_detections(200, 20, &mut out);
        s.push_image(200, 2, &mut out);
        assert_eq!(pairs(&out), vec![(1, 10), (2, 20)]);
    }

    #[test]
    fn nearest_within_slop_wins_and_late_images_are_dropped() {
        let mut s = ApproximateSync::new(0.000_000_05, 5); // 50 ns
        let mut out = Vec::new();
        s.push_image(1_000, 1, &mut out);
        s.push_detections(1_030, 10, &mut out); // within slop, and newer than the image: pair
        s.push_image(2_000, 2, &mut out);
        s.push_detections(3_000, 30, &mut out); // image 2 can no longer pair
        assert_eq!(pairs(&out), vec![(1, 10)]);
        assert!(out.contains(&SyncEvent::UnmatchedImage(2)));
    }

    #[test]
    fn queue_overflow_drops_the_oldest_image() {
        let mut s: ApproximateSync<u32, u32> = ApproximateSync::new(0.0, 2);
        let mut out = Vec::new();
        for i in 0..4 {
            s.push_image(i as i64, i, &mut out);
        }
        assert_eq!(out.iter().filter(|e| matches!(e, SyncEvent::UnmatchedImage(_))).count(), 2);
    }
}
