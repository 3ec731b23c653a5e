//! A trained model written as a model directory: its ONNX graphs and model.json.

use std::path::Path;

use super::{interpreter, interpreter_onnx, keypoint_net, keypoint_net_onnx};
use crate::contract::model_json::{GraphIo, Graphs};
use crate::contract::{INTERPRETER_FILE, KEYPOINTS_FILE, MODEL_JSON, ModelJson};
use crate::error::{Result, io_error};
use crate::nn::{Interpreter, KeypointNet, KeypointNetConfig, NetworkConfig, ParamCodec};
use crate::skeleton::Skeleton;

/// What goes into an exported model directory.
pub struct ModelExport<'a> {
    pub skeleton: &'a Skeleton,
    pub network: &'a NetworkConfig,
    pub interpreter: &'a Interpreter,
    /// A trained keypoint estimator, if there is one (stage 1).
    pub keypoint_net: Option<&'a KeypointNet>,
    pub heatmap_sigma: f64,
    pub training: serde_json::Value,
    pub metrics: serde_json::Value,
}

impl ModelExport<'_> {
    /// Writes `interpreter.onnx`, `keypoints.onnx` (when given) and `model.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<ModelJson> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let codec = ParamCodec::new(self.skeleton);
        let k = self.skeleton.num_keypoints();
        let heatmap_size = self.network.keypoints.heatmap_size();
        let bytes = interpreter_onnx(self.interpreter, &codec, k, heatmap_size);
        let path = dir.join(INTERPRETER_FILE);
        std::fs::write(&path, bytes).map_err(io_error(&path))?;
        let keypoints = match self.keypoint_net {
            Some(net) => Some(write_keypoints_graph(dir, net, &self.network.keypoints)?),
            None => None,
        };
        let graphs = Graphs {
            keypoints,
            labels_interpreter: None,
            interpreter: GraphIo {
                file: INTERPRETER_FILE.into(),
                inputs: vec![interpreter::INPUT.into()],
                outputs: vec![interpreter::OUTPUT.into(), interpreter::OUTPUT_NORMALIZED.into()],
                int8: None,
            },
        };
        let mut json = ModelJson::new(self.skeleton, self.network, self.heatmap_sigma, graphs);
        json.training = self.training.clone();
        json.metrics = self.metrics.clone();
        json.write(&dir.join(MODEL_JSON))?;
        Ok(json)
    }
}

/// Writes `dir/keypoints.onnx` and returns its entry for `model.json`.
pub fn write_keypoints_graph(dir: &Path, net: &KeypointNet, config: &KeypointNetConfig) -> Result<GraphIo> {
    let path = dir.join(KEYPOINTS_FILE);
    std::fs::write(&path, keypoint_net_onnx(net, config)).map_err(io_error(&path))?;
    Ok(keypoints_graph_io())
}

/// What model.json says of `keypoints.onnx` (either estimator: they share the contract).
pub fn keypoints_graph_io() -> GraphIo {
    GraphIo {
        file: KEYPOINTS_FILE.into(),
        inputs: vec![keypoint_net::INPUT.into()],
        outputs: vec![keypoint_net::OUTPUT.into(), keypoint_net::OUTPUT_INITIAL.into()],
        int8: None,
    }
}
