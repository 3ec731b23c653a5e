//! `model.json`: the model contract of DESIGN.md. With it and onnxruntime a user can run an
//! exported model: what goes in, what comes out, and how to turn the output into a 3D skeleton.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::camera::{num_params, param_name};
use crate::contract::{NetworkConfig, ParamCodec};
use crate::error::{ModelError, Result, io_error};
use crate::skeleton::{ParamRanges, Skeleton};

pub const FORMAT: &str = "inn3d-model";
pub const FORMAT_VERSION: u32 = 1;
/// `input.normalization` of the paper CNN's graph, which normalises inside itself.
pub const CNN_NORMALIZATION: &str = "inside the graph: per image and channel to zero mean, unit variance";

fn float32() -> String {
    "float32".into()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelJson {
    pub format: String,
    pub format_version: u32,
    pub category: String,
    pub keypoint_names: Vec<String>,
    pub edges: Vec<[usize; 2]>,
    /// `B_k` as `[k][axis x/y/z][keypoint]`; `Y = Σ_k alpha_k B_k` in the object frame
    /// (y up, z to the object's front, x to its own left).
    pub base_shapes: Vec<[Vec<f64>; 3]>,
    pub base_names: Vec<String>,
    pub parameters: Parameters,
    pub input: Input,
    pub heatmap: Heatmap,
    pub crop: Crop,
    pub camera: Camera,
    pub graphs: Graphs,
    /// How the graphs store their weights: `float32`, or `float16` (large initializers as
    /// FLOAT16, widened by Cast nodes: the graphs still compute in float32; `export::fp16`).
    #[serde(default = "float32")]
    pub weights: String,
    /// The names 2D labels use for these keypoints (`inn3d lift` matches COCO files by them).
    /// Absent in older files: then `keypoint_names`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keypoint_naming: Option<KeypointNaming>,
    /// How the weights were made: command, seed, data, steps, wall time.
    pub training: serde_json::Value,
    /// Metrics measured on the exported model.
    pub metrics: serde_json::Value,
}

/// Which data set's names a model's keypoints go by in COCO keypoint files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointNaming {
    /// Where the names come from.
    pub source: String,
    /// Per keypoint (model order), the COCO `keypoints` name that means it.
    pub coco_names: Vec<String>,
}

impl KeypointNaming {
    /// The naming of a category's keypoints: PASCAL 3D+ names for the car (left/right from the
    /// driver's seat, as ours), Keypoint-5's names for the paper's categories. Keypoint-5 names
    /// the sides as seen from the object's front, the mirror of ours (the object's own, a
    /// chair's left on the sitter's left): of its chair labels, 1,719 of 1,736 have the seat
    /// corners front-left → front-right → back-right → back-left clockwise in the image where
    /// our chairs, seen from above, have them anticlockwise. So its `leg_front_left` is our
    /// `leg_front_right`, and so on.
    pub fn for_skeleton(skeleton: &Skeleton) -> KeypointNaming {
        if skeleton.category == "car" {
            return KeypointNaming {
                source: "PASCAL 3D+ car keypoint names (left/right from the driver's seat)".into(),
                coco_names: skeleton.keypoint_names.clone(),
            };
        }
        KeypointNaming {
            source: KEYPOINT5_NAMING.into(),
            coco_names: skeleton.keypoint_names.iter().map(|n| mirror_side(n)).collect(),
        }
    }
}

/// What model.json says of Keypoint-5 names.
pub const KEYPOINT5_NAMING: &str = "Keypoint-5 part names of the paper's data set, whose left/right are the viewer's \
     facing the object's front: its leg_front_left is our leg_front_right (our names, model/assets/keypoint_names.json, \
     take the object's own side: a chair's left is on the sitter's left)";

