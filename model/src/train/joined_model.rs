//! A trained keypoint estimator joined to an earlier model directory's interpreters: the model
//! directory stage 1 exports (graphs copied, the estimator written, model.json updated).

use std::path::Path;

use crate::contract::model_json::KeypointNaming;
use crate::contract::{KEYPOINTS_FILE, MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result, io_error};
use crate::export::keypoints_graph_io;
use crate::skeleton::Skeleton;

/// Refuses to join an estimator writing `[w, h]` heatmaps to the interpreter of `dir` when that
/// reads another size (checked before training, not after).
pub(super) fn check_heatmaps(json: &ModelJson, dir: &Path, [w, h]: [usize; 2]) -> Result<()> {
    if [json.heatmap.width, json.heatmap.height] != [w, h] {
        return Err(ModelError::InvalidConfig(format!(
            "the interpreter in {} reads {}x{} heatmaps, the keypoint estimator writes {w}x{h}",
            dir.display(),
            json.heatmap.width,
            json.heatmap.height
        )));
    }
    Ok(())
}

/// A trained keypoint estimator for [`write_joined_model`].
pub(super) struct JoinedEstimator {
    pub onnx: Vec<u8>,
    /// Network input (width, height).
    pub input_size: [usize; 2],
    /// model.json's `input.normalization` for it.
    pub normalization: &'static str,
    /// Its `training.keypoints`.
    pub record: serde_json::Value,
}

/// Writes the model directory `out`: the interpreter graphs of `interpreter_dir` (described by
/// `json`), the estimator as `keypoints.onnx` (float16 weights when the interpreter's are, so
/// model.json's `weights` holds for every graph), and model.json with the estimator's input and
/// its training record beside the interpreter's.
pub(super) fn write_joined_model(
    mut json: ModelJson,
    skeleton: &Skeleton,
    interpreter_dir: &Path,
    out: &Path,
    estimator: JoinedEstimator,
) -> Result<ModelJson> {
    copy_interpreters(&json, interpreter_dir, out)?;
    let mut onnx = estimator.onnx;
    if json.weights == "float16" {
        onnx = crate::export::fp16::weights_to_fp16(&onnx)?.0;
    }
    let path = out.join(KEYPOINTS_FILE);
    std::fs::write(&path, onnx).map_err(io_error(&path))?;
    json.graphs.keypoints = Some(keypoints_graph_io());
    // An interpreter exported before model.json named keypoints for COCO files gains the names.
    json.keypoint_naming.get_or_insert_with(|| KeypointNaming::for_skeleton(skeleton));
    let plane = json.plane_size();
    [json.input.width, json.input.height] = estimator.input_size;
    json.input.normalization = estimator.normalization.into();
    json.crop.plane_size = Some(plane);
    let interpreter_training = match json.training.get("interpreter") {
        Some(t) => t.clone(),
        None => json.training.clone(),
    };
    json.training = serde_json::json!({ "interpreter": interpreter_training, "keypoints": estimator.record });
    json.write(&out.join(MODEL_JSON))?;
    Ok(json)
}

/// Copies the interpreter graphs of the model directory `from` (described by `json`: the
/// interpreter, and the interpreter for labels where there is one) into `to`, which a new
/// keypoint estimator joins.
fn copy_interpreters(json: &ModelJson, from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(io_error(to))?;
    let files = std::iter::once(&json.graphs.interpreter).chain(&json.graphs.labels_interpreter);
    for graph in files {
        let (source, target) = (from.join(&graph.file), to.join(&graph.file));
        if source != target {
            std::fs::copy(&source, &target).map_err(io_error(&source))?;
        }
    }
    Ok(())
}
