//! Refinement after the interpreter: a few Levenberg–Marquardt steps of the perspective
//! projection (Eq. 2, 3) that fit `S = {alpha, R, T, 1/f}` to the 2D keypoints, started from the
//! interpreter's answer and pulled towards it.
//!
//! The two halves need each other (the paper's comparison with Zhou-perp): optimisation alone
//! finds a good pixel fit in the wrong viewpoint basin, the network alone gives the right basin
//! but not the pixel fit. Here the interpreter chooses the basin, a Gaussian prior around its
//! answer keeps the fit in it, each keypoint's residual is weighted by its heatmap score (a
//! keypoint the estimator cannot see barely moves the skeleton), and the parameters stay inside
//! the category's ranges, which the interpreter was trained on.

use nalgebra::{DVector, Matrix2xX};
use serde::{Deserialize, Serialize};

use crate::baseline::lm::{Anchor, Problem};
use crate::camera::SkeletonParams;
use crate::skeleton::{ParamRanges, Skeleton};

/// How the refinement runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    /// Levenberg–Marquardt steps at most.
    pub iterations: usize,
    /// Weight of the prior towards the interpreter's answer, in squared pixels per squared
    /// deviation: a parameter one deviation away costs as much as this many px² of error.
    pub prior_weight: f64,
    /// Deviations of the prior: the scale as a fraction of the interpreter's, the shape
    /// coefficients `a_k = alpha_k / alpha_0` absolute, the angles in radians, the translation in
    /// plane pixels, `1/f` as a fraction of the category's range of it.
    pub scale_sigma: f64,
    pub shape_sigma: f64,
    pub angle_sigma: f64,
    pub translation_sigma: f64,
    pub inv_focal_sigma: f64,
    /// Keep every parameter inside the category's ranges.
    pub bounded: bool,
}

impl Default for Refinement {
    /// Chosen on the Keypoint-5 chair train labels (`inn3d lift --refine`, see docs/results).
    fn default() -> Self {
        Refinement {
            iterations: 10,
            prior_weight: 4.0,
            scale_sigma: 0.15,
            shape_sigma: 0.3,
            angle_sigma: 10f64.to_radians(),
            translation_sigma: 10.0,
            inv_focal_sigma: 0.25,
            bounded: true,
        }
    }
}

impl Refinement {
    /// `start` fitted to `x` (2×N, plane pixels about the principal point), keypoint `i` weighted
    /// by `weights[i]` (heatmap scores clamped to [0, 1], or 1/0 for labelled/missing points),
    /// inside the skeleton's ranges.
    /// Never a worse objective than `start`'s; `start` itself when it cannot project.
    pub fn refine(
        &self,
        skeleton: &Skeleton,
        start: &SkeletonParams,
        x: &Matrix2xX<f64>,
        weights: &[f32],
    ) -> SkeletonParams {
        self.refine_within(skeleton, &skeleton.ranges, start, x, weights)
    }

    /// [`Refinement::refine`] inside `ranges` (model.json's `parameters.refinement_ranges`:
    /// where real objects were measured to go) instead of the skeleton's.
    pub fn refine_within(
        &self,
        skeleton: &Skeleton,
        ranges: &ParamRanges,
        start: &SkeletonParams,
        x: &Matrix2xX<f64>,
        weights: &[f32],
    ) -> SkeletonParams {
        let k = skeleton.num_bases();
        let mut problem = Problem::zhou(skeleton, x, 0.0);
        problem.weights = weights.iter().map(|w| w.clamp(0.0, 1.0) as f64).collect();
        problem.bounds = self.bounded.then(|| ranges.clone());
        // Entries whose range is a point (the roll of most categories) stay where they are.
        if ranges.roll[1] - ranges.roll[0] <= 0.0 {
            problem.fix(k + 2);
        }
        let inv_focal_range = 1.0 / ranges.focal[0] - 1.0 / ranges.focal[1];
        let scale = start.alpha[0].abs().max(1e-6);
        let mut sigma = DVector::from_element(k + 7, 1.0);
        sigma[0] = self.scale_sigma * scale;
        for j in 1..k {
            sigma[j] = self.shape_sigma * scale;
        }
        for j in 0..3 {
            sigma[k + j] = self.angle_sigma;
            sigma[k + 3 + j] = self.translation_sigma;
        }
        sigma[k + 6] = (self.inv_focal_sigma * inv_focal_range).max(1e-9);
        let w = self.prior_weight.sqrt().max(1e-9);
        problem.anchor = Some(Anchor { centre: start.to_angle_vector(), sigma: sigma / w });
        problem.solve(start.clone(), self.iterations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::project;
    use crate::synth::{Generator, SynthConfig};

    #[test]
    fn refinement_lowers_the_reprojection_error_and_stays_in_range() {
        let chair = Skeleton::builtin("chair").unwrap();
        let generator = Generator::new(chair.clone(), SynthConfig::default(), 3).unwrap();
        let refinement = Refinement::default();
        for i in 0..20 {
            let truth = generator.sample(i).unwrap().params;
            let x = project(&chair, &truth).unwrap();
            // The interpreter's answer, a little off: shape, 8° of azimuth, 4 px of translation.
            let mut start = truth.clone();
            start.alpha[1] += 0.2 * start.alpha[0];
            start.angles.azimuth += 8f64.to_radians();
            start.translation.x += 4.0;
            let before = (project(&chair, &start).unwrap() - &x).norm();
            let refined = refinement.refine(&chair, &start, &x, &[1.0; 10]);
            let after = (project(&chair, &refined).unwrap() - &x).norm();
            assert!(after < 0.5 * before, "sample {i}: {before} -> {after}");
            let r = &chair.ranges;
            assert!(refined.alpha[0] >= r.scale[0] && refined.alpha[0] <= r.scale[1]);
            for (j, range) in r.shape.iter().enumerate() {
                let a = refined.alpha[j + 1] / refined.alpha[0];
                assert!(a >= range[0] - 1e-9 && a <= range[1] + 1e-9, "a_{} = {a}", j + 1);
            }
            assert!(1.0 / refined.inv_focal >= r.focal[0] - 1e-6 && 1.0 / refined.inv_focal <= r.focal[1] + 1e-6);
            assert_eq!(refined.angles.roll, start.angles.roll);
        }
    }

    #[test]
    fn a_keypoint_of_weight_zero_does_not_pull() {
        let chair = Skeleton::builtin("chair").unwrap();
        let truth = Generator::new(chair.clone(), SynthConfig::default(), 5).unwrap().sample(0).unwrap().params;
        let mut x = project(&chair, &truth).unwrap();
        x[(0, 9)] += 80.0;
        let mut weights = [1.0f32; 10];
        weights[9] = 0.0;
        let refined = Refinement::default().refine(&chair, &truth, &x, &weights);
        let moved = (project(&chair, &refined).unwrap() - project(&chair, &truth).unwrap()).norm();
        assert!(moved < 1e-6, "the skeleton moved {moved} px for a keypoint of weight 0");
    }
}
