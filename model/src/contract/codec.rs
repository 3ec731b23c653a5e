//! Per-parameter normalisation of `S = {alpha, R, T, 1/f}` to the category's ranges: what the
//! 3D interpreter predicts (paper, "3D interpreter"), and its inverse.
//!
//! Normalised layout (`P = K + 10` entries, the same length as [`SkeletonParams::to_vector`]):
//! `[alpha_0 | a_1..a_{K-1} | sin/cos of elevation, azimuth, roll | T_x, T_y, T_z | 1/f]`.
//! Scalars are mapped linearly so that their sampling range becomes `[-1, 1]`; the deformation
//! coefficients are predicted scale-free (`a_k = alpha_k / alpha_0`, see `skeleton`) so that the
//! target does not depend on the object's size; sin/cos pairs are already in `[-1, 1]`.
//! Decoding gives the physical vector `[alpha | sin/cos | T | 1/f]` with `alpha_k = alpha_0 · a_k`.

use serde::{Deserialize, Serialize};

use crate::camera::{ROTATION_PARAMS, SkeletonParams, num_params};
use crate::error::{ModelError, Result};
use crate::skeleton::{Range, Skeleton};

/// Loss weight of the `1/f` entry; the original code weights it ×10 (its range is tiny).
pub const INV_FOCAL_WEIGHT: f32 = 10.0;

/// The affine map `normalised = (physical - offset) / scale` of every entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamCodec {
    pub num_bases: usize,
    /// Per normalised entry: the physical value at 0.
    pub offset: Vec<f32>,
    /// Per normalised entry: the physical half-range (1 where the range is a single value).
    pub scale: Vec<f32>,
    /// Per normalised entry: its weight in the parameter loss (0 for a range that is one value).
    pub loss_weight: Vec<f32>,
    /// Per normalised entry: a name (`alpha_0`, `a_1`, `sin_elevation`, ...).
    pub names: Vec<String>,
}

impl ParamCodec {
    pub fn new(skeleton: &Skeleton) -> ParamCodec {
        let r = &skeleton.ranges;
        let k = skeleton.num_bases();
        let mut codec = ParamCodec { num_bases: k, offset: vec![], scale: vec![], loss_weight: vec![], names: vec![] };
        codec.push_range("alpha_0", r.scale, 1.0);
        for (i, &range) in r.shape.iter().enumerate() {
            codec.push_range(&format!("a_{}", i + 1), range, 1.0);
        }
        for name in ["sin_elevation", "cos_elevation", "sin_azimuth", "cos_azimuth", "sin_roll", "cos_roll"] {
            codec.push(name, 0.0, 1.0, 1.0);
        }
        for (axis, &range) in ["x", "y", "z"].iter().zip(&r.translation) {
            codec.push_range(&format!("translation_{axis}"), range, 1.0);
        }
        // 1/f between the longest focal length (flattest perspective) and the shortest.
        codec.push_range("inv_focal", [1.0 / r.focal[1], 1.0 / r.focal[0]], INV_FOCAL_WEIGHT);
        codec
    }

    /// Entries in the parameter vector.
    pub fn len(&self) -> usize {
        self.offset.len()
    }

    pub fn is_empty(&self) -> bool {
        self.offset.is_empty()
    }

    fn push_range(&mut self, name: &str, [lo, hi]: Range, weight: f32) {
        let half = (hi - lo) / 2.0;
        if half > 0.0 {
            self.push(name, (lo + hi) / 2.0, half, weight);
        } else {
            self.push(name, lo, 1.0, 0.0);
        }
    }

    fn push(&mut self, name: &str, offset: f64, scale: f64, weight: f32) {
        self.names.push(name.to_string());
        self.offset.push(offset as f32);
        self.scale.push(scale as f32);
        self.loss_weight.push(weight);
    }

    /// The training target for `params`.
    pub fn encode(&self, params: &SkeletonParams) -> Result<Vec<f32>> {
        let k = self.num_bases;
        if params.alpha.len() != k {
            return Err(ModelError::ShapeMismatch { what: "alpha".into(), expected: k, got: params.alpha.len() });
        }
        let physical = params.to_vector();
        let alpha_0 = physical[0];
        let mut v: Vec<f64> = physical.iter().copied().collect();
        for a in &mut v[1..k] {
            *a /= alpha_0;
        }
        Ok(v.iter().enumerate().map(|(i, &x)| ((x - self.offset[i] as f64) / self.scale[i] as f64) as f32).collect())
    }

    /// The physical vector `[alpha | sin/cos | T | 1/f]` of one normalised prediction.
    pub fn decode(&self, normalised: &[f32]) -> Result<Vec<f64>> {
        let (k, p) = (self.num_bases, num_params(self.num_bases));
        if normalised.len() != p {
            return Err(ModelError::ShapeMismatch {
                what: "interpreter output".into(),
                expected: p,
                got: normalised.len(),
            });
        }
        let mut v: Vec<f64> = normalised
            .iter()
            .enumerate()
            .map(|(i, &x)| x as f64 * self.scale[i] as f64 + self.offset[i] as f64)
            .collect();
        let alpha_0 = v[0];
        for a in &mut v[1..k] {
            *a *= alpha_0;
        }
        Ok(v)
    }

    /// Decodes into [`SkeletonParams`] (angles from the sin/cos pairs by atan2).
    pub fn decode_params(&self, normalised: &[f32]) -> Result<SkeletonParams> {
        SkeletonParams::from_vector(self.num_bases, &self.decode(normalised)?)
    }

    /// Index of the first sin/cos entry.
    pub fn rotation_offset(&self) -> usize {
        self.num_bases
    }

    /// Index of the first translation entry.
    pub fn translation_offset(&self) -> usize {
        self.num_bases + ROTATION_PARAMS
    }
}
