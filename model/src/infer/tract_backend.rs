//! tract: pure-Rust ONNX inference, optimised once per batch size and cached.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use prost::Message;
use tract_onnx::prelude::*;

use super::{Graph, check_input};
use crate::error::{ModelError, Result};
use crate::export::onnx::{ModelProto, tensor_shape_proto::dimension::Value};

fn tract_error(reason: impl std::fmt::Display) -> ModelError {
    ModelError::Inference { backend: "tract".into(), reason: reason.to_string() }
}

type Plan = Arc<TypedRunnableModel>;

/// A graph run by tract.
pub struct TractGraph {
    bytes: Vec<u8>,
    plans: HashMap<usize, Plan>,
    input_dims: Vec<usize>,
    output_names: Vec<String>,
    output_values: Vec<usize>,
}

/// From the ONNX file: the input's name and non-batch dims; output names and per-sample sizes.
pub(crate) struct GraphIo {
    pub input_name: String,
    pub input_dims: Vec<usize>,
    pub output_names: Vec<String>,
    pub output_values: Vec<usize>,
}

pub(crate) fn graph_io(bytes: &[u8]) -> Result<GraphIo> {
    let bad = |reason: String| ModelError::Onnx { what: "graph".into(), reason };
    let model = ModelProto::decode(bytes).map_err(|e| bad(e.to_string()))?;
    let graph = model.graph.ok_or_else(|| bad("no graph".into()))?;
    let dims = |v: &crate::export::onnx::ValueInfoProto| -> Result<Vec<usize>> {
        let shape = v
            .r#type
            .as_ref()
            .and_then(|t| match &t.value {
                Some(crate::export::onnx::type_proto::Value::TensorType(t)) => t.shape.clone(),
                _ => None,
            })
            .ok_or_else(|| bad(format!("{:?} has no tensor shape", v.name)))?;
        shape.dim[1..]
            .iter()
            .map(|d| match d.value {
                Some(Value::DimValue(n)) if n > 0 => Ok(n as usize),
                _ => Err(bad(format!("{:?}: only the first dimension may be symbolic", v.name))),
            })
            .collect()
    };
    let input = graph.input.first().ok_or_else(|| bad("no input".into()))?;
    let mut names = Vec::new();
    let mut values = Vec::new();
    for o in &graph.output {
        names.push(o.name.clone().unwrap_or_default());
        values.push(dims(o)?.iter().product());
    }
    Ok(GraphIo {
        input_name: input.name.clone().unwrap_or_default(),
        input_dims: dims(input)?,
        output_names: names,
        output_values: values,
    })
}

impl TractGraph {
    pub fn load(path: &Path) -> Result<TractGraph> {
        let bytes = std::fs::read(path).map_err(crate::error::io_error(path))?;
        let GraphIo { input_dims, output_names, output_values, .. } = graph_io(&bytes)?;
        let mut graph = TractGraph { bytes, plans: HashMap::new(), input_dims, output_names, output_values };
        graph.plan(1)?;
        Ok(graph)
    }

    fn plan(&mut self, batch: usize) -> Result<Plan> {
        if let Some(p) = self.plans.get(&batch) {
            return Ok(p.clone());
        }
        let mut shape = vec![batch];
        shape.extend(&self.input_dims);
        let plan = tract_onnx::onnx()
            .model_for_read(&mut self.bytes.as_slice())
            .and_then(|m| m.with_input_fact(0, f32::fact(&shape).into()))
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(tract_error)?;
        self.plans.insert(batch, plan.clone());
        Ok(plan)
    }
}

impl Graph for TractGraph {
    fn backend(&self) -> &'static str {
        "tract"
    }

    fn input_values(&self) -> usize {
        self.input_dims.iter().product()
    }

    fn output_names(&self) -> &[String] {
        &self.output_names
    }

    fn output_values(&self) -> &[usize] {
        &self.output_values
    }

    fn run(&mut self, input: &[f32], batch: usize, outputs: &mut [Vec<f32>]) -> Result<()> {
        check_input("tract", input, batch, self.input_values())?;
        let plan = self.plan(batch)?;
        let mut shape = vec![batch];
        shape.extend(&self.input_dims);
        let tensor = Tensor::from_shape(&shape, input).map_err(tract_error)?;
        let result = plan.run(tvec!(tensor.into())).map_err(tract_error)?;
        for ((value, &per), out) in result.iter().zip(&self.output_values).zip(outputs.iter_mut()) {
            let view = value.to_plain_array_view::<f32>().map_err(tract_error)?;
            if view.len() != batch * per {
                return Err(tract_error(format!("output has {} values, expected {}", view.len(), batch * per)));
            }
            out.clear();
            out.extend(view.iter().copied());
        }
        Ok(())
    }
}
