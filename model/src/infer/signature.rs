//! The input and output names and sizes of an exported graph, read from its ONNX protobuf.

use prost::Message;

use crate::error::{ModelError, Result};
use crate::export::onnx::{ModelProto, tensor_shape_proto::dimension::Value};

/// From the ONNX file: the input's name and non-batch dims; output names and per-sample sizes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GraphSignature {
    pub input_name: String,
    pub input_dims: Vec<usize>,
    pub output_names: Vec<String>,
    pub output_values: Vec<usize>,
}

impl GraphSignature {
    /// `[batch, input dims...]`.
    pub fn batch_shape(&self, batch: usize) -> Vec<usize> {
        std::iter::once(batch).chain(self.input_dims.iter().copied()).collect()
    }

    /// Reads the signature of a serialized ONNX model (the batch must be its first dimension).
    pub fn read(bytes: &[u8]) -> Result<GraphSignature> {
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
            let (batch, rest) =
                shape.dim.split_first().ok_or_else(|| bad(format!("{:?} has no dimensions", v.name)))?;
            if matches!(batch.value, Some(Value::DimValue(n)) if n < 1) {
                return Err(bad(format!("{:?}: batch dimension {:?}", v.name, batch.value)));
            }
            rest.iter()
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
        Ok(GraphSignature {
            input_name: input.name.clone().unwrap_or_default(),
            input_dims: dims(input)?,
            output_names: names,
            output_values: values,
        })
    }
}
