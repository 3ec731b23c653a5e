//! The optimisation baseline the paper compares with ("Zhou-perp", Evaluation section): keypoints
//! by argmax of the heatmaps, an initial guess of shape and viewpoint under weak perspective, then
//! refinement of all parameters under the perspective model of Eq. 3.
//!
//! The weak-perspective initialisation is the alternating scheme of Pavlakos et al. 2017
//! (`PoseFromKpts_WP`) rather than Zhou et al. 2015's convex relaxation: alternate an orthogonal
//! Procrustes step for the rotation with a linear least-squares step for `alpha`, from several
//! starting azimuths. The refinement is Levenberg–Marquardt on the reprojection error
//! ([`lm`]). The z translation stays 0: with `1/f` and the scale free it is not identifiable
//! (the original generator fixes it at 0 too).

pub mod lm;
mod weak_perspective;

use nalgebra::{Matrix2xX, Matrix3xX};
use serde::{Deserialize, Serialize};

use crate::camera::SkeletonParams;
use crate::error::{ModelError, Result};
use crate::heatmap::{self, HeatmapGeometry};
use crate::skeleton::Skeleton;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineConfig {
    /// Starting azimuths of the weak-perspective alternation, evenly spread over the circle.
    pub restarts: usize,
    /// Starting elevations, evenly spread over the category's elevation range (each with every azimuth).
    pub elevation_starts: usize,
    /// Alternation steps per start.
    pub alternations: usize,
    /// Weak-perspective solutions (distinct rotations) refined under perspective.
    pub candidates: usize,
    /// Levenberg–Marquardt iterations per candidate; 0 stops at the weak-perspective solution.
    pub lm_iterations: usize,
    /// Weight λ (in squared pixels per squared coefficient pixel) of a ridge prior pulling each deformation coefficient towards the centre of its
    /// range (`√λ·(alpha_k − alpha_0·m_k)` as an extra residual, k ≥ 1), as Zhou et al. regularise
    /// their coefficients. It removes the unbounded solutions of near-degenerate views.
    pub shape_prior: f64,
    /// Deviation (cells) of the Gaussian matched filter applied before argmax; 0 is the plain argmax
    /// of the paper. With salt-and-pepper noise a salt cell (1.0) ties the true peak, and plain
    /// argmax then picks noise: the filter is what keeps the comparison fair.
    pub matched_filter_sigma: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        BaselineConfig {
            restarts: 8,
            elevation_starts: 1,
            alternations: 10,
            candidates: 16,
            lm_iterations: 50,
            shape_prior: 1e-6,
            matched_filter_sigma: 1.0,
        }
    }
}

impl BaselineConfig {
    /// For keypoints decoded from heatmaps: their argmax is quantised to a cell (about 2–3 px of
    /// noise), so the prior weighs more, λ ≈ (σ_keypoint / σ_coefficient)². λ = 0.1 was the best of
    /// 0, 1e-6, 1e-3, 0.1 on 300 chairs at every noise level (`inn3d eval baseline --shape-prior`).
    pub fn for_heatmaps() -> BaselineConfig {
        BaselineConfig { shape_prior: 0.1, ..BaselineConfig::default() }
    }
}

/// The baseline's estimate.
#[derive(Debug, Clone)]
pub struct Fit {
    pub params: SkeletonParams,
    /// `Y = Σ alpha_k B_k` in the object frame.
    pub keypoints_3d: Matrix3xX<f64>,
    /// RMS reprojection error in input pixels.
    pub reprojection_rmse: f64,
}

