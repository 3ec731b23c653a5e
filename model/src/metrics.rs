//! Evaluation metrics of the paper (Evaluation section, Metrics paragraph, and the IKEA figure).

use nalgebra::{Matrix2xX, Matrix3, Matrix3xX, Vector3};

use crate::camera::angle_distance;
use crate::skeleton::Skeleton;

/// Root-mean-square 3D keypoint distance, in units of the ground truth's box diagonal.
pub fn keypoint_rmse(pred: &Matrix3xX<f64>, gt: &Matrix3xX<f64>) -> f64 {
    let n = gt.ncols() as f64;
    ((pred - gt).norm_squared() / n).sqrt() / Skeleton::diagonal(gt)
}

/// [`keypoint_rmse`] after the similarity transform (rotation, translation, scale) that best
/// aligns `pred` to `gt` (Umeyama 1991): isolates shape error from pose and scale error.
pub fn keypoint_rmse_aligned(pred: &Matrix3xX<f64>, gt: &Matrix3xX<f64>) -> f64 {
    keypoint_rmse(&similarity_align(pred, gt), gt)
}

/// `s·R·pred + t` with `(s, R, t)` minimising the squared distance to `gt` (Umeyama 1991).
pub fn similarity_align(pred: &Matrix3xX<f64>, gt: &Matrix3xX<f64>) -> Matrix3xX<f64> {
    let n = gt.ncols() as f64;
    let (mp, mg) = (pred.column_mean(), gt.column_mean());
    let centred = |m: &Matrix3xX<f64>, c: &Vector3<f64>| {
        let mut z = m.clone();
        for mut col in z.column_iter_mut() {
            col -= c;
        }
        z
    };
    let (p, g) = (centred(pred, &mp), centred(gt, &mg));
    let cov: Matrix3<f64> = &g * p.transpose() / n;
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let mut d = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * v_t;
    let var_p = p.norm_squared() / n;
    let s = if var_p > 0.0 { (svd.singular_values.component_mul(&d.diagonal())).sum() / var_p } else { 1.0 };
    let mut out = (r * p) * s;
    for mut col in out.column_iter_mut() {
        col += mg;
    }
    out
}

/// Azimuth error in degrees, on the circle (`[0, 180]`).
pub fn azimuth_error_deg(pred: f64, gt: f64) -> f64 {
    angle_distance(pred, gt).to_degrees()
}

/// Recall at each threshold: the fraction of `errors` at or below it (the RMSE–recall curve).
pub fn recall_curve(errors: &[f64], thresholds: &[f64]) -> Vec<f64> {
    let n = errors.len().max(1) as f64;
    thresholds.iter().map(|&t| errors.iter().filter(|&&e| e <= t).count() as f64 / n).collect()
}

/// Mean recall over `thresholds`, in percent (the paper's "average recall").
pub fn average_recall(errors: &[f64], thresholds: &[f64]) -> f64 {
    let r = recall_curve(errors, thresholds);
    100.0 * r.iter().sum::<f64>() / r.len().max(1) as f64
}

/// `count` evenly spaced thresholds from `lo` to `hi` inclusive.
pub fn thresholds(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    match count {
        0 => vec![],
        1 => vec![hi],
        _ => (0..count).map(|i| lo + (hi - lo) * i as f64 / (count - 1) as f64).collect(),
    }
}

/// Thresholds for the 3D RMSE–recall curve: 0 to 0.5 of the diagonal, 101 points. The paper's
/// IKEA figure does not state its range; this one spans its plotted curves.
pub fn rmse_thresholds() -> Vec<f64> {
    thresholds(0.0, 0.5, 101)
}

/// Thresholds for azimuth recall: 0° to 180°, 181 points.
pub fn azimuth_thresholds() -> Vec<f64> {
    thresholds(0.0, 180.0, 181)
}

/// Distances between predicted and true 2D keypoints, only where `visible`.
fn visible_distances<'a>(
    pred: &'a Matrix2xX<f64>,
    gt: &'a Matrix2xX<f64>,
    visible: &'a [bool],
) -> impl Iterator<Item = (usize, f64)> + 'a {
    (0..gt.ncols())
        .filter(|&i| visible.get(i).copied().unwrap_or(true))
        .map(move |i| (i, (pred.column(i) - gt.column(i)).norm()))
}

