//! Approximate time synchronisation of images and detection arrays by `header.stamp`
//! (message_filters' ApproximateTime in spirit, for two topics): an image is paired with the
//! detection array whose stamp is nearest within `slop`; exact stamps pair at once.
//!
//! No message can hold up the others (every queued image is matched on its own, not only the
//! oldest), and every queue is bounded:
//! - by age: an image is given up once the detections have moved more than `slop` past it, a
//!   detection array once every queued image has;
//! - by count: a message is given up once `queue_size` newer ones arrived on its own topic;
//! - by stamp skew: a message more than `max_stamp_skew` from the other topic's newest stamp
//!   (a far-future or far-past stamp, a clock jump) may still pair, but it moves no clock: it
//!   cannot expire the other topic's messages. It waits by count only, and is given up as
//!   skewed when it found no partner. The first pair formed re-anchors both clocks, so a jump in either direction
//!   (a bag looping, a camera restarting) recovers at the first frame after it.

use std::collections::VecDeque;

/// A pair ready for processing, or a message given up on.
#[derive(Debug, PartialEq)]
pub enum SyncEvent<I, D> {
    Pair(I, D),
    /// An image without detections (no match within slop, or pushed out of the queue).
    UnmatchedImage(I),
    /// A detection array no image arrived for.
    UnmatchedDetections(D),
    /// An image whose stamp was more than `max_stamp_skew` from the detections' and found no partner.
    SkewedImage(I),
    /// A detection array whose stamp was more than `max_stamp_skew` from the images' and found no partner.
    SkewedDetections(D),
}

/// One queued message.
#[derive(Debug)]
struct Queued<T> {
    stamp: i64,
    /// Arrival number on its topic.
    arrival: u64,
    /// Its stamp was too far from the other topic's when it arrived.
    skewed: bool,
    message: T,
}

/// One topic's queue and clock.
#[derive(Debug)]
struct Topic<T> {
    queue: VecDeque<Queued<T>>,
    /// Newest stamp of a message that was not skewed (or of the last pair).
    newest: Option<i64>,
    arrivals: u64,
}

impl<T> Topic<T> {
    fn new() -> Topic<T> {
        Topic { queue: VecDeque::new(), newest: None, arrivals: 0 }
    }
}

/// Two queues keyed by stamp (nanoseconds).
#[derive(Debug)]
pub struct ApproximateSync<I, D> {
    slop_ns: i64,
    queue_size: usize,
    max_skew_ns: i64,
    images: Topic<I>,
    detections: Topic<D>,
}

/// Default of `max_stamp_skew`: far more than any detector's lag, far less than a clock jump.
pub const DEFAULT_MAX_STAMP_SKEW_S: f64 = 5.0;

impl<I, D> ApproximateSync<I, D> {
    pub fn new(slop_s: f64, queue_size: usize) -> ApproximateSync<I, D> {
        ApproximateSync {
            slop_ns: seconds_to_ns(slop_s),
            queue_size: queue_size.max(1),
            max_skew_ns: seconds_to_ns(DEFAULT_MAX_STAMP_SKEW_S),
            images: Topic::new(),
            detections: Topic::new(),
        }
    }

    /// Sets how far (seconds) a stamp may lie from the other topic's newest before it is skewed.
    pub fn with_max_stamp_skew(mut self, seconds: f64) -> ApproximateSync<I, D> {
        self.max_skew_ns = seconds_to_ns(seconds).max(self.slop_ns);
        self
    }

