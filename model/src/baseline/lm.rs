//! Levenberg–Marquardt refinement of all parameters under the perspective model (Eq. 2, 3).
//!
//! Written here rather than taken from the `levenberg-marquardt` crate: that crate pins an older
//! nalgebra (0.34, a second copy beside our 0.35) and has no bounds, and we need `1/f ≥ 0` and,
//! for the refinement after the interpreter, the category's parameter ranges. The linear algebra
//! (normal equations, Cholesky) is nalgebra's.
//!
//! One solver serves both callers: Zhou-perp ([`refine`]: every keypoint weighs the same, a ridge
//! prior on the shape coefficients) and [`crate::refine`] (keypoints weighted by their heatmap
//! scores, a prior towards the interpreter's answer, the ranges as bounds), through [`Problem`].

use nalgebra::{DMatrix, DVector, Matrix2xX};

use super::weak_perspective::ShapePrior;
use crate::camera::{SkeletonParams, angle_distance, num_angle_params, project, projection_jacobian_angles};
use crate::error::Result;
use crate::skeleton::{ParamRanges, Skeleton};

/// RMS distance between `project(params)` and `x`, in pixels; infinite if it cannot project.
pub fn reprojection_rmse(skeleton: &Skeleton, x: &Matrix2xX<f64>, params: &SkeletonParams) -> Result<f64> {
    params.check_finite()?;
    Ok(match project(skeleton, params) {
        Ok(p) => ((p - x).norm_squared() / x.ncols() as f64).sqrt(),
        Err(_) => f64::INFINITY,
    })
}

/// The refinement's objective: squared reprojection error plus the shape prior.
pub fn objective(skeleton: &Skeleton, x: &Matrix2xX<f64>, p: &SkeletonParams, shape_prior: f64) -> f64 {
    Problem::zhou(skeleton, x, shape_prior).cost(p)
}

/// Refines `start` for at most `iterations` LM steps; never returns a worse fit than `start`.
pub fn refine(
    skeleton: &Skeleton,
    x: &Matrix2xX<f64>,
    start: SkeletonParams,
    iterations: usize,
    shape_prior: f64,
) -> Result<SkeletonParams> {
    Ok(Problem::zhou(skeleton, x, shape_prior).solve(start, iterations))
}

/// A Gaussian prior on every free parameter of the angle layout, centred on `centre`:
/// the residual `(v_j − centre_j) / sigma_j` per free entry (angles on the circle).
#[derive(Debug, Clone)]
pub struct Anchor {
    /// `[alpha | elevation, azimuth, roll | T | 1/f]`.
    pub centre: DVector<f64>,
    /// Deviation per entry, same layout; each must be positive where the entry is free.
    pub sigma: DVector<f64>,
}

/// The weighted least-squares problem LM solves over `[alpha | elevation, azimuth, roll | T | 1/f]`.
pub struct Problem<'a> {
    pub skeleton: &'a Skeleton,
    /// Target keypoints (2×N, input pixels about the principal point).
    pub x: &'a Matrix2xX<f64>,
    /// Per keypoint, the weight of its two residuals (a weight of 0 leaves it out).
    pub weights: Vec<f64>,
    shape_prior: ShapePrior,
    pub anchor: Option<Anchor>,
    /// The parameters are kept inside these ranges (else only `1/f ≥ 0`).
    pub bounds: Option<ParamRanges>,
    /// Which entries of the angle layout move.
    free: Vec<usize>,
}

