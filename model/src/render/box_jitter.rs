//! A detector's imprecise box. Training renders frame the object as an exact crop would; a real
//! detector's box is shifted, too large or too small, and cuts objects at the image border or
//! behind others. Moving and scaling the object in the input plane before drawing makes the same
//! crops (the labels move with it), and a truncation pushes part of the object out of the frame
//! (those keypoints are labelled, outside the heatmaps, and not visible).

use nalgebra::Matrix2xX;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How much the crop of a render differs from an exact box. All zero (the default, and what a
/// recipe without it meant): no jitter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BoxJitter {
    /// Largest shift of the object, as a fraction of the input plane's width and height (uniform).
    pub shift: f64,
    /// Largest relative scale change (log-uniform in `[1/(1+s), 1+s]`).
    pub scale: f64,
    /// Probability that the object is pushed over one side of the frame…
    pub truncation_probability: f64,
    /// …by this fraction of its keypoints' box (uniform in the range).
    pub truncation: [f64; 2],
}

impl BoxJitter {
    /// A detector's boxes (`--detector-boxes`): ±5 % shift, ±10 % scale, 10 % of the objects cut
    /// by 5–30 % at one side.
    pub fn detector() -> BoxJitter {
        BoxJitter { shift: 0.05, scale: 0.1, truncation_probability: 0.1, truncation: [0.05, 0.3] }
    }

    pub fn is_none(&self) -> bool {
        self.shift == 0.0 && self.scale == 0.0 && self.truncation_probability == 0.0
    }

    /// Draws the similarity `p ↦ centre + s·(p − centre) + d` of one render for keypoints `x` in a
    /// `plane` (width, height) and returns `(s, d)`.
    pub fn draw(&self, x: &Matrix2xX<f64>, plane: [f64; 2], rng: &mut ChaCha8Rng) -> (f64, [f64; 2]) {
        let symmetric = |rng: &mut ChaCha8Rng, r: f64| if r > 0.0 { rng.random_range(-r..=r) } else { 0.0 };
        let s = symmetric(rng, (1.0 + self.scale).ln()).exp();
        let mut d = [symmetric(rng, self.shift) * plane[0], symmetric(rng, self.shift) * plane[1]];
        if self.truncation_probability > 0.0 && rng.random_bool(self.truncation_probability.min(1.0)) {
            let [lo, hi] = self.truncation;
            let fraction = if hi > lo { rng.random_range(lo..=hi) } else { lo };
            let axis = rng.random_range(0..2);
            let moved: Vec<f64> = x.row(axis).iter().map(|&v| similar(v, plane[axis], s, d[axis])).collect();
            let (min, max) = moved.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            let cut = fraction * (max - min);
            // Over the near (left/top) or the far (right/bottom) side.
            d[axis] += if rng.random_bool(0.5) { -cut - min } else { plane[axis] + cut - max };
        }
        (s, d)
    }
}

/// `centre + s·(p − centre) + d` for every column of `x`.
pub fn apply(x: &Matrix2xX<f64>, plane: [f64; 2], s: f64, d: [f64; 2]) -> Matrix2xX<f64> {
    let mut out = x.clone();
    for mut c in out.column_iter_mut() {
        for axis in 0..2 {
            c[axis] = similar(c[axis], plane[axis], s, d[axis]);
        }
    }
    out
}

/// One coordinate `v` of a plane `size` long under the similarity: `size/2 + s·(v − size/2) + d`.
fn similar(v: f64, size: f64, s: f64, d: f64) -> f64 {
    size / 2.0 + s * (v - size / 2.0) + d
}
