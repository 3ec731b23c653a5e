//! Class-wise greedy non-maximum suppression: best first, a box is dropped when it overlaps a
//! kept box of its class by more than the IoU threshold. Written by hand: the crates that do it
//! come with tensor libraries we do not use at serving time.

use super::decode::Candidate;

/// Intersection over union of two corner boxes (0 for empty ones).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |c: &[f32; 4]| (c[2] - c[0]).max(0.0) * (c[3] - c[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// The candidates that survive, best first, at most `max`.
pub fn non_maximum_suppression(mut candidates: Vec<Candidate>, iou_threshold: f64, max: usize) -> Vec<Candidate> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in candidates {
        if kept.len() >= max {
            break;
        }
        let suppressed = kept.iter().any(|k| k.class == c.class && iou(&k.corners, &c.corners) as f64 > iou_threshold);
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(class: usize, score: f32, corners: [f32; 4]) -> Candidate {
        Candidate { class, score, corners }
    }

    #[test]
    fn overlapping_boxes_of_one_class_keep_the_best_and_other_classes_stay() {
        let kept = non_maximum_suppression(
            vec![
                c(0, 0.6, [0.0, 0.0, 10.0, 10.0]),
                c(0, 0.9, [1.0, 1.0, 11.0, 11.0]),
                c(1, 0.5, [1.0, 1.0, 11.0, 11.0]),
                c(0, 0.4, [50.0, 50.0, 60.0, 60.0]),
            ],
            0.5,
            10,
        );
        let scores: Vec<f32> = kept.iter().map(|k| k.score).collect();
        assert_eq!(scores, [0.9, 0.5, 0.4]);
        assert_eq!(non_maximum_suppression(kept, 0.5, 2).len(), 2);
    }

    #[test]
    fn iou_of_disjoint_identical_and_empty_boxes() {
        let a = [0.0, 0.0, 2.0, 2.0];
        assert_eq!(iou(&a, &[3.0, 3.0, 4.0, 4.0]), 0.0);
        assert!((iou(&a, &a) - 1.0).abs() < 1e-6);
        assert!((iou(&a, &[1.0, 0.0, 3.0, 2.0]) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(iou(&[0.0; 4], &[0.0; 4]), 0.0);
    }
}
