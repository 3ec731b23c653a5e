//! tract: pure-Rust ONNX inference, optimised once per batch size and cached.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use tract_onnx::prelude::*;

use super::{Graph, GraphSignature, check_input};
use crate::error::{ModelError, Result};

/// A failure of tract itself, kept as the source.
fn tract_failed(doing: &str) -> impl FnOnce(TractError) -> ModelError + '_ {
    move |e| ModelError::Inference { backend: "tract".into(), reason: doing.into(), source: Some(e.into()) }
}

type Plan = Arc<TypedRunnableModel>;

/// A graph run by tract.
pub struct TractGraph {
    bytes: Vec<u8>,
    plans: HashMap<usize, Plan>,
    signature: GraphSignature,
}

impl TractGraph {
    pub fn load(path: &Path) -> Result<TractGraph> {
        Self::from_bytes(std::fs::read(path).map_err(crate::error::io_error(path))?)
    }

    /// A graph from its serialized bytes.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<TractGraph> {
        let signature = GraphSignature::read(&bytes)?;
        let mut graph = TractGraph { bytes, plans: HashMap::new(), signature };
        graph.plan(1)?;
        Ok(graph)
    }

    fn plan(&mut self, batch: usize) -> Result<Plan> {
        if let Some(p) = self.plans.get(&batch) {
            return Ok(p.clone());
        }
        let shape = self.signature.batch_shape(batch);
        let bytes = &self.bytes;
        // tract indexes some attributes without checking them (a Conv's `pads` shorter than its
        // kernel's rank panics in `PaddingSpec::compute_one`): a panic while planning a damaged
        // file is this graph's error, not the process's end.
        let planned = std::panic::catch_unwind(|| {
            tract_onnx::onnx()
                .model_for_read(&mut bytes.as_slice())
                .and_then(|m| m.with_input_fact(0, f32::fact(&shape).into()))
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
        });
        let plan = match planned {
            Ok(plan) => plan.map_err(tract_failed("planning the graph"))?,
            Err(_) => {
                return Err(ModelError::Inference {
                    backend: "tract".into(),
                    reason: "planning the graph: tract could not read its operators' attributes".into(),
                    source: None,
                });
            }
        };
        self.plans.insert(batch, plan.clone());
        Ok(plan)
    }
}

impl Graph for TractGraph {
    fn backend(&self) -> &'static str {
        "tract"
    }

    fn signature(&self) -> &GraphSignature {
        &self.signature
    }

    fn run(&mut self, input: &[f32], batch: usize, outputs: &mut [Vec<f32>]) -> Result<()> {
        check_input("tract", input, batch, self.input_values())?;
        let plan = self.plan(batch)?;
        let shape = self.signature.batch_shape(batch);
        let tensor = Tensor::from_shape(&shape, input).map_err(tract_failed("input tensor"))?;
        let result = plan.run(tvec!(tensor.into())).map_err(tract_failed("running the plan"))?;
        for ((value, &per), out) in result.iter().zip(&self.signature.output_values).zip(outputs.iter_mut()) {
            let view = value.to_plain_array_view::<f32>().map_err(tract_failed("reading an output"))?;
            if view.len() != batch * per {
                return Err(ModelError::Inference {
                    backend: "tract".into(),
                    reason: format!("output has {} values, expected {}", view.len(), batch * per),
                    source: None,
                });
            }
            out.clear();
            out.extend(view.iter().copied());
        }
        Ok(())
    }
}
