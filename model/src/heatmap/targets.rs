//! Heatmap targets: Gaussians drawn at keypoints (training, and the interpreter's input from labels).

use nalgebra::Matrix2xX;

use super::HeatmapGeometry;

/// [`render`] with the maps of keypoints not `present` left all zero (what an estimator shows
/// for a keypoint it cannot see): the heatmaps of labelled points.
pub fn render_present(
    keypoints: &Matrix2xX<f64>,
    present: &[bool],
    geometry: &HeatmapGeometry,
    sigma: f64,
) -> Vec<f32> {
    let mut maps = render(keypoints, geometry, sigma);
    let cells = geometry.cells();
    for (k, _) in present.iter().enumerate().filter(|(_, p)| !**p) {
        maps[k * cells..(k + 1) * cells].fill(0.0);
    }
    maps
}

/// Renders one Gaussian heatmap per keypoint (`keypoints` in input pixels, origin top left) with
/// standard deviation `sigma` in cells and peak 1 at the keypoint. Layout: `[keypoint][row][col]`.
pub fn render(keypoints: &Matrix2xX<f64>, geometry: &HeatmapGeometry, sigma: f64) -> Vec<f32> {
    let cells = geometry.cells();
    let mut out = vec![0f32; keypoints.ncols() * cells];
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    for (k, p) in keypoints.column_iter().enumerate() {
        let [cx, cy] = geometry.cell_coordinates(p[0], p[1]);
        let map = &mut out[k * cells..(k + 1) * cells];
        for row in 0..geometry.height {
            let dy = row as f64 - cy;
            for col in 0..geometry.width {
                let dx = col as f64 - cx;
                map[row * geometry.width + col] = (-(dx * dx + dy * dy) * inv2s2).exp() as f32;
            }
        }
    }
    out
}
