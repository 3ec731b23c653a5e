//! The projection layer (paper Eq. 2, 3) as a differentiable burn module, and the losses built on
//! it. It mirrors [`crate::camera::project`] on batches: `Y = Σ_k alpha_k B_k`,
//! `q = Rz(roll)·Rx(elevation)·Ry(azimuth)·Y + T`, `x = q_xy / (1 + q_z·(1/f))`.
//! Gradients come from autodiff; `tests/nn.rs` checks them against the analytic Jacobian
//! [`crate::camera::projection_jacobian`].

use burn::prelude::*;

use super::codec::ParamCodec;
use crate::skeleton::Skeleton;

/// Smallest `1 + q_z/f` allowed: keeps a point that a bad prediction puts behind the camera
/// from producing an infinite loss while training.
const MIN_DEPTH_FACTOR: f32 = 1e-2;

/// The base shapes of one skeleton, on a device.
#[derive(Debug, Clone)]
pub struct ProjectionLayer {
    /// `[K, 3·N]`, row `k` = `B_k` with x, y, z rows concatenated.
    bases: Tensor<2>,
    num_keypoints: usize,
}

impl ProjectionLayer {
    pub fn new(skeleton: &Skeleton, device: &Device) -> ProjectionLayer {
        let n = skeleton.num_keypoints();
        let k = skeleton.num_bases();
        let mut values = Vec::with_capacity(k * 3 * n);
        for b in &skeleton.base_shapes {
            for row in 0..3 {
                values.extend((0..n).map(|i| b[(row, i)] as f32));
            }
        }
        let bases = Tensor::from_data(TensorData::new(values, [k, 3 * n]), device);
        ProjectionLayer { bases, num_keypoints: n }
    }

    pub fn num_bases(&self) -> usize {
        self.bases.dims()[0]
    }

    /// `Y = Σ_k alpha_k B_k`: `[B, K]` → `[B, 3, N]`.
    pub fn shape(&self, alpha: Tensor<2>) -> Tensor<3> {
        let b = alpha.dims()[0];
        alpha.matmul(self.bases.clone()).reshape([b, 3, self.num_keypoints])
    }

    /// Physical parameters `[B, P]` (layout of `SkeletonParams::to_vector`) → `[B, 2, N]` image
    /// points in input pixels about the principal point.
    pub fn forward(&self, params: Tensor<2>) -> Tensor<3> {
        let k = self.num_bases();
        let y = self.shape(params.clone().narrow(1, 0, k));
        let pair = |i: usize| unit_pair(params.clone().narrow(1, k + 2 * i, 2));
        let ((s_el, c_el), (s_az, c_az), (s_roll, c_roll)) = (pair(0), pair(1), pair(2));
        let coord = |row: usize| y.clone().narrow(1, row, 1).squeeze_dim::<2>(1);
        let (x, yy, z) = (coord(0), coord(1), coord(2));
        // Ry(azimuth), then Rx(elevation), then Rz(roll), each written out on the [B, N] rows.
        let (x1, z1) = (c_az.clone() * x.clone() + s_az.clone() * z.clone(), c_az * z - s_az * x);
        let (y2, z2) = (c_el.clone() * yy.clone() - s_el.clone() * z1.clone(), s_el * yy + c_el * z1);
        let (x3, y3) = (c_roll.clone() * x1.clone() - s_roll.clone() * y2.clone(), s_roll * x1 + c_roll * y2);
        let t = |i: usize| params.clone().narrow(1, k + 6 + i, 1);
        let (qx, qy, qz) = (x3 + t(0), y3 + t(1), z2 + t(2));
        let inv_focal = params.clone().narrow(1, k + 9, 1);
        let depth = (qz * inv_focal + 1.0).clamp_min(MIN_DEPTH_FACTOR);
        Tensor::stack::<3>(vec![qx / depth.clone(), qy / depth], 1)
    }
}

/// `(s, c) / sqrt(s² + c²)` of a `[B, 2]` sin/cos pair, as two `[B, 1]` columns (so that the
/// angle is `atan2(s, c)` whatever the pair's length, as `SkeletonParams::from_vector` reads it).
fn unit_pair(pair: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let norm = pair.clone().powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt();
    let unit = pair / norm;
    (unit.clone().narrow(1, 0, 1), unit.narrow(1, 1, 1))
}

/// The codec's affine map and `alpha_k = alpha_0 · a_k` on a batch: normalised `[B, P]` →
/// physical `[B, P]`.
#[derive(Debug, Clone)]
pub struct ParamDecoder {
    scale: Tensor<2>,
    offset: Tensor<2>,
    num_bases: usize,
}

impl ParamDecoder {
    pub fn new(codec: &ParamCodec, device: &Device) -> ParamDecoder {
        let p = codec.len();
        let row = |v: &[f32]| Tensor::from_data(TensorData::new(v.to_vec(), [1, p]), device);
        ParamDecoder { scale: row(&codec.scale), offset: row(&codec.offset), num_bases: codec.num_bases }
    }

    pub fn forward(&self, normalised: Tensor<2>) -> Tensor<2> {
        let [_, p] = normalised.dims();
        let k = self.num_bases;
        let v = normalised * self.scale.clone() + self.offset.clone();
        let alpha_0 = v.clone().narrow(1, 0, 1);
        let alpha_rest = v.clone().narrow(1, 1, k - 1) * alpha_0.clone();
        Tensor::cat(vec![alpha_0, alpha_rest, v.narrow(1, k, p - k)], 1)
    }
}

/// Weighted squared error of normalised parameters, mean over the batch: `[B, P]`, `[B, P]`,
/// weights `[1, P]` → scalar.
pub fn parameter_loss(predicted: Tensor<2>, target: Tensor<2>, weights: Tensor<2>) -> Tensor<1> {
    ((predicted - target).powi_scalar(2) * weights).sum_dim(1).mean()
}

/// 3D keypoint loss in the object frame: mean squared distance between `[B, 3, N]` shapes,
/// divided by each sample's squared skeleton diagonal `[B, 1]`.
pub fn keypoint_3d_loss(predicted: Tensor<3>, target: Tensor<3>, diagonal_sq: Tensor<2>) -> Tensor<1> {
    let [b, _, n] = predicted.dims();
    let per_sample: Tensor<2> = (predicted - target).powi_scalar(2).reshape([b, 3 * n]).sum_dim(1);
    (per_sample / diagonal_sq).mean() / n as f32
}

/// 2D reprojection loss of stage 3 (end-to-end, paper Sec. "Training"): mean squared pixel
/// distance of the visible keypoints (`visible` `[B, N]` of 0/1), divided by `scale²`.
pub fn reprojection_loss(projected: Tensor<3>, target: Tensor<3>, visible: Tensor<2>, scale: f32) -> Tensor<1> {
    let d2: Tensor<2> = (projected - target).powi_scalar(2).sum_dim(1).squeeze_dim(1);
    let count = visible.clone().sum().clamp_min(1.0);
    (d2 * visible).sum() / count / (scale * scale)
}