/// Fits `skeleton` to 2D keypoints `x` (input pixels about the principal point).
pub fn fit_keypoints(skeleton: &Skeleton, x: &Matrix2xX<f64>, config: &BaselineConfig) -> Result<Fit> {
    let n = skeleton.num_keypoints();
    if x.ncols() != n {
        return Err(ModelError::ShapeMismatch {
            what: format!("2D keypoints for {}", skeleton.category),
            expected: n,
            got: x.ncols(),
        });
    }
    if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ModelError::NonFinite {
            name: format!("2D keypoint {} ({})", i / 2, skeleton.keypoint_names[i / 2]),
            value: *v,
        });
    }
    // Finite but so large that squares overflow (the SVD of the fit panics on NaN).
    if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| v.abs() > 1e12) {
        return Err(ModelError::InvalidInput(format!(
            "2D keypoint {} ({}) at {v:e}: beyond any image",
            i / 2,
            skeleton.keypoint_names[i / 2]
        )));
    }
    if config.restarts == 0 || config.candidates == 0 {
        return Err(ModelError::InvalidConfig("baseline needs at least one restart and one candidate".into()));
    }
    let elevation_hint = (skeleton.ranges.elevation[0] + skeleton.ranges.elevation[1]) / 2.0;
    let starts = weak_perspective::solve(skeleton, x, config, elevation_hint)?;
    // Rank: a negative scale alpha_0 (a mirrored object) only as a last resort; then views from
    // inside the category's elevation range (with free per-axis scales, as in bed, sofa and table,
    // weak perspective has exact mirror-like solutions seen from below); then the objective,
    // reprojection error plus shape prior, which also rules out solutions that turn the object
    // around by flipping an axis through a coefficient far outside its range.
    let mut best: Option<((bool, bool, f64), SkeletonParams)> = None;
    for start in starts.into_iter().take(config.candidates) {
        let params = if config.lm_iterations > 0 {
            lm::refine(skeleton, x, start, config.lm_iterations, config.shape_prior)?
        } else {
            start
        };
        params.check_finite()?;
        let key = (
            params.alpha[0] <= 0.0,
            !elevation_in_range(skeleton, params.angles.elevation),
            lm::objective(skeleton, x, &params, config.shape_prior),
        );
        if best.as_ref().is_none_or(|(k, _)| key < *k) {
            best = Some((key, params));
        }
    }
    let (_, mut params) = best.ok_or_else(|| ModelError::InvalidConfig("baseline found no candidate".into()))?;
    // The prior chose the branch; its weight should reflect how noisy the keypoints are. Refit
    // with λ scaled by the fit's own mean squared residual (px², capped at 1), so exact keypoints
    // are fitted exactly and noisy ones keep the full prior.
    let mse = lm::reprojection_rmse(skeleton, x, &params)?.powi(2);
    if config.lm_iterations > 0 && mse < 1.0 {
        params = lm::refine(skeleton, x, params, config.lm_iterations, config.shape_prior * mse)?;
    }
    let keypoints_3d = skeleton.shape(params.alpha.as_slice())?;
    let reprojection_rmse = lm::reprojection_rmse(skeleton, x, &params)?;
    Ok(Fit { params, keypoints_3d, reprojection_rmse })
}

/// Whether `elevation` lies in the category's range, with 5° of slack (on the circle).
fn elevation_in_range(skeleton: &Skeleton, elevation: f64) -> bool {
    let [lo, hi] = skeleton.ranges.elevation;
    let slack = 5f64.to_radians();
    let centre = (lo + hi) / 2.0;
    crate::camera::angle_distance(elevation, centre) <= (hi - lo) / 2.0 + slack
}

/// Zhou-perp on heatmaps: argmax keypoints (after the optional matched filter) (input pixels, origin top left) and then
/// [`fit_keypoints`] about the input's centre.
pub fn fit_heatmaps(
    skeleton: &Skeleton,
    heatmaps: &[f32],
    geometry: &HeatmapGeometry,
    config: &BaselineConfig,
) -> Result<Fit> {
    let n = skeleton.num_keypoints();
    if heatmaps.len() != n * geometry.cells() {
        return Err(ModelError::ShapeMismatch {
            what: "heatmap values".into(),
            expected: n * geometry.cells(),
            got: heatmaps.len(),
        });
    }
    let filtered = heatmap::smooth(heatmaps, n, geometry, config.matched_filter_sigma);
    let (mut x, _scores) = heatmap::argmax(&filtered, n, geometry);
    let [w, h] = geometry.input_size;
    for mut c in x.column_iter_mut() {
        c[0] -= w as f64 / 2.0;
        c[1] -= h as f64 / 2.0;
    }
    fit_keypoints(skeleton, &x, config)
}
