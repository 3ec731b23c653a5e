//! The networks of the paper's Method section in burn, generic over burn's devices (CPU `flex`
//! here; CUDA or wgpu where a user enables them): the keypoint estimator, the 3D interpreter,
//! the parameter normalisation between them and the skeletons, and the differentiable
//! projection layer with its losses.

pub mod backbone_tail;
pub mod flops;
pub mod heatmap_head;
pub mod interpreter;
pub mod keypoint_net;
pub mod projection;

pub use crate::contract::network as config;
pub use crate::contract::{InterpreterConfig, KeypointNetConfig, NetworkConfig, ParamCodec, TrainingConfig, codec};
pub use heatmap_head::{HeatmapHead, HeatmapHeadConfig};
pub use interpreter::Interpreter;
pub use keypoint_net::{KeypointNet, KeypointOutput};
pub use projection::{ParamDecoder, ProjectionLayer};

use burn::prelude::*;

/// The CPU training device: burn's flex backend with autodiff.
pub fn cpu_training_device() -> Device {
    Device::flex().autodiff()
}

/// The CPU inference device (no autodiff: batch norm uses its running statistics).
pub fn cpu_device() -> Device {
    Device::flex()
}

/// A row-major `f32` buffer as a tensor of the given shape.
pub fn tensor_from<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// A tensor's values, row-major.
pub fn tensor_values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32 tensor data")
}
