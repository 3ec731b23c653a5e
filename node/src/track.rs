//! Track ids across frames, so a marker's (ns, id) and a /tf child frame keep naming the same
//! object while it stays in view: each detection box is matched greedily, highest IoU first, to
//! the box a track had in its last frame; unmatched boxes start new tracks; a track not seen for
//! `timeout` seconds of header time is dropped. Detectors' own ids are not relied on: many
//! publish none, or a new one per frame.

use inn3d_model::crop::BoxXywh;

#[derive(Debug, Clone)]
struct Track {
    id: u32,
    class_id: String,
    bbox: BoxXywh,
    last_seen: f64,
}

#[derive(Debug, Clone)]
pub struct Tracker {
    tracks: Vec<Track>,
    next_id: u32,
    min_iou: f64,
    timeout: f64,
    last_stamp: Option<f64>,
}

impl Tracker {
    pub fn new(min_iou: f64, timeout: f64) -> Self {
        Self { tracks: Vec::new(), next_id: 0, min_iou, timeout, last_stamp: None }
    }

    /// New matching limits (a runtime parameter change); the tracks stay.
    pub fn set_limits(&mut self, min_iou: f64, timeout: f64) {
        (self.min_iou, self.timeout) = (min_iou, timeout);
    }

    /// The track id of each `(class_id, box)` of the frame stamped `stamp` (seconds).
    pub fn assign(&mut self, stamp: f64, objects: &[(&str, BoxXywh)]) -> Vec<u32> {
        // Time going backwards (a bag played again, a restarted camera): start over.
        if self.last_stamp.is_some_and(|last| stamp < last - self.timeout) {
            self.tracks.clear();
        }
        self.last_stamp = Some(stamp);
        self.tracks.retain(|t| stamp - t.last_seen <= self.timeout);

        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (d, (class_id, bbox)) in objects.iter().enumerate() {
            for (t, track) in self.tracks.iter().enumerate() {
                let iou = iou(bbox, &track.bbox);
                if track.class_id == *class_id && iou >= self.min_iou {
                    pairs.push((iou, d, t));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut ids: Vec<Option<u32>> = vec![None; objects.len()];
        let mut taken = vec![false; self.tracks.len()];
        for (_, d, t) in pairs {
            if ids[d].is_none() && !taken[t] {
                ids[d] = Some(self.tracks[t].id);
                taken[t] = true;
                self.tracks[t].bbox = objects[d].1;
                self.tracks[t].last_seen = stamp;
            }
        }
        ids.iter()
            .zip(objects)
            .map(|(id, (class_id, bbox))| {
                id.unwrap_or_else(|| {
                    let id = self.next_id;
                    self.next_id = self.next_id.wrapping_add(1);
                    self.tracks.push(Track { id, class_id: class_id.to_string(), bbox: *bbox, last_seen: stamp });
                    id
                })
            })
            .collect()
    }
}

fn iou(a: &BoxXywh, b: &BoxXywh) -> f64 {
    let overlap = |ca: f64, sa: f64, cb: f64, sb: f64| {
        ((ca + sa / 2.0).min(cb + sb / 2.0) - (ca - sa / 2.0).max(cb - sb / 2.0)).max(0.0)
    };
    let inter = overlap(a.cx, a.width, b.cx, b.width) * overlap(a.cy, a.height, b.cy, b.height);
    let union = a.width * a.height + b.width * b.height - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64, y: f64) -> BoxXywh {
        BoxXywh { cx: x, cy: y, width: 100.0, height: 100.0 }
    }

    #[test]
    fn moving_objects_keep_their_ids_and_new_or_stale_ones_get_new_ids() {
        let mut t = Tracker::new(0.3, 1.0);
        assert_eq!(t.assign(0.0, &[("chair", b(0.0, 0.0)), ("chair", b(300.0, 0.0))]), vec![0, 1]);
        // Both moved a little and came in the other order; a third appeared.
        let ids = t.assign(0.1, &[("chair", b(310.0, 5.0)), ("chair", b(10.0, 0.0)), ("chair", b(600.0, 0.0))]);
        assert_eq!(ids, vec![1, 0, 2]);
        // Another class at the same place is another object.
        assert_eq!(t.assign(0.2, &[("sofa", b(10.0, 0.0))]), vec![3]);
        // Unseen for longer than the timeout: a new track.
        assert_eq!(t.assign(5.0, &[("chair", b(10.0, 0.0))]), vec![4]);
        // Time jumped back: tracks start over, ids keep counting.
        assert_eq!(t.assign(0.0, &[("chair", b(10.0, 0.0))]), vec![5]);
    }

    #[test]
    fn iou_of_disjoint_nested_and_degenerate_boxes() {
        assert_eq!(iou(&b(0.0, 0.0), &b(200.0, 0.0)), 0.0);
        assert!((iou(&b(0.0, 0.0), &b(50.0, 0.0)) - 1.0 / 3.0).abs() < 1e-12);
        let empty = BoxXywh { cx: 0.0, cy: 0.0, width: 0.0, height: 0.0 };
        assert_eq!(iou(&empty, &empty), 0.0);
    }
}
