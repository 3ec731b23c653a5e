//! Principal component analysis of keypoint shapes: a learned basis in the skeleton's own form.

use nalgebra::{DMatrix, Matrix3xX};

use super::{ParamRanges, Range, Skeleton};
use crate::error::{ModelError, Result, malformed};

/// Shapes normalised for PCA: centred, and scaled to unit RMS distance from the centroid.
fn normalised(y: &Matrix3xX<f64>) -> Matrix3xX<f64> {
    let c = y.column_mean();
    let mut z = y.clone();
    for mut col in z.column_iter_mut() {
        col -= &c;
    }
    let rms = (z.norm_squared() / z.ncols() as f64).sqrt();
    z / rms
}

/// Learns a skeleton with `deformations` PCA bases from `shapes` (in `template`'s keypoint order and
/// object frame). The mean is scaled to the template mean's diagonal so its scale and viewpoint
/// ranges carry over; each basis is one
/// standard deviation of its component, and its range the 2nd–98th percentile of the coefficients.
pub fn pca_skeleton(
    template: &Skeleton,
    category: &str,
    shapes: &[Matrix3xX<f64>],
    deformations: usize,
    attribution: String,
) -> Result<Skeleton> {
    let n = template.num_keypoints();
    if shapes.len() <= deformations {
        return Err(ModelError::InvalidConfig(format!(
            "{} shapes cannot give {deformations} principal components",
            shapes.len()
        )));
    }
    let shapes: Vec<Matrix3xX<f64>> = shapes.iter().map(normalised).collect();
    let m = shapes.len();
    let mut data = DMatrix::zeros(m, 3 * n);
    for (r, s) in shapes.iter().enumerate() {
        data.row_mut(r).copy_from_slice(s.as_slice());
    }
    let mean = data.row_mean();
    for mut row in data.row_iter_mut() {
        row -= &mean;
    }
    let svd = data.clone().svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| malformed("keypointnet pca", "SVD gave no V"))?;
    // nalgebra's SVD does not sort singular values; order components by decreasing variance.
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));

    let mean_shape = Matrix3xX::from_column_slice(mean.transpose().as_slice());
    let unit = Skeleton::diagonal(&template.base_shapes[0]) / Skeleton::diagonal(&mean_shape);
    let mut base_shapes = vec![mean_shape * unit];
    let mut base_names = vec!["mean".to_string()];
    let mut shape_ranges: Vec<Range> = Vec::new();
    for (rank, &j) in order.iter().take(deformations).enumerate() {
        let sigma = svd.singular_values[j] / ((m - 1) as f64).sqrt();
        let mut component = v_t.row(j).transpose();
        // Fix the sign so the component's largest entry is positive (PCA signs are arbitrary).
        let imax = component.iamax();
        if component[imax] < 0.0 {
            component = -component;
        }
        base_shapes.push(Matrix3xX::from_column_slice(component.as_slice()) * (sigma * unit));
        base_names.push(format!("pca_{}", rank + 1));
        let mut coeffs: Vec<f64> = (0..m).map(|r| data.row(r).dot(&component.transpose()) / sigma).collect();
        coeffs.sort_by(f64::total_cmp);
        let pct = |q: f64| coeffs[((m - 1) as f64 * q).round() as usize];
        shape_ranges.push([pct(0.02), pct(0.98)]);
    }
    Skeleton {
        category: category.to_string(),
        keypoint_names: template.keypoint_names.clone(),
        edges: template.edges.clone(),
        base_shapes,
        base_names,
        ranges: ParamRanges { shape: shape_ranges, ..template.ranges.clone() },
        image_size: template.image_size,
        attribution,
    }
    .validated(category)
}