impl<'a> Problem<'a> {
    /// Zhou-perp's problem: unit weights, the ridge prior, only `1/f ≥ 0`, all free but `T_z`.
    pub fn zhou(skeleton: &'a Skeleton, x: &'a Matrix2xX<f64>, shape_prior: f64) -> Problem<'a> {
        let tz = skeleton.num_bases() + 5;
        Problem {
            skeleton,
            x,
            weights: vec![1.0; skeleton.num_keypoints()],
            shape_prior: ShapePrior::new(skeleton, shape_prior),
            anchor: None,
            bounds: None,
            free: (0..num_angle_params(skeleton.num_bases())).filter(|&c| c != tz).collect(),
        }
    }

    /// Holds entry `column` of the angle layout where it starts.
    pub fn fix(&mut self, column: usize) {
        self.free.retain(|&c| c != column);
    }

    /// The residuals at `p` whose projection is `proj`: reprojection (2N, weighted), the shape
    /// prior (K − 1 when it weighs) and the anchor (one per free entry when there is one).
    fn residuals(&self, p: &SkeletonParams, proj: &Matrix2xX<f64>) -> [DVector<f64>; 3] {
        let k = self.skeleton.num_bases();
        let reprojection = DVector::from_iterator(
            proj.len(),
            proj.iter().zip(self.x.iter()).enumerate().map(|(row, (u, x))| self.weights[row / 2].sqrt() * (u - x)),
        );
        let w = self.shape_prior.weight.sqrt();
        let prior = if self.shape_prior.weight > 0.0 {
            // √λ·(alpha_k − alpha_0·m_k), k ≥ 1.
            DVector::from_iterator(
                k - 1,
                self.shape_prior.centre.iter().enumerate().map(|(j, m)| w * (p.alpha[j + 1] - p.alpha[0] * m)),
            )
        } else {
            DVector::zeros(0)
        };
        let anchor = match &self.anchor {
            Some(a) => {
                let v = p.to_angle_vector();
                DVector::from_iterator(
                    self.free.len(),
                    self.free.iter().map(|&c| anchor_offset(k, c, v[c], a.centre[c]) / a.sigma[c]),
                )
            }
            None => DVector::zeros(0),
        };
        [reprojection, prior, anchor]
    }

    /// The residual vector and its Jacobian over the free entries; `None` when it cannot project.
    fn linearise(&self, p: &SkeletonParams) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let (proj, jac_all) = projection_jacobian_angles(self.skeleton, p).ok()?;
        let [reprojection, prior, anchor] = self.residuals(p, &proj);
        let rows = reprojection.len() + prior.len() + anchor.len();
        let mut r = DVector::zeros(rows);
        r.rows_mut(0, reprojection.len()).copy_from(&reprojection);
        r.rows_mut(reprojection.len(), prior.len()).copy_from(&prior);
        r.rows_mut(reprojection.len() + prior.len(), anchor.len()).copy_from(&anchor);
        let mut jac = DMatrix::zeros(rows, self.free.len());
        for row in 0..reprojection.len() {
            let w = self.weights[row / 2].sqrt();
            for (c, &col) in self.free.iter().enumerate() {
                jac[(row, c)] = w * jac_all[(row, col)];
            }
        }
        let w = self.shape_prior.weight.sqrt();
        for (j, m) in self.shape_prior.centre.iter().enumerate().take(prior.len()) {
            for (c, &col) in self.free.iter().enumerate() {
                jac[(reprojection.len() + j, c)] = match col {
                    0 => -w * m,
                    col if col == j + 1 => w,
                    _ => 0.0,
                };
            }
        }
        if let Some(a) = &self.anchor {
            for (c, &col) in self.free.iter().enumerate() {
                jac[(reprojection.len() + prior.len() + c, c)] = 1.0 / a.sigma[col];
            }
        }
        Some((r, jac))
    }

    /// Sum of squared residuals; infinite when the skeleton cannot be projected.
    pub fn cost(&self, p: &SkeletonParams) -> f64 {
        match project(self.skeleton, p) {
            Ok(proj) => self.residuals(p, &proj).iter().map(|r| r.norm_squared()).sum(),
            Err(_) => f64::INFINITY,
        }
    }

    /// `v` moved into the bounds: `1/f ≥ 0` always; with `bounds`, every range (the shape
    /// coefficients as `alpha_k / alpha_0`, angles on the circle nearest the range).
    fn clamp(&self, v: &mut DVector<f64>) {
        let k = self.skeleton.num_bases();
        v[k + 6] = v[k + 6].max(0.0);
        let Some(b) = &self.bounds else { return };
        v[0] = v[0].clamp(b.scale[0], b.scale[1]);
        for (j, r) in b.shape.iter().enumerate() {
            v[j + 1] = v[j + 1].clamp(v[0] * r[0], v[0] * r[1]);
        }
        for (i, r) in [b.elevation, b.azimuth, b.roll].iter().enumerate() {
            v[k + i] = clamp_angle(v[k + i], *r);
        }
        for (i, r) in b.translation.iter().enumerate() {
            v[k + 3 + i] = v[k + 3 + i].clamp(r[0], r[1]);
        }
        v[k + 6] = v[k + 6].clamp(1.0 / b.focal[1], 1.0 / b.focal[0]);
    }

    /// At most `iterations` LM steps from `start`; never a worse cost than `start`'s.
    pub fn solve(&self, start: SkeletonParams, iterations: usize) -> SkeletonParams {
        let k = self.skeleton.num_bases();
        let mut p = start;
        let mut current = self.cost(&p);
        let mut lambda = 1e-3;
        for _ in 0..iterations {
            let Some((r, jac)) = self.linearise(&p) else { break };
            let jtj = jac.transpose() * &jac;
            let jtr = jac.transpose() * r;
            let mut improved = false;
            for _ in 0..10 {
                let mut a = jtj.clone();
                for d in 0..a.nrows() {
                    a[(d, d)] += lambda * jtj[(d, d)].max(1e-12);
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let step = chol.solve(&(-&jtr));
                if step.iter().any(|s| !s.is_finite()) {
                    // Residuals beyond f64 (labels of 1e300 px) linearise to NaN: no step is
                    // better than `p`, and clamping NaN against NaN bounds would panic.
                    break;
                }
                let mut v = p.to_angle_vector();
                for (i, &c) in self.free.iter().enumerate() {
                    v[c] += step[i];
                }
                self.clamp(&mut v);
                let candidate = SkeletonParams::from_angle_vector(k, v.as_slice());
                let c = self.cost(&candidate);
                if c < current {
                    let relative = (current - c) / current.max(1e-300);
                    p = candidate;
                    current = c;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = relative > 1e-15;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved {
                break;
            }
        }
        p
    }
}

/// `value − centre` for entry `column`, the shorter way round the circle for the three angles.
fn anchor_offset(num_bases: usize, column: usize, value: f64, centre: f64) -> f64 {
    if (num_bases..num_bases + 3).contains(&column) {
        let d = angle_distance(value, centre);
        if (value - centre).rem_euclid(std::f64::consts::TAU) <= std::f64::consts::PI { d } else { -d }
    } else {
        value - centre
    }
}

/// `angle` inside `range` on the circle: unchanged for a range of a full turn, else the
/// representative nearest the range's centre, clamped to it.
fn clamp_angle(angle: f64, range: [f64; 2]) -> f64 {
    use std::f64::consts::{PI, TAU};
    if range[1] - range[0] >= TAU - 1e-9 {
        return angle;
    }
    let centre = (range[0] + range[1]) / 2.0;
    let near = centre + (angle - centre + PI).rem_euclid(TAU) - PI;
    near.clamp(range[0], range[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_clamp_on_the_circle() {
        let range = [std::f64::consts::PI, std::f64::consts::PI + 0.5];
        // −π + 0.1 is π + 0.1 on the circle: inside.
        assert!((clamp_angle(-std::f64::consts::PI + 0.1, range) - (std::f64::consts::PI + 0.1)).abs() < 1e-12);
        assert_eq!(clamp_angle(3.0, range), std::f64::consts::PI);
        assert_eq!(clamp_angle(1.0, [0.0, std::f64::consts::TAU]), 1.0);
        assert!((anchor_offset(0, 1, -3.1, 3.1) - (std::f64::consts::TAU - 6.2)).abs() < 1e-12);
    }
}
