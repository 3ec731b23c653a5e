//! Reading the weights of our own exported graphs back into burn modules, so stage 3 can start
//! from a shipped model directory (whose `runs/` checkpoints a user does not have). Only the
//! initializer names `layers.rs` writes are read; float16 initializers (`fp16.rs`: `NAME_fp16`)
//! are widened back.

use std::collections::HashMap;

use burn::module::{Param, RunningState};
use burn::nn::conv::Conv2d;
use burn::nn::{BatchNorm, Linear};
use prost::Message;

use super::onnx::{GraphProto, ModelProto, TensorProto, tensor_proto::DataType};
use crate::error::{ModelError, Result};
use crate::nn::{Interpreter, InterpreterConfig, KeypointNet, tensor_from};
use burn::prelude::*;

/// An initializer's dimensions and values.
pub type Weights = (Vec<usize>, Vec<f32>);

/// Dimensions and values of every float initializer, by the name its layer gave it.
pub fn float_initializers(onnx: &[u8]) -> Result<HashMap<String, Weights>> {
    Ok(graph_initializers(&decode_graph(onnx)?))
}

fn decode_graph(onnx: &[u8]) -> Result<GraphProto> {
    let model = ModelProto::decode(onnx).map_err(|e| ModelError::InvalidInput(format!("not an ONNX model: {e}")))?;
    model.graph.ok_or_else(|| ModelError::InvalidInput("ONNX model without a graph".into()))
}

fn graph_initializers(graph: &GraphProto) -> HashMap<String, Weights> {
    graph.initializer.iter().filter_map(|t| Some((t.name.clone()?, values(t)?))).map(strip_fp16).collect()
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

/// Looks up initializers by layer name and checks their shapes, for one graph file.
struct Initializers<'a> {
    weights: &'a HashMap<String, Weights>,
    what: &'a str,
}

impl Initializers<'_> {
    /// `name`'s values when it exists with dimensions `want`; `None` when it is absent.
    fn get(&self, name: &str, want: &[usize]) -> Result<Option<Vec<f32>>> {
        match self.weights.get(name) {
            None => Ok(None),
            Some((dims, _)) if dims.as_slice() != want => Err(ModelError::Onnx {
                what: self.what.into(),
                reason: format!("{name} is {dims:?}, the network config needs {want:?}"),
            }),
            Some((_, v)) => Ok(Some(v.clone())),
        }
    }

    fn require(&self, name: &str, want: &[usize]) -> Result<Vec<f32>> {
        self.get(name, want)?.ok_or_else(|| ModelError::Onnx {
            what: self.what.into(),
            reason: format!("no initializer {name}: not an inn3d graph of this shape"),
        })
    }

    /// Whether every tensor of `layer` is there with the shapes of `model_dims`.
    fn matches(&self, layer: &str, parts: &[(&str, Vec<usize>)]) -> bool {
        parts.iter().all(|(p, d)| self.weights.get(&format!("{layer}.{p}")).is_some_and(|(dims, _)| dims == d))
    }
}

fn param<const D: usize>(values: Vec<f32>, dims: [usize; D], device: &Device) -> Param<Tensor<D>> {
    Param::from_tensor(tensor_from(values, dims, device))
}

fn load_linear(w: &Initializers, layer: &mut Linear, name: &str, device: &Device) -> Result<()> {
    let [rows, cols] = layer.weight.dims();
    layer.weight = param(w.require(&format!("{name}.weight"), &[rows, cols])?, [rows, cols], device);
    if layer.bias.is_some() {
        layer.bias = Some(param(w.require(&format!("{name}.bias"), &[cols])?, [cols], device));
    }
    Ok(())
}

fn load_conv(w: &Initializers, layer: &mut Conv2d, name: &str, device: &Device) -> Result<()> {
    let dims = layer.weight.dims();
    layer.weight = param(w.require(&format!("{name}.weight"), &dims)?, dims, device);
    if layer.bias.is_some() {
        layer.bias = Some(param(w.require(&format!("{name}.bias"), &[dims[0]])?, [dims[0]], device));
    }
    Ok(())
}

