//! Category skeletons: keypoints, edges and base shapes, `Y = Σ_k alpha_k B_k` (paper Eq. 1).
//!
//! `B_0` is the category's mean shape and its coefficient `alpha_0` the overall scale; `B_1..` are
//! deformation bases. A sample's structural parameters are `alpha_k = alpha_0 · a_k` for `k ≥ 1`,
//! where the scale-free shape coefficients `a_k` lie in the category's `alpha_range`; this keeps
//! `Y` linear in `alpha` as the projection layer needs.
//!
//! Object frame (for every category): y up, z towards the object's front, x to the object's own
//! left (right-handed). `left`/`right` in keypoint names are the object's own sides.

pub mod cad_cars;
mod car;
mod file;
pub mod keypointnet;
mod paper;
pub mod pca;
pub mod validation;

pub use file::SkeletonFile;

use nalgebra::{DMatrix, DVector, Matrix3xX, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result, ensure_finite};

/// A closed interval `[lo, hi]`.
pub type Range = [f64; 2];

/// The names `Skeleton::builtin` accepts.
pub const BUILTIN: [&str; 7] = ["chair", "chair_keypointnet", "swivelchair", "bed", "sofa", "table", "car"];

/// A shape expressed in a skeleton's basis (`Skeleton::fit_shape`).
#[derive(Debug, Clone)]
pub struct ShapeFit {
    pub alpha: DVector<f64>,
    pub translation: Vector3<f64>,
    /// RMSE over the keypoints of the 3D distance between the shape and the fit.
    pub residual: f64,
}

/// Sampling ranges of every parameter in `S = {alpha, R, T, 1/f}` for one category.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamRanges {
    /// Range of `alpha_0`, the scale of the mean shape (pixels per shape unit).
    pub scale: Range,
    /// Ranges of the scale-free shape coefficients `a_k = alpha_k / alpha_0`, one per deformation basis.
    pub shape: Vec<Range>,
    /// Rotation about the camera x axis in radians; π is a level camera seeing the object upright.
    pub elevation: Range,
    /// Rotation about the object's up axis in radians.
    pub azimuth: Range,
    /// In-plane rotation about the optical axis in radians.
    pub roll: Range,
    /// Translation ranges (x, y, z) in input pixels.
    pub translation: [Range; 3],
    /// Focal length range in input pixels (the network predicts `1/f`).
    pub focal: Range,
}

/// A category's 3D skeleton model.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub category: String,
    pub keypoint_names: Vec<String>,
    /// Pairs of keypoint indices (0-based).
    pub edges: Vec<[usize; 2]>,
    /// `B_k`, each 3×N; `base_shapes[0]` is the mean shape.
    pub base_shapes: Vec<Matrix3xX<f64>>,
    /// A short name per basis (`mean`, then what each deformation does).
    pub base_names: Vec<String>,
    pub ranges: ParamRanges,
    /// Input plane (width, height) in pixels that the ranges refer to.
    pub image_size: [u32; 2],
    /// Where the numbers come from, and their license.
    pub attribution: String,
}

impl Skeleton {
    /// One of the skeletons shipped in `model/assets/` (see [`BUILTIN`]).
    pub fn builtin(name: &str) -> Result<Skeleton> {
        match name {
            "chair" | "swivelchair" | "bed" | "sofa" | "table" => paper::load(name),
            "car" => car::load(),
            "chair_keypointnet" => SkeletonFile::from_json(
                "chair_keypointnet_pca.json",
                include_str!("../../assets/chair_keypointnet_pca.json"),
            )?
            .into_skeleton(),
            _ => Err(ModelError::UnknownCategory { name: name.to_string(), known: BUILTIN.join(", ") }),
        }
    }