/// PCK@α: the fraction of visible keypoints within `α · max(bbox width, height)` of the truth.
/// A non-finite prediction counts as wrong.
pub fn pck(pred: &Matrix2xX<f64>, gt: &Matrix2xX<f64>, visible: &[bool], bbox_size: [f64; 2], alpha: f64) -> f64 {
    let limit = alpha * bbox_size[0].max(bbox_size[1]);
    fraction(visible_distances(pred, gt, visible).map(|(_, d)| d <= limit))
}

/// PCP: the fraction of visible keypoints within 1.5 standard deviations of the annotations
/// (`sigma[i]` is keypoint i's annotation deviation in pixels).
pub fn pcp(pred: &Matrix2xX<f64>, gt: &Matrix2xX<f64>, visible: &[bool], sigma: &[f64]) -> f64 {
    fraction(visible_distances(pred, gt, visible).map(|(i, d)| d <= 1.5 * sigma[i]))
}

/// Average error: the mean distance in units of the annotation deviation, bounded by 5 per
/// keypoint (as in Liu & Belhumeur 2013, whose evaluation code the paper uses).
pub fn average_error(pred: &Matrix2xX<f64>, gt: &Matrix2xX<f64>, visible: &[bool], sigma: &[f64]) -> f64 {
    let errs: Vec<f64> = visible_distances(pred, gt, visible)
        .map(|(i, d)| if d.is_finite() { (d / sigma[i]).min(5.0) } else { 5.0 })
        .collect();
    errs.iter().sum::<f64>() / errs.len().max(1) as f64
}

fn fraction(hits: impl Iterator<Item = bool>) -> f64 {
    let (mut yes, mut all) = (0usize, 0usize);
    for h in hits {
        all += 1;
        yes += h as usize;
    }
    if all == 0 { 0.0 } else { yes as f64 / all as f64 }
}

/// Median of `values` (NaN for an empty slice).
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 { v[m] } else { (v[m - 1] + v[m]) / 2.0 }
}

/// PCK@0.1 of `pred` against `gt`, all keypoints, threshold 0.1 × the larger side of gt's box.
pub fn pck_of_box(pred: &Matrix2xX<f64>, gt: &Matrix2xX<f64>) -> f64 {
    let extent = |r: usize| gt.row(r).max() - gt.row(r).min();
    pck(pred, gt, &vec![true; gt.ncols()], [extent(0), extent(1)], 0.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_rmse_ignores_similarity_transforms() {
        let gt = Matrix3xX::from_column_slice(&[0., 0., 0., 1., 0., 0., 0., 2., 0., 0., 0., 3.]);
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        let mut pred = (r.matrix() * &gt) * 2.5;
        for mut c in pred.column_iter_mut() {
            c += Vector3::new(4.0, -1.0, 0.5);
        }
        assert!(keypoint_rmse(&pred, &gt) > 0.5);
        assert!(keypoint_rmse_aligned(&pred, &gt) < 1e-9);
    }

    #[test]
    fn recall_and_pck_count_what_they_should() {
        let errs = [0.05, 0.1, 0.3, 0.6];
        assert_eq!(recall_curve(&errs, &[0.0, 0.1, 0.5, 1.0]), vec![0.0, 0.5, 0.75, 1.0]);
        assert!((average_recall(&errs, &[0.1, 1.0]) - 75.0).abs() < 1e-12);
        let gt = Matrix2xX::from_column_slice(&[0., 0., 10., 0., 20., 0.]);
        let pred = Matrix2xX::from_column_slice(&[1., 0., 10., 5., 20., f64::NAN]);
        // limit 0.1 * 40 = 4 px: first within, second 5 px off, third NaN.
        assert!((pck(&pred, &gt, &[true; 3], [40.0, 20.0], 0.1) - 1.0 / 3.0).abs() < 1e-12);
        assert!((pck(&pred, &gt, &[true, false, false], [40.0, 20.0], 0.1) - 1.0).abs() < 1e-12);
        assert!((average_error(&pred, &gt, &[true; 3], &[1.0; 3]) - (1.0 + 5.0 + 5.0) / 3.0).abs() < 1e-12);
        assert!((pcp(&pred, &gt, &[true; 3], &[4.0; 3]) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(azimuth_error_deg(0.1_f64.to_radians(), 359.9_f64.to_radians()).round(), 0.0);
    }
}
