//! The paper's application "image retrieval" (Applications section): images ranked by Euclidean
//! distance to a query in the space of the estimated structure (`{alpha_i}`) or viewpoint (`R`).

use std::str::FromStr;

use crate::camera::SkeletonParams;
use crate::error::{ModelError, Result};
use crate::skeleton::Skeleton;

/// Which feature space to rank in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RetrieveBy {
    /// The structural parameters. Our `alpha_0` is the object's size in the crop (how far the
    /// camera is, not what the object is like), so the distance is over the scale-free
    /// coefficients `a_k = alpha_k / alpha_0` (k ≥ 1), each divided by the width of its range so
    /// every base weighs alike.
    Structure,
    /// The rotation `R`, as its nine entries (Frobenius distance = 2√2·sin(θ/2) for the angle θ
    /// between the two viewpoints, so the order is that of θ).
    Viewpoint,
}

impl FromStr for RetrieveBy {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<RetrieveBy> {
        match s {
            "structure" => Ok(RetrieveBy::Structure),
            "viewpoint" => Ok(RetrieveBy::Viewpoint),
            other => Err(ModelError::InvalidConfig(format!("--by {other:?}: expected structure or viewpoint"))),
        }
    }
}

/// The feature vector of one prediction in the chosen space.
pub fn features(skeleton: &Skeleton, params: &SkeletonParams, by: RetrieveBy) -> Vec<f64> {
    match by {
        RetrieveBy::Structure => {
            let scale = params.alpha[0];
            (1..params.alpha.len())
                .map(|k| {
                    let [lo, hi] = skeleton.ranges.shape[k - 1];
                    params.alpha[k] / scale / (hi - lo).abs().max(1e-9)
                })
                .collect()
        }
        RetrieveBy::Viewpoint => params.rotation().iter().copied().collect(),
    }
}

/// Euclidean distance between two feature vectors.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// The angle (degrees) between two viewpoints: `acos((trace(R_a R_bᵀ) − 1) / 2)`.
pub fn viewpoint_angle_deg(a: &SkeletonParams, b: &SkeletonParams) -> f64 {
    let relative = a.rotation() * b.rotation().transpose();
    ((relative.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Indices of `items` sorted by distance to `query` (nearest first; ties keep input order).
pub fn rank(query: &[f64], items: &[Vec<f64>]) -> Vec<(usize, f64)> {
    let mut ranked: Vec<(usize, f64)> = items.iter().enumerate().map(|(i, f)| (i, distance(query, f))).collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
    ranked
}
