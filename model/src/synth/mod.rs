//! The paper's synthetic 3D data (Training Strategy section): sample structural parameters and a
//! viewpoint, compute the 3D keypoints (Eq. 1), perturb them with Gaussian noise of 1 % of the
//! skeleton's diagonal, project them (Eq. 2), and render keypoint heatmaps, optionally with
//! salt-and-pepper noise. Every sample is a pure function of (seed, index), so a stream can be
//! resumed or split across threads and stays the same.

mod tensors;

pub use tensors::{SynthTensors, read_safetensors, write_safetensors};

use nalgebra::{Matrix2xX, Matrix3xX, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::camera::{Angles, SkeletonParams, project_shape};
use crate::error::{ModelError, Result};
use crate::heatmap::{self, HeatmapGeometry};
use crate::skeleton::{Range, Skeleton};

/// What to generate. Angle ranges default to the category's own (the original generator's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    /// Heatmap (width, height) in cells; default: the input size / 8, as the paper's 320×240 → 40×30.
    pub heatmap_size: Option<[usize; 2]>,
    /// Gaussian standard deviation of a heatmap peak, in cells.
    pub heatmap_sigma: f64,
    /// Standard deviation of the 3D keypoint perturbation as a fraction of the skeleton's diagonal.
    /// The paper says "variance 1 % of its diagonal"; a deviation keeps the units (pixels) right.
    pub perturbation: f64,
    /// Salt-and-pepper noise level (fraction of heatmap cells replaced by 0 or 1).
    pub salt_pepper: f64,
    /// Sample `1/f` from the category's focal range; `false` gives parallel projection (`1/f = 0`).
    pub perspective: bool,
    /// Redraw the translation (and, if none fits, the whole object) until every keypoint lies
    /// inside the input plane: the paper's input has the object at its centre.
    pub keep_in_frame: bool,
    pub elevation: Option<Range>,
    pub azimuth: Option<Range>,
    pub roll: Option<Range>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            heatmap_size: None,
            heatmap_sigma: 1.0,
            perturbation: 0.01,
            salt_pepper: 0.0,
            perspective: true,
            keep_in_frame: true,
            elevation: None,
            azimuth: None,
            roll: None,
        }
    }
}

/// One synthetic object.
#[derive(Debug, Clone)]
pub struct Sample {
    pub index: u64,
    /// The generating parameters (before the 3D perturbation).
    pub params: SkeletonParams,
    /// Scale-free shape coefficients `a_k = alpha_k / alpha_0` (k ≥ 1).
    pub shape_coefficients: Vec<f64>,
    /// Ground-truth 3D keypoints in the object frame, perturbed (3×N).
    pub keypoints_3d: Matrix3xX<f64>,
    /// Their projections in input pixels, origin at the top-left corner (2×N).
    pub keypoints_2d: Matrix2xX<f64>,
    /// N heatmaps, `[keypoint][row][col]`.
    pub heatmaps: Vec<f32>,
}

/// A deterministic stream of samples for one skeleton.
#[derive(Debug, Clone)]
pub struct Generator {
    pub skeleton: Skeleton,
    pub config: SynthConfig,
    pub seed: u64,
    geometry: HeatmapGeometry,
}

/// Objects redrawn before giving up, and translations tried per object, when keeping in frame.
const MAX_OBJECT_TRIES: usize = 200;
const MAX_TRANSLATION_TRIES: usize = 20;

impl Generator {
    pub fn new(skeleton: Skeleton, config: SynthConfig, seed: u64) -> Result<Generator> {
        let [w, h] = skeleton.image_size;
        let [hw, hh] = config.heatmap_size.unwrap_or([(w / 8) as usize, (h / 8) as usize]);
        if hw == 0 || hh == 0 {
            return Err(ModelError::InvalidConfig(format!("heatmap size {hw}x{hh} is empty")));
        }
        let checks = [
            ("heatmap_sigma", config.heatmap_sigma, config.heatmap_sigma > 0.0),
            ("perturbation", config.perturbation, config.perturbation >= 0.0),
            ("salt_pepper", config.salt_pepper, (0.0..=1.0).contains(&config.salt_pepper)),
        ];
        for (name, value, ok) in checks {
            if !ok || !value.is_finite() {
                return Err(ModelError::InvalidConfig(format!("{name} = {value} is out of range")));
            }
        }
        let geometry = HeatmapGeometry { width: hw, height: hh, input_size: [w, h] };
        Ok(Generator { skeleton, config, seed, geometry })
    }

