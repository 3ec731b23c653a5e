//! How steady a track's poses are along a path with known truth (the track filter's bench): error
//! against the truth, frame-to-frame jitter beyond the truth's own motion, and lag.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::camera::wrap_angle;

/// One frame of a track: the object's azimuth (radians) and position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackFrame {
    pub azimuth: f64,
    pub position: Vector3<f64>,
}

/// An azimuth further than this from the truth counts as a wrong view (degrees).
pub const WRONG_VIEW_DEG: f64 = 45.0;
/// The largest lag searched (frames).
pub const MAX_LAG_FRAMES: usize = 5;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Steadiness {
    pub frames: usize,
    /// Frames with an answer.
    pub answered: usize,
    /// Mean |azimuth − truth| (degrees).
    pub azimuth_error_deg: f64,
    /// Share of answered frames whose azimuth is more than [`WRONG_VIEW_DEG`] off.
    pub wrong_view: f64,
    /// RMS over consecutive answered frames of the azimuth's step minus the truth's (degrees).
    pub azimuth_jitter_deg: f64,
    /// RMS distance to the true position (the position's units).
    pub position_error: f64,
    /// RMS over consecutive answered frames of |position step − true step|.
    pub position_jitter: f64,
}

/// How many frames (0..=[`MAX_LAG_FRAMES`]) `later` runs behind `reference`: the shift of
/// `reference` that its azimuths match best, by the median difference (a few wrong views do not
/// decide it). Measured against the raw answers, not the truth, it is the filter's own lag: an
/// estimator's bias along a turn would read as lag against the truth.
pub fn lag_frames(later: &[Option<TrackFrame>], reference: &[Option<TrackFrame>]) -> usize {
    let error = |s: usize| {
        let e: Vec<f64> = (s..later.len().min(reference.len()))
            .filter_map(|k| Some(wrap_angle(later[k]?.azimuth - reference[k - s]?.azimuth).abs()))
            .collect();
        crate::metrics::median(&e)
    };
    (0..=MAX_LAG_FRAMES).min_by(|&a, &b| error(a).total_cmp(&error(b))).unwrap_or(0)
}

/// One object along one path, without and with the track filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathRow {
    pub path: String,
    pub object: usize,
    pub raw: Steadiness,
    pub filtered: Steadiness,
    /// Frames the filtered answers run behind the raw ones ([`lag_frames`]).
    pub lag_frames: usize,
}

/// The rows as the bench prints them and `inn3d report` writes them (kind `steadiness`): a
/// title line, then a markdown table, raw → filtered in each cell.
pub fn format_path_table(rows: &[PathRow]) -> String {
    let mut out = String::from("Raw → filtered, per path and object\n");
    out += "| path | object | azimuth error (°) | wrong view (%) | azimuth jitter (°) | ratio | translation error (px) | translation jitter (px) | ratio | filter lag (frames) |\n";
    out += "|---|---|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        let (a, b) = (&r.raw, &r.filtered);
        let ratio = |x: f64, y: f64| x / y.max(1e-9);
        out += &format!(
            "| {} | {} | {:.1} → {:.1} | {:.1} → {:.1} | {:.2} → {:.2} | {:.1}× | {:.2} → {:.2} | {:.2} → {:.2} | {:.1}× | {} |\n",
            r.path,
            r.object,
            a.azimuth_error_deg,
            b.azimuth_error_deg,
            100.0 * a.wrong_view,
            100.0 * b.wrong_view,
            a.azimuth_jitter_deg,
            b.azimuth_jitter_deg,
            ratio(a.azimuth_jitter_deg, b.azimuth_jitter_deg),
            a.position_error,
            b.position_error,
            a.position_jitter,
            b.position_jitter,
            ratio(a.position_jitter, b.position_jitter),
            r.lag_frames
        );
    }
    out
}

/// Scores `estimate` (None: no answer that frame) against `truth`, frame by frame.
pub fn steadiness(estimate: &[Option<TrackFrame>], truth: &[TrackFrame]) -> Steadiness {
    let n = estimate.len().min(truth.len());
    let answered: Vec<usize> = (0..n).filter(|&k| estimate[k].is_some()).collect();
    let est = |k: usize| estimate[k].expect("answered");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let rms = |v: &[f64]| mean(&v.iter().map(|x| x * x).collect::<Vec<_>>()).sqrt();
    let azimuth_errors: Vec<f64> =
        answered.iter().map(|&k| wrap_angle(est(k).azimuth - truth[k].azimuth).abs().to_degrees()).collect();
    let steps: Vec<usize> = answered.windows(2).filter(|w| w[1] == w[0] + 1).map(|w| w[1]).collect();
    let azimuth_steps: Vec<f64> = steps
        .iter()
        .map(|&k| {
            let (e, t) = (est(k).azimuth - est(k - 1).azimuth, truth[k].azimuth - truth[k - 1].azimuth);
            wrap_angle(wrap_angle(e) - wrap_angle(t)).to_degrees()
        })
        .collect();
    let position_steps: Vec<f64> = steps
        .iter()
        .map(|&k| ((est(k).position - est(k - 1).position) - (truth[k].position - truth[k - 1].position)).norm())
        .collect();
    Steadiness {
        frames: n,
        answered: answered.len(),
        azimuth_error_deg: mean(&azimuth_errors),
        wrong_view: azimuth_errors.iter().filter(|&&e| e > WRONG_VIEW_DEG).count() as f64
            / azimuth_errors.len().max(1) as f64,
        azimuth_jitter_deg: rms(&azimuth_steps),
        position_error: rms(&answered
            .iter()
            .map(|&k| (est(k).position - truth[k].position).norm())
            .collect::<Vec<_>>()),
        position_jitter: rms(&position_steps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(azimuth: f64) -> TrackFrame {
        TrackFrame { azimuth, position: Vector3::new(azimuth, 0.0, 0.0) }
    }

    #[test]
    fn a_late_copy_shows_its_lag_and_a_flip_its_jitter() {
        let truth: Vec<TrackFrame> = (0..60).map(|k| frame(wrap_angle(0.1 * k as f64))).collect();
        let late: Vec<_> = (0..60).map(|k| Some(truth[k.max(2) - 2])).collect();
        let exact: Vec<_> = truth.iter().copied().map(Some).collect();
        assert_eq!(lag_frames(&late, &exact), 2);
        assert_eq!(lag_frames(&exact, &exact), 0);
        let s = steadiness(&exact, &truth);
        assert_eq!((s.azimuth_error_deg, s.azimuth_jitter_deg, s.wrong_view), (0.0, 0.0, 0.0));
        let mut flipped = exact.clone();
        flipped[30] = Some(frame(truth[30].azimuth + std::f64::consts::PI));
        flipped[40] = None;
        let s = steadiness(&flipped, &truth);
        assert_eq!(s.answered, 59);
        assert!((s.wrong_view - 1.0 / 59.0).abs() < 1e-12);
        assert!(s.azimuth_jitter_deg > 20.0, "{}", s.azimuth_jitter_deg);
    }
}
