//! Half-precision weights: every float32 initializer with at least [`MIN_ELEMENTS`] values is
//! stored as FLOAT16 (half the bytes) and widened back to float32 by a `Cast` node at the start
//! of the graph. The graph still computes in float32, its inputs and outputs are unchanged, and
//! ONNX Runtime folds the casts once at load; only the weights are rounded (relative error
//! ≤ 2⁻¹¹). Small tensors (biases, constants) stay float32.

use prost::Message;

use super::onnx::{AttributeProto, ModelProto, NodeProto, TensorProto, attribute_proto::AttributeType, tensor_proto};
use crate::error::{ModelError, Result};

/// Initializers smaller than this stay float32.
pub const MIN_ELEMENTS: usize = 256;

/// What the conversion did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fp16Report {
    pub converted: usize,
    pub bytes_before: usize,
    pub bytes_after: usize,
}

/// The float32 values of an initializer (from `float_data` or little-endian `raw_data`).
fn float_values(t: &TensorProto) -> Option<Vec<f32>> {
    if t.data_type != Some(tensor_proto::DataType::Float as i32) {
        return None;
    }
    if !t.float_data.is_empty() {
        return Some(t.float_data.clone());
    }
    let raw = t.raw_data.as_ref()?;
    Some(raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

/// Rewrites the serialized model `onnx` with float16 weights; a model already converted (or
/// without large float initializers) comes back unchanged.
pub fn weights_to_fp16(onnx: &[u8]) -> Result<(Vec<u8>, Fp16Report)> {
    let mut model =
        ModelProto::decode(onnx).map_err(|e| ModelError::InvalidInput(format!("not an ONNX model: {e}")))?;
    let graph = model.graph.as_mut().ok_or_else(|| ModelError::InvalidInput("ONNX model without a graph".into()))?;
    // An initializer that is also a graph input may be fed by the caller: leave it alone.
    let inputs: Vec<String> = graph.input.iter().filter_map(|i| i.name.clone()).collect();
    let mut casts = Vec::new();
    for t in &mut graph.initializer {
        let Some(name) = t.name.clone() else { continue };
        let Some(values) = float_values(t).filter(|v| v.len() >= MIN_ELEMENTS) else { continue };
        if inputs.contains(&name) {
            continue;
        }
        let half_name = format!("{name}_fp16");
        t.name = Some(half_name.clone());
        t.data_type = Some(tensor_proto::DataType::Float16 as i32);
        t.float_data.clear();
        t.raw_data = Some(values.iter().flat_map(|v| half::f16::from_f32(*v).to_le_bytes()).collect());
        casts.push(NodeProto {
            input: vec![half_name],
            output: vec![name.clone()],
            name: Some(format!("{name}_to_float")),
            op_type: Some("Cast".into()),
            attribute: vec![AttributeProto {
                name: Some("to".into()),
                i: Some(tensor_proto::DataType::Float as i64),
                r#type: Some(AttributeType::Int as i32),
                ..Default::default()
            }],
            ..Default::default()
        });
    }
    let converted = casts.len();
    // Nodes must be in topological order: the casts come first.
    casts.append(&mut graph.node);
    graph.node = casts;
    let bytes = model.encode_to_vec();
    let report = Fp16Report { converted, bytes_before: onnx.len(), bytes_after: bytes.len() };
    Ok((bytes, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::graph::{Dim, GraphBuilder};
    use crate::infer::{self, Backend};

    /// y = x · W + b with a W large enough to convert, run before and after with tract.
    #[test]
    fn converted_weights_give_the_same_outputs_to_fp16_precision() {
        let (n_in, n_out) = (32, 24);
        let w: Vec<f32> = (0..n_in * n_out).map(|i| ((i * 37 % 101) as f32 - 50.0) / 37.0).collect();
        let mut g = GraphBuilder::new("gemm");
        let x = g.input("x", &[Dim::Symbolic("batch"), Dim::Fixed(n_in)]);
        let wn = g.constant_f32("w", &[n_in, n_out], w);
        let bn = g.constant_f32("b", &[n_out], vec![0.5; n_out]);
        g.node_into("Gemm", &[&x, &wn, &bn], "y", &[]);
        g.output("y", &[Dim::Symbolic("batch"), Dim::Fixed(n_out)]);
        let f32_bytes = g.finish("test");
        let (f16_bytes, report) = weights_to_fp16(&f32_bytes).unwrap();
        assert_eq!(report.converted, 1, "the weight matrix, not the bias");
        assert!(report.bytes_after * 10 < report.bytes_before * 6, "{report:?}");
        let (again, second) = weights_to_fp16(&f16_bytes).unwrap();
        assert_eq!((second.converted, again.len()), (0, f16_bytes.len()), "converting twice changes nothing");

        let dir = tempfile::tempdir().unwrap();
        let run = |bytes: &[u8], file: &str| {
            let path = dir.path().join(file);
            std::fs::write(&path, bytes).unwrap();
            let mut graph = infer::load(&path, Backend::Tract, 1).unwrap();
            let input: Vec<f32> = (0..2 * n_in).map(|i| (i as f32 * 0.1).sin()).collect();
            let mut outputs = vec![Vec::new()];
            graph.run(&input, 2, &mut outputs).unwrap();
            outputs.remove(0)
        };
        let (a, b) = (run(&f32_bytes, "f32.onnx"), run(&f16_bytes, "f16.onnx"));
        assert_eq!(a.len(), b.len());
        let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs() / p.abs().max(1.0)).fold(0f32, f32::max);
        assert!(worst < 2e-3, "worst relative difference {worst}");
        assert!(worst > 0.0, "the weights were rounded");
    }
}