    /// Reads a skeleton in the canonical file format (what `SkeletonFile` writes).
    pub fn from_file(path: &std::path::Path) -> Result<Skeleton> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ModelError::Io { path: path.to_path_buf(), source })?;
        SkeletonFile::from_json(&path.display().to_string(), &text)?.into_skeleton()
    }

    pub fn num_keypoints(&self) -> usize {
        self.keypoint_names.len()
    }

    /// K, the number of base shapes including the mean.
    pub fn num_bases(&self) -> usize {
        self.base_shapes.len()
    }

    pub fn keypoint_index(&self, name: &str) -> Option<usize> {
        self.keypoint_names.iter().position(|n| n == name)
    }

    /// `Y = Σ_k alpha_k B_k` (paper Eq. 1), 3×N in the object frame.
    pub fn shape(&self, alpha: &[f64]) -> Result<Matrix3xX<f64>> {
        if alpha.len() != self.num_bases() {
            return Err(ModelError::ShapeMismatch {
                what: format!("alpha for {}", self.category),
                expected: self.num_bases(),
                got: alpha.len(),
            });
        }
        for (k, &a) in alpha.iter().enumerate() {
            ensure_finite(&format!("alpha[{k}]"), a)?;
        }
        let mut y = Matrix3xX::zeros(self.num_keypoints());
        for (b, &a) in self.base_shapes.iter().zip(alpha) {
            y += b * a;
        }
        Ok(y)
    }

    /// The least-squares `Y ≈ Σ_k alpha_k B_k + t` of object-frame keypoints `y` (3×N): how a
    /// shape from elsewhere (a mesh's placed keypoints) is expressed in this skeleton's basis.
    pub fn fit_shape(&self, y: &Matrix3xX<f64>) -> ShapeFit {
        let (n, k) = (self.num_keypoints(), self.num_bases());
        let mut a = DMatrix::zeros(3 * n, k + 3);
        let mut b = DVector::zeros(3 * n);
        for i in 0..n {
            for r in 0..3 {
                for (j, base) in self.base_shapes.iter().enumerate() {
                    a[(3 * i + r, j)] = base[(r, i)];
                }
                a[(3 * i + r, k + r)] = 1.0;
                b[3 * i + r] = y[(r, i)];
            }
        }
        let x = a.clone().svd(true, true).solve(&b, 1e-12).unwrap_or_else(|_| DVector::zeros(k + 3));
        let residual = ((&a * &x - &b).norm_squared() / n.max(1) as f64).sqrt();
        ShapeFit { alpha: x.rows(0, k).into_owned(), translation: Vector3::new(x[k], x[k + 1], x[k + 2]), residual }
    }

    /// The structural parameters `alpha` of scale `scale` and shape coefficients `a_k`.
    pub fn alpha_from_shape_coefficients(&self, scale: f64, coefficients: &[f64]) -> DVector<f64> {
        let mut alpha = DVector::zeros(self.num_bases());
        alpha[0] = scale;
        for (k, &a) in coefficients.iter().enumerate() {
            alpha[k + 1] = scale * a;
        }
        alpha
    }

    /// Length of the diagonal of the axis-aligned box around `y` (the paper's unit for 3D error).
    pub fn diagonal(y: &Matrix3xX<f64>) -> f64 {
        let mut d2 = 0.0;
        for r in 0..3 {
            let row = y.row(r);
            let (lo, hi) = (row.min(), row.max());
            d2 += (hi - lo) * (hi - lo);
        }
        d2.sqrt()
    }

    /// The canonical serialisable form (what model.json embeds).
    pub fn to_file(&self) -> SkeletonFile {
        SkeletonFile::from_skeleton(self)
    }

    /// Checks the invariants every loader must uphold; called by each loader.
    pub(crate) fn validated(self, asset: &str) -> Result<Skeleton> {
        use crate::error::malformed;
        let n = self.keypoint_names.len();
        if n == 0 {
            return Err(malformed(asset, "no keypoints"));
        }
        if self.base_shapes.is_empty() {
            return Err(malformed(asset, "no base shapes"));
        }
        if self.base_names.len() != self.base_shapes.len() {
            return Err(malformed(
                asset,
                format!("{} base names for {} base shapes", self.base_names.len(), self.base_shapes.len()),
            ));
        }
        for (k, b) in self.base_shapes.iter().enumerate() {
            if b.ncols() != n {
                return Err(malformed(asset, format!("base shape {k} has {} points, expected {n}", b.ncols())));
            }
            if let Some(v) = b.iter().find(|v| !v.is_finite()) {
                return Err(malformed(asset, format!("base shape {k} holds {v}")));
            }
        }
        for e in &self.edges {
            if e[0] >= n || e[1] >= n || e[0] == e[1] {
                return Err(malformed(asset, format!("edge {e:?} does not join two of the {n} keypoints")));
            }
        }
        if self.ranges.shape.len() + 1 != self.base_shapes.len() {
            return Err(malformed(
                asset,
                format!(
                    "{} shape ranges for {} deformation bases",
                    self.ranges.shape.len(),
                    self.base_shapes.len() - 1
                ),
            ));
        }
        let r = &self.ranges;
        let all = [r.scale, r.elevation, r.azimuth, r.roll, r.focal]
            .into_iter()
            .chain(r.shape.iter().copied())
            .chain(r.translation.iter().copied());
        for range in all {
            if !(range[0].is_finite() && range[1].is_finite() && range[0] <= range[1]) {
                return Err(malformed(asset, format!("bad range {range:?}")));
            }
        }
        if r.focal[0] <= 0.0 {
            return Err(malformed(asset, format!("focal range {:?} must be > 0", r.focal)));
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(dup) = self.keypoint_names.iter().find(|n| !seen.insert(*n)) {
            return Err(malformed(asset, format!("keypoint name {dup:?} twice")));
        }
        Ok(self)
    }
}