/// `name` with `left` and `right` exchanged.
pub fn mirror_side(name: &str) -> String {
    name.split('_')
        .map(|part| match part {
            "left" => "right",
            "right" => "left",
            other => other,
        })
        .collect::<Vec<_>>()
        .join("_")
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// Names of the `params` output entries: `[alpha | sin/cos(elevation, azimuth, roll) | T | 1/f]`.
    pub layout: Vec<String>,
    /// The sampling ranges the interpreter was trained on.
    pub ranges: ParamRanges,
    /// `params_normalized = (v - offset) / scale` (with `a_k = alpha_k / alpha_0` for k ≥ 1).
    pub normalization: ParamCodec,
    /// Where the refinement after the interpreter keeps the parameters (`inn3d_model::refine`),
    /// when real objects were measured to leave `ranges`; absent: `ranges`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refinement_ranges: Option<ParamRanges>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Input {
    pub width: usize,
    pub height: usize,
    pub channels: String,
    pub layout: String,
    pub value_range: [f32; 2],
    pub normalization: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heatmap {
    pub width: usize,
    pub height: usize,
    /// Gaussian deviation of a peak in heatmap cells (the training targets).
    pub sigma: f64,
    /// Cell `(col, row)` covers input pixels `[col·w/W, (col+1)·w/W)`; its centre is the point.
    pub cell_convention: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crop {
    pub convention: String,
    /// Principal point of the crop in input-plane pixels (its centre).
    pub principal_point: [f64; 2],
    /// The input plane (width, height) that 2D points, the principal point and T are measured
    /// in; the image input covers the whole plane at `input / plane_size` of its resolution.
    /// Absent in older files: the plane is the image input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane_size: Option<[usize; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub projection: String,
    pub rotation: String,
    pub translation_units: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Graphs {
    /// `keypoints.onnx` (image → heatmaps), when a trained keypoint estimator exists.
    pub keypoints: Option<GraphIo>,
    /// `interpreter.onnx` (heatmaps → parameters).
    pub interpreter: GraphIo,
    /// An interpreter for heatmaps drawn from labelled points (`inn3d lift`): the stage-2 one,
    /// kept when stage 3 fine-tunes `interpreter` to the estimator's heatmaps. Absent:
    /// `interpreter` serves both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels_interpreter: Option<GraphIo>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraphIo {
    pub file: String,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    /// The same graph with int8 weights and activations (`scripts/quantize-estimator`): what
    /// ONNX Runtime runs unless told otherwise; tract runs `file`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub int8: Option<QuantizedGraph>,
}

impl GraphIo {
    /// Copies the graph's file, and its int8 graph's where there is one, from the model
    /// directory `from` into `to`.
    pub fn copy(&self, from: &Path, to: &Path) -> Result<()> {
        for file in std::iter::once(&self.file).chain(self.int8.as_ref().map(|q| &q.file)) {
            let source = from.join(file);
            std::fs::copy(&source, to.join(file)).map_err(io_error(&source))?;
        }
        Ok(())
    }
}

/// An int8 graph made from a float one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantizedGraph {
    pub file: String,
    /// SHA-256 of the float graph it was made from: a float graph changed since (retrained,
    /// `inn3d fp16`) leaves it stale, and it is not used.
    pub source_sha256: String,
    /// How it was made (tool, scheme, calibration data).
    pub method: String,
    /// The weight and activation types: whether its dot products can saturate on x86 without VNNI
    /// ([`crate::infer::cpu`]). Absent in model.json: full 8-bit weights.
    #[serde(default)]
    pub scheme: QuantScheme,
    /// Float against int8, measured by `scripts/quantize-estimator` on the CPU kinds it ran on:
    /// what `int8_estimator: auto` consults ([`crate::infer::int8::refusal`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub measured: Vec<Int8Measurement>,
}

/// The quantization scheme of an int8 graph (ONNX Runtime's `quantize_static` arguments).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum QuantScheme {
    /// uint8 activations, int8 weights: saturates on x86 without VNNI.
    #[default]
    #[serde(rename = "u8s8")]
    U8S8,
    /// uint8 activations, 7-bit int8 weights (`reduce_range=True`): cannot saturate.
    #[serde(rename = "u8s8_reduce_range")]
    U8S8ReduceRange,
    /// uint8 activations and weights: ONNX Runtime's u8×u8 kernels widen to 16 bits first.
    #[serde(rename = "u8u8")]
    U8U8,
}

impl QuantScheme {
    /// Whether its dot products stay exact on x86 without VNNI.
    pub fn survives_saturation(self) -> bool {
        self != QuantScheme::U8S8
    }
}

/// One metric of the float and the int8 estimator, measured on one kind of CPU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Int8Measurement {
    /// How that CPU computes int8 dot products.
    pub dot: crate::infer::cpu::Int8Dot,
    /// `lscpu`'s model name and int8 flags of the machine it ran on.
    pub cpu: String,
    /// What was measured (e.g. `rendered PCK@0.1` on the held-out renders), as a fraction.
    pub set: String,
    pub float: f64,
    pub int8: f64,
}

