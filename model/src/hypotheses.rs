//! Several view hypotheses per object: the interpreter's answer and its azimuth turned by 90°,
//! 180° and 270°, and its mirror (azimuth negated). Each is fitted with a few Levenberg–Marquardt
//! steps to the heatmaps themselves, and the one whose projection the heatmaps support best is
//! kept; its lead over the runner-up is the view's confidence.
//!
//! Fitting to the heatmaps, not only to their argmax points: about each projected keypoint, every
//! cell is weighted by its value and by a Gaussian window around the projection. The weighted
//! centroid is the point the keypoint is pulled to, and the window's mean value is that
//! keypoint's weight. Two rounds re-centre the windows after the first fit, as mean shift does.
//! Without the window a keypoint would be pulled to the centroid of the whole heatmap, between
//! the modes of an ambiguous one.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::Matrix2xX;

use crate::camera::{SkeletonParams, wrap_angle};
use crate::camera::{about_centre, project_shape};
use crate::heatmap::HeatmapGeometry;
use crate::refine::Refinement;
use crate::skeleton::{ParamRanges, Skeleton};

/// How the hypotheses are fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypotheses {
    /// Re-centred windows per hypothesis.
    pub rounds: usize,
    /// Levenberg–Marquardt steps per round.
    pub iterations: usize,
    /// The window's standard deviation, in heatmap cells.
    pub window_cells: f64,
}

impl Default for Hypotheses {
    fn default() -> Self {
        Hypotheses { rounds: 2, iterations: 5, window_cells: 2.0 }
    }
}

/// The view kept, and by how much.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewChoice {
    pub params: SkeletonParams,
    /// Which alternative it came from: 0 the interpreter's, 1–3 turned by 90°·i, 4 mirrored.
    pub hypothesis: usize,
    /// Its heatmap support (mean value at the projected keypoints) minus the runner-up's.
    pub margin: f64,
}

/// The heatmaps of one object and how to read them.
pub struct HeatmapEvidence<'a> {
    /// `[K, h, w]`.
    pub heatmaps: &'a [f32],
    pub geometry: &'a HeatmapGeometry,
    /// The crop's principal point (plane pixels), about which the projection is centred.
    pub principal_point: [f64; 2],
}

impl HeatmapEvidence<'_> {
    fn map(&self, k: usize) -> &[f32] {
        &self.heatmaps[k * self.geometry.cells()..][..self.geometry.cells()]
    }

    /// The heatmap of keypoint `k` at plane position `p`, bilinear; 0 outside.
    fn value_at(&self, k: usize, p: [f64; 2]) -> f64 {
        let [sx, sy] = self.geometry.cell_size();
        let (x, y) = (p[0] / sx - 0.5, p[1] / sy - 0.5);
        let (w, h) = (self.geometry.width as f64, self.geometry.height as f64);
        if !(x >= 0.0 && y >= 0.0 && x <= w - 1.0 && y <= h - 1.0) {
            return 0.0;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.geometry.width - 1), (y0 + 1).min(self.geometry.height - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let m = self.map(k);
        let at = |c: usize, r: usize| m[r * self.geometry.width + c] as f64;
        (1.0 - fy) * ((1.0 - fx) * at(x0, y0) + fx * at(x1, y0)) + fy * ((1.0 - fx) * at(x0, y1) + fx * at(x1, y1))
    }

    /// Mean heatmap value at the projected keypoints (plane pixels): how well they are supported.
    fn support(&self, projected: &Matrix2xX<f64>) -> f64 {
        let k = projected.ncols();
        (0..k).map(|i| self.value_at(i, [projected[(0, i)], projected[(1, i)]])).sum::<f64>() / k.max(1) as f64
    }

    /// Per keypoint, the value- and window-weighted centroid of its heatmap about `projected`
    /// (plane pixels) and the window's mean value (its weight).
    fn pulled_towards(&self, projected: &Matrix2xX<f64>, window_cells: f64) -> (Matrix2xX<f64>, Vec<f32>) {
        let k = projected.ncols();
        let [sx, sy] = self.geometry.cell_size();
        let mut targets = projected.clone();
        let mut weights = vec![0.0f32; k];
        let two_s2 = 2.0 * window_cells * window_cells;
        // Cells beyond three deviations of the window weigh less than 1 % and are skipped.
        let reach = 3.0 * window_cells;
        let span = |centre: f64, cells: usize| {
            let lo = (centre - reach).floor().max(0.0) as usize;
            let hi = ((centre + reach).ceil().max(-1.0) as usize).min(cells.saturating_sub(1));
            lo..=hi
        };
        for i in 0..k {
            let (px, py) = (projected[(0, i)] / sx - 0.5, projected[(1, i)] / sy - 0.5);
            let (mut sum, mut wsum, mut cx, mut cy) = (0.0, 0.0, 0.0, 0.0);
            let map = self.map(i);
            for row in span(py, self.geometry.height) {
                for col in span(px, self.geometry.width) {
                    let (c, r) = (col as f64, row as f64);
                    let window = (-((c - px).powi(2) + (r - py).powi(2)) / two_s2).exp();
                    let w = window * map[row * self.geometry.width + col].max(0.0) as f64;
                    sum += w;
                    wsum += window;
                    cx += w * c;
                    cy += w * r;
                }
            }
            if sum > 1e-9 {
                targets[(0, i)] = (cx / sum + 0.5) * sx;
                targets[(1, i)] = (cy / sum + 0.5) * sy;
                weights[i] = (sum / wsum.max(1e-9)) as f32;
            }
        }
        (targets, weights)
    }
}