    /// Messages waiting for a partner.
    pub fn len(&self) -> usize {
        self.images.queue.len() + self.detections.queue.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn push_image(&mut self, stamp_ns: i64, image: I, out: &mut Vec<SyncEvent<I, D>>) {
        let skewed = is_skewed(stamp_ns, self.detections.newest, self.max_skew_ns);
        enqueue(&mut self.images, stamp_ns, skewed, image);
        self.settle(out);
    }

    pub fn push_detections(&mut self, stamp_ns: i64, detections: D, out: &mut Vec<SyncEvent<I, D>>) {
        let skewed = is_skewed(stamp_ns, self.images.newest, self.max_skew_ns);
        enqueue(&mut self.detections, stamp_ns, skewed, detections);
        self.settle(out);
    }

    /// Pairs what can be paired and gives up on what cannot.
    fn settle(&mut self, out: &mut Vec<SyncEvent<I, D>>) {
        let mut paired = false;
        let mut i = 0;
        while i < self.images.queue.len() {
            let t_img = self.images.queue[i].stamp;
            // The nearest detection array within slop.
            let best = self
                .detections
                .queue
                .iter()
                .enumerate()
                .filter(|(_, d)| (d.stamp - t_img).abs() <= self.slop_ns)
                .min_by_key(|(_, d)| (d.stamp - t_img).abs())
                .map(|(j, d)| (j, d.stamp));
            // Pair now if exact, or if nothing nearer can still arrive (the detections' clock is
            // past the image's stamp, or the image is the oldest of a full queue).
            let ready = |t: i64| {
                t == t_img
                    || self.detections.newest.is_some_and(|n| n >= t_img)
                    || self.images.arrivals - self.images.queue[i].arrival >= self.queue_size as u64
            };
            match best {
                Some((j, t)) if ready(t) => {
                    let d = self.detections.queue.remove(j).expect("index in range");
                    let img = self.images.queue.remove(i).expect("index in range");
                    // A pair re-anchors both clocks (a clock jump recovers here).
                    self.images.newest = Some(img.stamp);
                    self.detections.newest = Some(d.stamp);
                    out.push(SyncEvent::Pair(img.message, d.message));
                    paired = true;
                }
                _ => i += 1,
            }
        }
        if paired {
            self.remark_skew();
        }
        self.give_up(out);
    }

    /// After a pair has re-anchored the clocks, judges every queued message's skew against them
    /// again. A far-off stamp that arrived before the other topic had any (so nothing to be
    /// skewed against) is skewed from here on, and cannot expire the other topic's messages.
    fn remark_skew(&mut self) {
        let max_skew = self.max_skew_ns;
        for q in &mut self.images.queue {
            q.skewed = is_skewed(q.stamp, self.detections.newest, max_skew);
        }
        for q in &mut self.detections.queue {
            q.skewed = is_skewed(q.stamp, self.images.newest, max_skew);
        }
    }

    /// Drops what can no longer pair: an image once the detections' clock is more than slop
    /// past it; a detection array once every queued image (not skewed) is more than slop past it,
    /// so one that arrives before an out-of-order image of its stamp still waits for it; either
    /// once `queue_size` newer ones arrived on its topic.
    fn give_up(&mut self, out: &mut Vec<SyncEvent<I, D>>) {
        let (slop, size) = (self.slop_ns, self.queue_size as u64);
        let detections_clock = self.detections.newest;
        for img in drain_where(&mut self.images, |q, arrivals| expired(q, detections_clock, slop, arrivals, size)) {
            out.push(if img.skewed {
                SyncEvent::SkewedImage(img.message)
            } else {
                SyncEvent::UnmatchedImage(img.message)
            });
        }
        let oldest_image = self.images.queue.iter().filter(|q| !q.skewed).map(|q| q.stamp).min();
        for d in drain_where(&mut self.detections, |q, arrivals| expired(q, oldest_image, slop, arrivals, size)) {
            out.push(if d.skewed {
                SyncEvent::SkewedDetections(d.message)
            } else {
                SyncEvent::UnmatchedDetections(d.message)
            });
        }
    }
}

/// Seconds as nanoseconds, at least 0; not finite (or beyond ~73 years): effectively forever.
pub(crate) fn seconds_to_ns(seconds: f64) -> i64 {
    if seconds.is_finite() { (seconds.max(0.0) * 1e9).min(i64::MAX as f64 / 4.0) as i64 } else { i64::MAX / 4 }
}

/// Whether `stamp` lies more than `max_skew` from the other topic's newest stamp.
fn is_skewed(stamp: i64, other_newest: Option<i64>, max_skew: i64) -> bool {
    other_newest.is_some_and(|n| stamp.abs_diff(n) > max_skew as u64)
}

fn enqueue<T>(topic: &mut Topic<T>, stamp: i64, skewed: bool, message: T) {
    topic.arrivals += 1;
    if !skewed {
        topic.newest = Some(topic.newest.map_or(stamp, |n| n.max(stamp)));
    }
    topic.queue.push_back(Queued { stamp, arrival: topic.arrivals, skewed, message });
}

/// A queued message that cannot pair any more: `past` (a stamp of the other topic) is more than
/// slop beyond it, or `queue_size` arrivals came after it. A skewed one goes by count only: after
/// a clock jump back, the first messages are far in the other clock's past and must still pair.
fn expired<T>(q: &Queued<T>, past: Option<i64>, slop: i64, arrivals: u64, queue_size: u64) -> bool {
    let passed = !q.skewed && past.is_some_and(|n| n.saturating_sub(slop) > q.stamp);
    passed || arrivals - q.arrival >= queue_size
}

/// Removes (in queue order) the messages `gone` says are expired.
fn drain_where<T>(topic: &mut Topic<T>, gone: impl Fn(&Queued<T>, u64) -> bool) -> Vec<Queued<T>> {
    let arrivals = topic.arrivals;
    let (dropped, kept): (Vec<_>, Vec<_>) = topic.queue.drain(..).partition(|q| gone(q, arrivals));
    topic.queue = kept.into();
    dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs(events: &[SyncEvent<u32, u32>]) -> Vec<(u32, u32)> {
        events.iter().filter_map(|e| if let SyncEvent::Pair(a, b) = e { Some((*a, *b)) } else { None }).collect()
    }

    #[test]
    fn a_far_future_first_image_is_skewed_once_the_clocks_are_anchored() {
        let second = 1_000_000_000;
        let mut s = ApproximateSync::new(0.01, 5);
        let mut out = Vec::new();
        // The very first message: nothing to judge its stamp against yet.
        s.push_image(1_000_000 * second, 0, &mut out);
        for t in 10..14 {
            s.push_detections(t * second, t as u32, &mut out);
            s.push_image(t * second, t as u32, &mut out);
        }
        assert_eq!(pairs(&out), [(10, 10), (11, 11), (12, 12), (13, 13)], "{out:?}");
        for _ in 0..5 {
            s.push_image(20 * second, 20, &mut out);
        }
        assert!(out.contains(&SyncEvent::SkewedImage(0)), "given up by count as skewed: {out:?}");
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

    const S: i64 = 1_000_000_000;

    /// Frames at 10 Hz from `from` (seconds), image then its detections, as a camera and a detector send them.
    fn frames(s: &mut ApproximateSync<u32, u32>, from: i64, count: u32, out: &mut Vec<SyncEvent<u32, u32>>) {
        for k in 0..count {
            let t = from * S + k as i64 * S / 10;
            s.push_image(t, k, out);
            s.push_detections(t, 100 + k, out);
        }
    }

    #[test]
    fn a_far_future_image_costs_only_itself() {
        let mut s = ApproximateSync::new(0.05, 10);
        let mut out = Vec::new();
        frames(&mut s, 100, 3, &mut out);
        // An image from a publisher whose clock is 1000 s ahead, with no detections.
        s.push_image(1_100 * S, 99, &mut out);
        out.clear();
        frames(&mut s, 101, 3, &mut out);
        assert_eq!(pairs(&out), vec![(0, 100), (1, 101), (2, 102)], "{out:?}");
        assert!(!out.iter().any(|e| matches!(e, SyncEvent::UnmatchedDetections(_) | SyncEvent::UnmatchedImage(_))));
        // It goes once the queue has moved past it, counted as skewed.
        frames(&mut s, 102, 10, &mut out);
        assert!(out.contains(&SyncEvent::SkewedImage(99)));
        assert_eq!(s.len(), 0);
    }

    #[test]
    fn far_past_stamps_block_nothing() {
        let mut s = ApproximateSync::new(0.05, 10);
        let mut out = Vec::new();
        frames(&mut s, 100, 3, &mut out);
        s.push_image(S, 98, &mut out);
        s.push_detections(2 * S, 97, &mut out);
        out.clear();
        frames(&mut s, 101, 2, &mut out);
        assert_eq!(pairs(&out), vec![(0, 100), (1, 101)]);
        frames(&mut s, 102, 10, &mut out);
        assert!(out.contains(&SyncEvent::SkewedImage(98)) && out.contains(&SyncEvent::SkewedDetections(97)), "{out:?}");
        assert_eq!(s.len(), 0);
    }

    #[test]
    fn a_clock_jump_either_way_recovers_at_the_first_frame() {
        for jump_to in [10_000, 5] {
            let mut s = ApproximateSync::new(0.05, 10);
            let mut out = Vec::new();
            frames(&mut s, 1_000, 5, &mut out);
            out.clear();
            frames(&mut s, jump_to, 3, &mut out);
            assert_eq!(pairs(&out), vec![(0, 100), (1, 101), (2, 102)], "jump to {jump_to} s: {out:?}");
        }
    }

    #[test]
    fn a_frame_out_of_order_still_pairs() {
        let mut s = ApproximateSync::new(0.05, 10);
        let mut out = Vec::new();
        for k in [0, 1, 3, 2, 4] {
            s.push_detections(k * S, k as u32 + 100, &mut out);
            s.push_image(k * S, k as u32, &mut out);
        }
        let mut got = pairs(&out);
        got.sort();
        assert_eq!(got, vec![(0, 100), (1, 101), (2, 102), (3, 103), (4, 104)], "{out:?}");
    }

    #[test]
    fn queues_stay_bounded_under_a_flood_of_one_topic() {
        let mut s: ApproximateSync<u32, u32> = ApproximateSync::new(0.05, 10);
        let mut out = Vec::new();
        for k in 0..10_000u32 {
            s.push_image(k as i64 * S / 100 + if k % 2 == 0 { 0 } else { 500 * S }, k, &mut out);
            assert!(s.len() <= 10, "{} queued after {k}", s.len());
        }
    }
}