fn load_batch_norm(w: &Initializers, layer: &mut BatchNorm, name: &str, device: &Device) -> Result<()> {
    let [n] = layer.gamma.dims();
    let get = |part: &str| w.require(&format!("{name}.{part}"), &[n]);
    layer.gamma = param(get("gamma")?, [n], device);
    layer.beta = param(get("beta")?, [n], device);
    layer.running_mean = RunningState::new(tensor_from(get("mean")?, [n], device));
    layer.running_var = RunningState::new(tensor_from(get("var")?, [n], device));
    Ok(())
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
    let w = Initializers { weights: &weights, what: "interpreter.onnx" };
    let mut model = Interpreter::new(config, num_keypoints, cells, num_params, device);
    if let Some(encoder) = model.keypoint_encoder.as_mut() {
        load_linear(&w, encoder, "keypoint_encoder", device)?;
    }
    for (i, layer) in model.hidden.iter_mut().enumerate() {
        load_linear(&w, layer, &format!("hidden{i}"), device)?;
    }
    load_linear(&w, &mut model.output, "output", device)?;
    Ok(model)
}

/// Starts `model` from another estimator's `keypoints.onnx` (a warm start, e.g. a new category
/// from the chair): the convolution trunk and batch norm must have the same shapes and are copied;
/// each head layer is copied when its shape matches too (the last depends on K, so across
/// categories it keeps its fresh initialisation). The refinement, a function of one category's
/// keypoints, is copied only when the whole head was (the same K) and every refinement layer and
/// its form (residual or replacing) agree: one estimator continued on other renders. Returns the
/// copied layers' names.
pub fn keypoint_net_warm_start(onnx: &[u8], model: &mut KeypointNet, device: &Device) -> Result<Vec<String>> {
    let graph = decode_graph(onnx)?;
    let weights = graph_initializers(&graph);
    let w = Initializers { weights: &weights, what: "keypoints.onnx" };
    let mut copied = Vec::new();
    for (s, branch) in model.branches.iter_mut().enumerate() {
        for (c, conv) in branch.convs.iter_mut().enumerate() {
            let name = format!("scale{s}.conv{c}");
            load_conv(&w, conv, &name, device)?;
            copied.push(name);
        }
        let name = format!("scale{s}.wide");
        load_conv(&w, &mut branch.wide, &name, device)?;
        copied.push(name);
    }
    load_batch_norm(&w, &mut model.norm, "norm", device)?;
    copied.push("norm".into());
    // The head: copied while the shapes agree, from the input side on.
    let conv_parts = |c: &Conv2d| vec![("weight", c.weight.dims().to_vec()), ("bias", vec![c.weight.dims()[0]])];
    for (i, conv) in model.head.iter_mut().enumerate() {
        let name = format!("head{i}");
        if !w.matches(&name, &conv_parts(conv)) {
            return Ok(copied);
        }
        load_conv(&w, conv, &name, device)?;
        copied.push(name);
    }
    let linear_parts = |l: &Linear| vec![("weight", l.weight.dims().to_vec()), ("bias", vec![l.weight.dims()[1]])];
    let same_layers =
        model.refinement.iter().enumerate().all(|(i, l)| w.matches(&format!("refine{i}"), &linear_parts(l)));
    let more_layers = w.weights.contains_key(&format!("refine{}.weight", model.refinement.len()));
    if model.refinement.is_empty() || !same_layers || more_layers || residual_refinement(&graph) != model.residual() {
        return Ok(copied);
    }
    for (i, layer) in model.refinement.iter_mut().enumerate() {
        let name = format!("refine{i}");
        load_linear(&w, layer, &name, device)?;
        copied.push(name);
    }
    Ok(copied)
}

/// Whether an exported estimator adds its refinement to the initial heatmaps (an `Add` gives the
/// output) rather than replacing them.
fn residual_refinement(graph: &GraphProto) -> bool {
    let output = graph.output.first().and_then(|o| o.name.clone()).unwrap_or_default();
    graph.node.iter().any(|n| n.op_type.as_deref() == Some("Add") && n.output.contains(&output))
}