/// The interpreter's answer and its four alternatives.
fn alternatives(start: &SkeletonParams) -> [SkeletonParams; 5] {
    let turned = |by: f64| {
        let mut p = start.clone();
        p.angles.azimuth = wrap_angle(p.angles.azimuth + by);
        p
    };
    let mut mirrored = start.clone();
    mirrored.angles.azimuth = wrap_angle(-start.angles.azimuth);
    [start.clone(), turned(FRAC_PI_2), turned(PI), turned(3.0 * FRAC_PI_2), mirrored]
}

impl Hypotheses {
    /// The best-supported of the fitted hypotheses about `start` (inside `ranges`).
    pub fn choose(
        &self,
        skeleton: &Skeleton,
        ranges: &ParamRanges,
        start: &SkeletonParams,
        evidence: &HeatmapEvidence<'_>,
    ) -> ViewChoice {
        let refinement = Refinement { iterations: self.iterations, ..Refinement::default() };
        let mut fitted: Vec<(f64, SkeletonParams)> = alternatives(start)
            .into_iter()
            .map(|mut p| {
                for _ in 0..self.rounds {
                    let Some(projected) = projected(skeleton, &p, evidence) else { break };
                    let (targets, weights) = evidence.pulled_towards(&projected, self.window_cells);
                    let about = about_centre(&targets, evidence.principal_point);
                    p = refinement.refine_within(skeleton, ranges, &p, &about, &weights);
                }
                let support = projected(skeleton, &p, evidence).map_or(f64::NEG_INFINITY, |x| evidence.support(&x));
                (support, p)
            })
            .collect();
        let order = {
            let mut o: Vec<usize> = (0..fitted.len()).collect();
            o.sort_by(|&a, &b| fitted[b].0.total_cmp(&fitted[a].0));
            o
        };
        let (best, second) = (order[0], order.get(1).copied().unwrap_or(order[0]));
        let margin = fitted[best].0 - fitted[second].0;
        ViewChoice { params: fitted.swap_remove(best).1, hypothesis: best, margin }
    }
}

/// The skeleton of `p` projected into the plane; `None` when it cannot be (behind the camera).
fn projected(skeleton: &Skeleton, p: &SkeletonParams, evidence: &HeatmapEvidence<'_>) -> Option<Matrix2xX<f64>> {
    let shape = skeleton.shape(p.alpha.as_slice()).ok()?;
    project_shape(&shape, p, evidence.principal_point).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::azimuth_error_deg;
    use crate::synth::{Generator, SynthConfig};

    #[test]
    fn an_answer_turned_by_180_degrees_is_turned_back_by_the_heatmaps() {
        let chair = Skeleton::builtin("chair").unwrap();
        let generator = Generator::new(chair.clone(), SynthConfig::default(), 21).unwrap();
        let geometry = generator.geometry();
        let [w, h] = geometry.input_size;
        let centre = [w as f64 / 2.0, h as f64 / 2.0];
        let (mut kept, mut right) = (0, 0);
        for i in 0..20 {
            let sample = generator.sample(i).unwrap();
            let mut turned = sample.params.clone();
            turned.angles.azimuth = wrap_angle(turned.angles.azimuth + PI);
            let evidence = HeatmapEvidence { heatmaps: &sample.heatmaps, geometry: &geometry, principal_point: centre };
            let choice = Hypotheses::default().choose(&chair, &chair.ranges, &turned, &evidence);
            kept += usize::from(choice.hypothesis == 2);
            let error = azimuth_error_deg(choice.params.angles.azimuth, sample.params.angles.azimuth);
            right += usize::from(error <= 30.0);
            assert!(choice.margin >= 0.0);
        }
        assert!(right >= 18, "{right} of 20 turned answers came back within 30° ({kept} by the 180° hypothesis)");
    }
}
