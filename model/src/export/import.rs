//! Reading the weights of our own exported graphs back into burn modules, so stage 3 can start
//! from a shipped model directory (whose `runs/` checkpoints a user does not have). Only the
//! initializer names `layers.rs` writes are read; float16 initializers (`fp16.rs`: `NAME_fp16`)
//! are widened back.

use std::collections::HashMap;

use burn::module::Param;
use burn::nn::Linear;
use prost::Message;

use super::onnx::{ModelProto, TensorProto, tensor_proto::DataType};
use crate::error::{ModelError, Result};
use crate::nn::{Interpreter, InterpreterConfig, tensor_from};
use burn::prelude::*;

/// An initializer's dimensions and values.
pub type Weights = (Vec<usize>, Vec<f32>);

/// Dimensions and values of every float initializer, by the name its layer gave it.
pub fn float_initializers(onnx: &[u8]) -> Result<HashMap<String, Weights>> {
    let model = ModelProto::decode(onnx).map_err(|e| ModelError::InvalidInput(format!("not an ONNX model: {e}")))?;
    let graph = model.graph.ok_or_else(|| ModelError::InvalidInput("ONNX model without a graph".into()))?;
    Ok(graph.initializer.iter().filter_map(|t| Some((t.name.clone()?, values(t)?))).map(strip_fp16).collect())
}

/// `hidden0.weight_13_fp16` → `hidden0.weight`: `GraphBuilder` makes names unique with a
/// `_N` counter, `fp16.rs` adds `_fp16`.
fn strip_fp16((name, v): (String, Weights)) -> (String, Weights) {
    let name = name.strip_suffix("_fp16").unwrap_or(&name);
    let base = match name.rsplit_once('_') {
        Some((base, n)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => base,
        _ => name,
    };
    (base.to_string(), v)
}

fn values(t: &TensorProto) -> Option<Weights> {
    let dims = t.dims.iter().map(|&d| d as usize).collect();
    let raw = t.raw_data.as_deref().unwrap_or_default();
    let v = match t.data_type {
        Some(d) if d == DataType::Float as i32 && !t.float_data.is_empty() => t.float_data.clone(),
        Some(d) if d == DataType::Float as i32 => {
            raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
        }
        Some(d) if d == DataType::Float16 as i32 => {
            raw.chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect()
        }
        _ => return None,
    };
    Some((dims, v))
}

/// The interpreter of `interpreter.onnx` as a trainable burn module of `config`'s shape (the
/// shapes are checked against the graph's).
pub fn interpreter_from_onnx(
    onnx: &[u8],
    config: &InterpreterConfig,
    num_keypoints: usize,
    cells: usize,
    num_params: usize,
    device: &Device,
) -> Result<Interpreter> {
    let weights = float_initializers(onnx)?;
    let mut model = Interpreter::new(config, num_keypoints, cells, num_params, device);
    let load = |layer: &mut Linear, name: &str| -> Result<()> {
        let [rows, cols] = layer.weight.dims();
        let tensor = |suffix: &str, want: Vec<usize>| -> Result<Vec<f32>> {
            let key = format!("{name}.{suffix}");
            let (dims, v) = weights.get(&key).ok_or_else(|| ModelError::Onnx {
                what: "interpreter.onnx".into(),
                reason: format!("no initializer {key}: not an inn3d interpreter of this shape"),
            })?;
            if *dims != want {
                return Err(ModelError::Onnx {
                    what: "interpreter.onnx".into(),
                    reason: format!("{key} is {dims:?}, the network config needs {want:?}"),
                });
            }
            Ok(v.clone())
        };
        layer.weight = Param::from_tensor(tensor_from(tensor("weight", vec![rows, cols])?, [rows, cols], device));
        if layer.bias.is_some() {
            layer.bias = Some(Param::from_tensor(tensor_from(tensor("bias", vec![cols])?, [cols], device)));
        }
        Ok(())
    };
    if let Some(encoder) = model.keypoint_encoder.as_mut() {
        load(encoder, "keypoint_encoder")?;
    }
    for (i, layer) in model.hidden.iter_mut().enumerate() {
        load(layer, &format!("hidden{i}"))?;
    }
    load(&mut model.output, "output")?;
    Ok(model)
}
