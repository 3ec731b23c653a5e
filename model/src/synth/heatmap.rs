//! Keypoint heatmaps: Gaussian rendering, salt-and-pepper noise, and argmax decoding.

use nalgebra::Matrix2xX;
use rand::Rng;

/// Geometry of a stack of heatmaps over an input plane: `width × height` cells covering an input
/// of `input_size` pixels, so a cell is `input/heatmap` pixels wide (8 in the paper: 320×240 → 40×30).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatmapGeometry {
    pub width: usize,
    pub height: usize,
    pub input_size: [u32; 2],
}

impl HeatmapGeometry {
    pub fn cell_size(&self) -> [f64; 2] {
        [self.input_size[0] as f64 / self.width as f64, self.input_size[1] as f64 / self.height as f64]
    }

    pub fn cells(&self) -> usize {
        self.width * self.height
    }

    /// Continuous heatmap coordinates of an input pixel position (cell centres are integers).
    fn cell_coordinates(&self, x: f64, y: f64) -> [f64; 2] {
        let [sx, sy] = self.cell_size();
        [x / sx - 0.5, y / sy - 0.5]
    }

    /// Input pixel position of the centre of cell (`col`, `row`).
    pub fn cell_centre(&self, col: usize, row: usize) -> [f64; 2] {
        let [sx, sy] = self.cell_size();
        [(col as f64 + 0.5) * sx, (row as f64 + 0.5) * sy]
    }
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

/// Salt-and-pepper noise: each cell, with probability `level`, becomes 0 or 1 with equal odds.
pub fn add_salt_and_pepper(heatmaps: &mut [f32], level: f64, rng: &mut impl Rng) {
    if level <= 0.0 {
        return;
    }
    for v in heatmaps.iter_mut() {
        if rng.random::<f64>() < level {
            *v = if rng.random::<bool>() { 1.0 } else { 0.0 };
        }
    }
}

/// Decodes each heatmap to the centre of its highest cell (input pixels) and that cell's value.
/// Ties go to the first cell in row-major order; a heatmap with a non-finite value decodes to its
/// first finite maximum, and an all-NaN heatmap to NaN with score 0.
pub fn argmax(heatmaps: &[f32], num_keypoints: usize, geometry: &HeatmapGeometry) -> (Matrix2xX<f64>, Vec<f32>) {
    let cells = geometry.cells();
    let mut points = Matrix2xX::from_element(num_keypoints, f64::NAN);
    let mut scores = vec![0f32; num_keypoints];
    for k in 0..num_keypoints {
        let map = &heatmaps[k * cells..(k + 1) * cells];
        let best =
            map.iter().enumerate().filter(|(_, v)| v.is_finite()).fold(
                None::<(usize, f32)>,
                |acc, (i, &v)| match acc {
                    Some((_, bv)) if bv >= v => acc,
                    _ => Some((i, v)),
                },
            );
        if let Some((i, v)) = best {
            let [x, y] = geometry.cell_centre(i % geometry.width, i / geometry.width);
            points[(0, k)] = x;
            points[(1, k)] = y;
            scores[k] = v;
        }
    }
    (points, scores)
}

/// Gaussian smoothing (separable, zero outside the map) of every heatmap: the matched filter for
/// a Gaussian peak of deviation `sigma` cells, which makes argmax robust to isolated noisy cells.
pub fn smooth(heatmaps: &[f32], num_keypoints: usize, geometry: &HeatmapGeometry, sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        return heatmaps.to_vec();
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius).map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let cells = geometry.cells();
    let mut out = vec![0f32; heatmaps.len()];
    let mut tmp = vec![0f32; cells];
    for k in 0..num_keypoints {
        let range = k * cells..(k + 1) * cells;
        convolve_1d(&heatmaps[range.clone()], &mut tmp, &kernel, geometry, [1, 0]);
        convolve_1d(&tmp, &mut out[range], &kernel, geometry, [0, 1]);
    }
    out
}

/// One pass of a separable filter along `step` ([1, 0]: along rows, [0, 1]: along columns).
fn convolve_1d(src: &[f32], dst: &mut [f32], kernel: &[f32], geometry: &HeatmapGeometry, step: [isize; 2]) {
    let (w, h) = (geometry.width as isize, geometry.height as isize);
    let radius = (kernel.len() / 2) as isize;
    for row in 0..h {
        for col in 0..w {
            let mut acc = 0f32;
            for (j, kv) in kernel.iter().enumerate() {
                let d = j as isize - radius;
                let (c, r) = (col + d * step[0], row + d * step[1]);
                if (0..w).contains(&c) && (0..h).contains(&r) {
                    acc += kv * src[(r * w + c) as usize];
                }
            }
            dst[(row * w + col) as usize] = acc;
        }
    }
}
