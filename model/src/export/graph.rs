//! A small builder over the prost ONNX types: named inputs and outputs with a symbolic batch
//! dimension, f32/i64 initializers, nodes with attributes. Written by hand because burn-onnx's
//! exporter cannot name graph inputs/outputs or keep the batch dimension dynamic.

use prost::Message;

use super::onnx::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, TensorProto, TensorShapeProto, TypeProto,
    ValueInfoProto, attribute_proto::AttributeType, tensor_proto::DataType, tensor_shape_proto, type_proto,
};

/// The opset the graphs use (ReduceMean still takes `axes` as an attribute here).
pub const OPSET: i64 = 17;
/// ONNX IR version of opset 17.
const IR_VERSION: i64 = 8;

/// One dimension of a graph input or output.
#[derive(Debug, Clone)]
pub enum Dim {
    Fixed(usize),
    Symbolic(&'static str),
}

/// An attribute value.
#[derive(Debug, Clone)]
pub enum Attr {
    Int(i64),
    Ints(Vec<i64>),
    Float(f32),
    Str(&'static str),
}

#[derive(Debug, Default)]
pub struct GraphBuilder {
    graph: GraphProto,
    counter: usize,
}

fn value_info(name: &str, dims: &[Dim]) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| tensor_shape_proto::Dimension {
            value: Some(match d {
                Dim::Fixed(n) => tensor_shape_proto::dimension::Value::DimValue(*n as i64),
                Dim::Symbolic(s) => tensor_shape_proto::dimension::Value::DimParam(s.to_string()),
            }),
            ..Default::default()
        })
        .collect();
    ValueInfoProto {
        name: Some(name.to_string()),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: Some(DataType::Float as i32),
                shape: Some(TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

impl GraphBuilder {
    pub fn new(name: &str) -> GraphBuilder {
        GraphBuilder { graph: GraphProto { name: Some(name.to_string()), ..Default::default() }, counter: 0 }
    }

    /// A float32 graph input.
    pub fn input(&mut self, name: &str, dims: &[Dim]) -> String {
        self.graph.input.push(value_info(name, dims));
        name.to_string()
    }

    /// Declares `value` a float32 graph output.
    pub fn output(&mut self, value: &str, dims: &[Dim]) {
        self.graph.output.push(value_info(value, dims));
    }

    /// A float32 constant (row-major `values` of shape `dims`).
    pub fn constant_f32(&mut self, name: &str, dims: &[usize], values: Vec<f32>) -> String {
        debug_assert_eq!(dims.iter().product::<usize>(), values.len());
        let name = self.unique(name);
        self.graph.initializer.push(TensorProto {
            name: Some(name.clone()),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: Some(DataType::Float as i32),
            float_data: values,
            ..Default::default()
        });
        name
    }

    /// A one-dimensional int64 constant.
    pub fn constant_i64(&mut self, name: &str, values: Vec<i64>) -> String {
        let name = self.unique(name);
        self.graph.initializer.push(TensorProto {
            name: Some(name.clone()),
            dims: vec![values.len() as i64],
            data_type: Some(DataType::Int64 as i32),
            int64_data: values,
            ..Default::default()
        });
        name
    }

    /// Adds `op` and returns the name of its (single) output, `hint` made unique.
    pub fn node(&mut self, op: &str, inputs: &[&str], hint: &str, attrs: &[(&str, Attr)]) -> String {
        let output = self.unique(hint);
        self.node_into(op, inputs, &output, attrs);
        output
    }

    /// Adds `op` writing to the given output name (used for the graph's named outputs).
    pub fn node_into(&mut self, op: &str, inputs: &[&str], output: &str, attrs: &[(&str, Attr)]) {
        let attribute = attrs.iter().map(|(name, a)| attribute(name, a)).collect();
        let name = self.unique(&format!("{op}_node"));
        self.graph.node.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            name: Some(name),
            op_type: Some(op.to_string()),
            attribute,
            ..Default::default()
        });
    }

    fn unique(&mut self, hint: &str) -> String {
        self.counter += 1;
        format!("{hint}_{}", self.counter)
    }

    /// The serialized model.
    pub fn finish(self, doc: &str) -> Vec<u8> {
        let model = ModelProto {
            ir_version: Some(IR_VERSION),
            opset_import: vec![OperatorSetIdProto { domain: Some(String::new()), version: Some(OPSET) }],
            producer_name: Some("inn3d".into()),
            producer_version: Some(env!("CARGO_PKG_VERSION").into()),
            doc_string: Some(doc.to_string()),
            graph: Some(self.graph),
            ..Default::default()
        };
        model.encode_to_vec()
    }
}

fn attribute(name: &str, a: &Attr) -> AttributeProto {
    let mut p = AttributeProto { name: Some(name.to_string()), ..Default::default() };
    match a {
        Attr::Int(v) => {
            p.i = Some(*v);
            p.r#type = Some(AttributeType::Int as i32);
        }
        Attr::Ints(v) => {
            p.ints = v.clone();
            p.r#type = Some(AttributeType::Ints as i32);
        }
        Attr::Float(v) => {
            p.f = Some(*v);
            p.r#type = Some(AttributeType::Float as i32);
        }
        Attr::Str(v) => {
            p.s = Some(v.as_bytes().to_vec());
            p.r#type = Some(AttributeType::String as i32);
        }
    }
    p
}
