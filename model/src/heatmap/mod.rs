//! Keypoint heatmaps: their geometry over the input plane, the targets drawn from keypoints
//! (`targets.rs`: Gaussians, for training and for the interpreter's labelled input) and the run-time decoding of an
//! estimator's heatmaps back to keypoints (`decoding.rs`: argmax, sub-cell peaks, the matched
//! filter every estimator's answer goes through). Two concepts, one grid.

mod decoding;
mod targets;

pub use decoding::{argmax, decode, peaks, smooth};
pub use targets::{render, render_present};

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
    pub(super) fn cell_coordinates(&self, x: f64, y: f64) -> [f64; 2] {
        let [sx, sy] = self.cell_size();
        [x / sx - 0.5, y / sy - 0.5]
    }

    /// Input pixel position of the centre of cell (`col`, `row`).
    pub fn cell_centre(&self, col: usize, row: usize) -> [f64; 2] {
        let [sx, sy] = self.cell_size();
        [(col as f64 + 0.5) * sx, (row as f64 + 0.5) * sy]
    }
}
