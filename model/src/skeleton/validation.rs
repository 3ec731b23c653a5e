//! How well a skeleton's bases reconstruct real shapes: least squares per shape, error per keypoint.

use nalgebra::{DMatrix, Matrix3xX};
use serde::Serialize;

use super::Skeleton;
use crate::error::{ModelError, Result};

/// Least-squares fit of `y ≈ Σ alpha_k B_k + t` (t a free 3D offset; no rotation, as both are in
/// the object frame). Returns the per-keypoint residual distances.
pub fn residuals(skeleton: &Skeleton, y: &Matrix3xX<f64>) -> Vec<f64> {
    let n = skeleton.num_keypoints();
    let k = skeleton.num_bases();
    let mut a = DMatrix::zeros(3 * n, k + 3);
    for (j, b) in skeleton.base_shapes.iter().enumerate() {
        a.column_mut(j).copy_from_slice(b.as_slice());
    }
    for i in 0..n {
        for r in 0..3 {
            a[(3 * i + r, k + r)] = 1.0;
        }
    }
    let target = nalgebra::DVector::from_column_slice(y.as_slice());
    let x = a.clone().svd(true, true).solve(&target, 1e-12).expect("SVD with U and V always solves");
    let fit = a * x;
    (0..n).map(|i| (fit.rows(3 * i, 3) - target.rows(3 * i, 3)).norm()).collect()
}

/// Reconstruction error of a set of shapes, relative to each shape's own box diagonal.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructionReport {
    pub skeleton: String,
    pub shapes: usize,
    /// Per keypoint: (name, mean residual / diagonal).
    pub per_keypoint: Vec<(String, f64)>,
    /// Mean over shapes of the RMS residual / diagonal.
    pub mean_rmse: f64,
    pub median_rmse: f64,
    pub p95_rmse: f64,
}

pub fn reconstruction_report(skeleton: &Skeleton, shapes: &[Matrix3xX<f64>]) -> Result<ReconstructionReport> {
    let n = skeleton.num_keypoints();
    let mut per_kp = vec![0.0; n];
    let mut rmses = Vec::with_capacity(shapes.len());
    for y in shapes {
        if y.ncols() != n {
            return Err(ModelError::ShapeMismatch {
                what: format!("shape for {}", skeleton.category),
                expected: n,
                got: y.ncols(),
            });
        }
        let d = Skeleton::diagonal(y);
        let r = residuals(skeleton, y);
        for (acc, v) in per_kp.iter_mut().zip(&r) {
            *acc += v / d;
        }
        rmses.push((r.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt() / d);
    }
    let m = shapes.len().max(1) as f64;
    let mut sorted = rmses.clone();
    sorted.sort_by(f64::total_cmp);
    let pct = |q: f64| sorted.get(((sorted.len().max(1) - 1) as f64 * q).round() as usize).copied().unwrap_or(f64::NAN);
    Ok(ReconstructionReport {
        skeleton: skeleton.category.clone(),
        shapes: shapes.len(),
        per_keypoint: skeleton.keypoint_names.iter().cloned().zip(per_kp.into_iter().map(|v| v / m)).collect(),
        mean_rmse: rmses.iter().sum::<f64>() / m,
        median_rmse: pct(0.5),
        p95_rmse: pct(0.95),
    })
}

/// The same skeleton with only its mean shape (scale and offset fitted): the floor to beat.
pub fn mean_only(skeleton: &Skeleton) -> Skeleton {
    let mut s = skeleton.clone();
    s.base_shapes.truncate(1);
    s.base_names.truncate(1);
    s.ranges.shape.clear();
    s.category = format!("{} (mean only)", skeleton.category);
    s
}