    pub fn geometry(&self) -> HeatmapGeometry {
        self.geometry
    }

    fn rng(&self, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index);
        rng
    }

    /// Sample number `index` of this stream.
    pub fn sample(&self, index: u64) -> Result<Sample> {
        let mut rng = self.rng(index);
        let mut attempts = 0;
        let (params, shape_coefficients, y, keypoints_2d) = loop {
            attempts += 1;
            if let Some(found) = self.draw_object(&mut rng)? {
                break found;
            }
            if attempts >= MAX_OBJECT_TRIES {
                let s = &self.skeleton;
                return Err(ModelError::InvalidConfig(format!(
                    "sample {index} of {}: {MAX_OBJECT_TRIES} objects drawn, none fits the {}x{} frame with a translation in {:?}",
                    s.category, s.image_size[0], s.image_size[1], s.ranges.translation
                )));
            }
        };
        let mut heatmaps = heatmap::render(&keypoints_2d, &self.geometry, self.config.heatmap_sigma);
        add_salt_and_pepper(&mut heatmaps, self.config.salt_pepper, &mut rng);
        Ok(Sample { index, params, shape_coefficients, keypoints_3d: y, keypoints_2d, heatmaps })
    }

    /// Draws shape, viewpoint, 1/f and translation; `None` when `keep_in_frame` is set and no
    /// translation in range keeps every keypoint inside the input plane (the caller redraws).
    #[allow(clippy::type_complexity)]
    fn draw_object(
        &self,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<(SkeletonParams, Vec<f64>, Matrix3xX<f64>, Matrix2xX<f64>)>> {
        let s = &self.skeleton;
        let r = &s.ranges;
        let c = &self.config;
        let uniform = |rng: &mut ChaCha8Rng, [lo, hi]: Range| if hi > lo { rng.random_range(lo..=hi) } else { lo };

        let scale = uniform(rng, r.scale);
        let shape_coefficients: Vec<f64> = r.shape.iter().map(|&rg| uniform(rng, rg)).collect();
        let alpha = s.alpha_from_shape_coefficients(scale, &shape_coefficients);
        let angles = Angles {
            elevation: uniform(rng, c.elevation.unwrap_or(r.elevation)),
            azimuth: uniform(rng, c.azimuth.unwrap_or(r.azimuth)),
            roll: uniform(rng, c.roll.unwrap_or(r.roll)),
        };
        let inv_focal = if c.perspective { 1.0 / uniform(rng, r.focal) } else { 0.0 };

        let mut y = s.shape(alpha.as_slice())?;
        let sd = c.perturbation * Skeleton::diagonal(&y);
        if sd > 0.0 {
            let normal = Normal::new(0.0, sd).map_err(|e| ModelError::InvalidConfig(e.to_string()))?;
            for v in y.iter_mut() {
                *v += normal.sample(rng);
            }
        }

        let [w, h] = s.image_size;
        let centre = [w as f64 / 2.0, h as f64 / 2.0];
        for _ in 0..MAX_TRANSLATION_TRIES {
            let translation = Vector3::new(
                uniform(rng, r.translation[0]),
                uniform(rng, r.translation[1]),
                uniform(rng, r.translation[2]),
            );
            let params = SkeletonParams { alpha: alpha.clone(), angles, translation, inv_focal };
            let Ok(x) = project_shape(&y, &params, centre) else { continue };
            let inside = x.column_iter().all(|p| p[0] >= 0.0 && p[0] < w as f64 && p[1] >= 0.0 && p[1] < h as f64);
            if inside || !c.keep_in_frame {
                return Ok(Some((params, shape_coefficients, y, x)));
            }
        }
        Ok(None)
    }

    /// An endless stream starting at `start` (for training; resume by passing the next index).
    pub fn iter_from(&self, start: u64) -> impl Iterator<Item = Result<Sample>> + '_ {
        (start..).map(move |i| self.sample(i))
    }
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
