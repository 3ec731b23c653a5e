//! The model contract: what a shipped model directory holds and how to read it, without any
//! training code. `model.json` (`model_json`), the normalisation between the interpreter's
//! output and a skeleton's parameters (`codec`), and the network and training configuration it
//! records (`network`). The serving path (`predict`, the node) reads models through this alone;
//! `export` writes them.

pub mod codec;
pub mod model_json;
pub mod network;
mod validate;

pub use codec::ParamCodec;
pub use model_json::{Int8Measurement, ModelJson, QuantScheme, QuantizedGraph};
pub use network::{InterpreterConfig, KeypointNetConfig, NetworkConfig, TrainingConfig};
pub use validate::ContractViolation;

pub const INTERPRETER_FILE: &str = "interpreter.onnx";
/// The stage-2 interpreter kept next to a fine-tuned one, for lifting labels.
pub const LABELS_INTERPRETER_FILE: &str = "interpreter_labels.onnx";
pub const KEYPOINTS_FILE: &str = "keypoints.onnx";
pub const MODEL_JSON: &str = "model.json";