impl ModelJson {
    pub fn new(skeleton: &Skeleton, network: &NetworkConfig, heatmap_sigma: f64, graphs: Graphs) -> ModelJson {
        let k = skeleton.num_bases();
        let [iw, ih] = network.keypoints.input_size;
        let [pw, ph] = skeleton.image_size.map(|v| v as usize);
        let [hw, hh] = network.keypoints.heatmap_size();
        ModelJson {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            category: skeleton.category.clone(),
            keypoint_names: skeleton.keypoint_names.clone(),
            edges: skeleton.edges.clone(),
            base_shapes: skeleton
                .base_shapes
                .iter()
                .map(|b| std::array::from_fn(|row| b.row(row).iter().copied().collect()))
                .collect(),
            base_names: skeleton.base_names.clone(),
            parameters: Parameters {
                layout: (0..num_params(k)).map(|i| param_name(k, i)).collect(),
                ranges: skeleton.ranges.clone(),
                normalization: ParamCodec::new(skeleton),
                refinement_ranges: None,
            },
            input: Input {
                width: iw,
                height: ih,
                channels: "RGB".into(),
                layout: "NCHW float32".into(),
                value_range: [0.0, 1.0],
                normalization: CNN_NORMALIZATION.into(),
            },
            heatmap: Heatmap {
                width: hw,
                height: hh,
                sigma: heatmap_sigma,
                cell_convention: "cell (col,row) centre = ((col+0.5)*plane_w/W, (row+0.5)*plane_h/H) input-plane pixels (crop.plane_size)"
                    .into(),
            },
            crop: Crop {
                convention: "the detection box grown to the input's aspect ratio about its centre (padding with \
                             zeros outside the image), scaled to input width x height; 2D points are input-plane \
                             pixels (crop.plane_size), origin top-left"
                    .into(),
                principal_point: [pw as f64 / 2.0, ph as f64 / 2.0],
                plane_size: Some([pw, ph]),
            },
            camera: Camera {
                projection: "camera at (0,0,f) looking down z: x = f*q_x/(q_z+f), y = f*q_y/(q_z+f), relative to \
                             the principal point, q = R*Y + T (paper Eq. 3); the network predicts 1/f"
                    .into(),
                rotation: "R = Rz(roll) * Rx(elevation) * Ry(azimuth), angle = atan2(sin, cos) of each pair".into(),
                translation_units: "input pixels".into(),
            },
            graphs,
            weights: float32(),
            keypoint_naming: Some(KeypointNaming::for_skeleton(skeleton)),
            training: serde_json::Value::Null,
            metrics: serde_json::Value::Null,
        }
    }

    /// The input plane (width, height) in pixels.
    pub fn plane_size(&self) -> [usize; 2] {
        self.crop.plane_size.unwrap_or([self.input.width, self.input.height])
    }

    /// Per keypoint, the name COCO files use for it.
    pub fn coco_names(&self) -> Vec<String> {
        self.keypoint_naming.as_ref().map(|n| n.coco_names.clone()).unwrap_or_else(|| self.keypoint_names.clone())
    }

    /// The skeleton this model predicts (names, edges, bases and ranges from this file).
    pub fn skeleton(&self) -> Skeleton {
        let [w, h] = self.plane_size();
        Skeleton {
            category: self.category.clone(),
            keypoint_names: self.keypoint_names.clone(),
            edges: self.edges.clone(),
            base_shapes: self
                .base_shapes
                .iter()
                .map(|b| nalgebra::Matrix3xX::from_fn(b[0].len(), |r, c| b[r][c]))
                .collect(),
            base_names: self.base_names.clone(),
            ranges: self.parameters.ranges.clone(),
            image_size: [w as u32, h as u32],
            attribution: format!("model.json of the exported {} model", self.category),
        }
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("model.json serialises");
        std::fs::write(path, text).map_err(io_error(path))
    }

    pub fn read(path: &Path) -> Result<ModelJson> {
        let text = std::fs::read_to_string(path).map_err(io_error(path))?;
        let m: ModelJson = serde_json::from_str(&text)
            .map_err(|e| ModelError::MalformedAsset { asset: path.display().to_string(), reason: e.to_string() })?;
        if m.format != FORMAT || m.format_version != FORMAT_VERSION {
            return Err(ModelError::MalformedAsset {
                asset: path.display().to_string(),
                reason: format!("format {} v{}, expected {FORMAT} v{FORMAT_VERSION}", m.format, m.format_version),
            });
        }
        m.validate()
            .map_err(|e| ModelError::MalformedAsset { asset: path.display().to_string(), reason: e.to_string() })?;
        Ok(m)
    }
}
