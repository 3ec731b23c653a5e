//! Levenberg–Marquardt refinement of all parameters under the perspective model (Eq. 2, 3).
//!
//! Written here rather than taken from the `levenberg-marquardt` crate: that crate pins an older
//! nalgebra (0.34, a second copy beside our 0.35) and has no bounds, and we need `1/f ≥ 0`. The
//! linear algebra (normal equations, Cholesky) is nalgebra's.

use nalgebra::{DMatrix, DVector, Matrix2xX};

use super::weak_perspective::ShapePrior;
use crate::camera::{SkeletonParams, num_angle_params, project, projection_jacobian_angles};
use crate::error::Result;
use crate::skeleton::Skeleton;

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
    cost(skeleton, x, p, &ShapePrior::new(skeleton, shape_prior))
}

/// Which entries of the angle-layout vector move: all but the z translation.
fn free_columns(num_bases: usize) -> Vec<usize> {
    let tz = num_bases + 5;
    (0..num_angle_params(num_bases)).filter(|&c| c != tz).collect()
}

/// Residuals of the ridge prior, `√λ·(alpha_k − alpha_0·m_k)` for k ≥ 1.
fn prior_residuals(prior: &ShapePrior, p: &SkeletonParams) -> DVector<f64> {
    let w = prior.weight.sqrt();
    DVector::from_iterator(
        prior.centre.len(),
        prior.centre.iter().enumerate().map(|(j, m)| w * (p.alpha[j + 1] - p.alpha[0] * m)),
    )
}

fn cost(skeleton: &Skeleton, x: &Matrix2xX<f64>, p: &SkeletonParams, prior: &ShapePrior) -> f64 {
    match project(skeleton, p) {
        Ok(proj) => (proj - x).norm_squared() + prior_residuals(prior, p).norm_squared(),
        Err(_) => f64::INFINITY,
    }
}

/// Refines `start` for at most `iterations` LM steps; never returns a worse fit than `start`.
pub fn refine(
    skeleton: &Skeleton,
    x: &Matrix2xX<f64>,
    start: SkeletonParams,
    iterations: usize,
    shape_prior: f64,
) -> Result<SkeletonParams> {
    let k = skeleton.num_bases();
    let prior = ShapePrior::new(skeleton, shape_prior);
    let n2 = 2 * skeleton.num_keypoints();
    let free = free_columns(k);
    let inv_focal_col = free.iter().position(|&c| c == k + 6).expect("1/f is free");
    let mut p = start;
    let mut current = cost(skeleton, x, &p, &prior);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let Ok((proj, jac_all)) = projection_jacobian_angles(skeleton, &p) else { break };
        // Rows: the 2N reprojection residuals, then the K−1 prior residuals (∂/∂alpha only).
        let w = prior.weight.sqrt();
        let jac = DMatrix::from_fn(n2 + k - 1, free.len(), |r, c| {
            let col = free[c];
            if r < n2 {
                jac_all[(r, col)]
            } else if col == r - n2 + 1 {
                w
            } else if col == 0 {
                -w * prior.centre[r - n2]
            } else {
                0.0
            }
        });
        let mut r = DVector::zeros(n2 + k - 1);
        r.rows_mut(0, n2).copy_from_slice((proj - x).as_slice());
        r.rows_mut(n2, k - 1).copy_from(&prior_residuals(&prior, &p));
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
            let mut v = p.to_angle_vector();
            for (i, &c) in free.iter().enumerate() {
                v[c] += step[i];
            }
            v[free[inv_focal_col]] = v[free[inv_focal_col]].max(0.0);
            let candidate = SkeletonParams::from_angle_vector(k, v.as_slice());
            let c = cost(skeleton, x, &candidate, &prior);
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
    Ok(p)
}
