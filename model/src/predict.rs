//! Running an exported model directory (the DESIGN.md contract) on image crops: keypoint
//! estimator → heatmaps → 2D keypoints and the 3D interpreter → parameters → the 3D skeleton
//! `Y = Σ alpha_k B_k` (Eq. 1), its camera-frame points `R·Y + T` and projection (Eq. 2, 3).
//! What the node, `inn3d predict` and the bag evaluator share.

use std::path::Path;

use nalgebra::{Matrix2xX, Matrix3xX};

use crate::camera::{self, SkeletonParams};
use crate::error::{ModelError, Result};
use crate::export::{MODEL_JSON, ModelJson};
use crate::infer::{self, Backend, Graph};
use crate::skeleton::Skeleton;
use crate::synth::{HeatmapGeometry, heatmap, project_shape};

/// One object's result, in input-plane pixels (see `ModelJson::plane_size`).
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Heatmap maxima (2×N) and their values.
    pub keypoints_2d: Matrix2xX<f64>,
    pub scores: Vec<f32>,
    pub params: SkeletonParams,
    /// The 3D skeleton in the object frame (3×N).
    pub shape: Matrix3xX<f64>,
    /// `R·Y + T` (3×N), crop-camera-aligned, plane-pixel units.
    pub camera_points: Matrix3xX<f64>,
    /// The skeleton projected into the plane (2×N): the reprojected wireframe.
    pub projected: Matrix2xX<f64>,
    /// Mean heatmap peak value, a confidence in [0, 1] for a well-trained estimator.
    pub confidence: f32,
}

/// The 3D interpreter of a model directory on its own: heatmaps → parameters → skeleton. Every
/// model directory has one (also those without a keypoint estimator), so 2D keypoints from
/// anywhere can be lifted (`inn3d lift`).
pub struct Interpreter {
    pub model: ModelJson,
    pub skeleton: Skeleton,
    graph: Box<dyn Graph>,
    geometry: HeatmapGeometry,
    outputs: Vec<Vec<f32>>,
}

impl Interpreter {
    /// Loads `dir/model.json` and its interpreter graph (the one for the estimator's heatmaps).
    pub fn load(dir: &Path, backend: Backend, threads: usize) -> Result<Interpreter> {
        Interpreter::load_graph(dir, backend, threads, |m| &m.graphs.interpreter)
    }

    /// Loads the interpreter for heatmaps drawn from labelled points: `graphs.labels_interpreter`
    /// (a fine-tuned model's stage-2 interpreter) when there is one, else `graphs.interpreter`.
    pub fn load_for_labels(dir: &Path, backend: Backend, threads: usize) -> Result<Interpreter> {
        Interpreter::load_graph(dir, backend, threads, |m| {
            m.graphs.labels_interpreter.as_ref().unwrap_or(&m.graphs.interpreter)
        })
    }

    fn load_graph(
        dir: &Path,
        backend: Backend,
        threads: usize,
        which: impl Fn(&ModelJson) -> &crate::export::model_json::GraphIo,
    ) -> Result<Interpreter> {
        let model = ModelJson::read(&dir.join(MODEL_JSON))?;
        let file = which(&model).file.clone();
        let graph = infer::load(&dir.join(&file), backend, threads)?;
        let skeleton = model.skeleton();
        let [pw, ph] = model.plane_size();
        let geometry = HeatmapGeometry {
            width: model.heatmap.width,
            height: model.heatmap.height,
            input_size: [pw as u32, ph as u32],
        };
        let heatmap_values = skeleton.num_keypoints() * geometry.cells();
        if graph.input_values() != heatmap_values {
            return Err(ModelError::ShapeMismatch {
                what: format!("{file} input (heatmaps)"),
                expected: heatmap_values,
                got: graph.input_values(),
            });
        }
        Ok(Interpreter { model, skeleton, graph, geometry, outputs: Vec::new() })
    }

    /// Which inference backend runs the graph (`ort` or `tract`).
    pub fn backend(&self) -> &'static str {
        self.graph.backend()
    }

    /// The heatmap cells over the input plane.
    pub fn geometry(&self) -> HeatmapGeometry {
        self.geometry
    }

    /// The heatmaps the interpreter was trained on for keypoints at input-plane positions
    /// `points` (2×N): a Gaussian of the model's sigma per keypoint, peak 1; an all-zero map where
    /// `present` is false (what an estimator shows for a keypoint it cannot see).
    pub fn heatmaps_for(&self, points: &Matrix2xX<f64>, present: &[bool]) -> Vec<f32> {
        let mut maps = heatmap::render(points, &self.geometry, self.model.heatmap.sigma);
        let cells = self.geometry.cells();
        for (k, _) in present.iter().enumerate().filter(|(_, p)| !**p) {
            maps[k * cells..(k + 1) * cells].fill(0.0);
        }
        maps
    }

    /// Lifts `batch` stacks of heatmaps (`[batch, K, h, w]`) to predictions. Per object, an error
    /// when the network's output is not finite or puts the skeleton behind the camera.
    pub fn lift(&mut self, heatmaps: &[f32], batch: usize) -> Result<Vec<Result<Prediction>>> {
        self.outputs.resize(self.graph.output_names().len(), Vec::new());
        self.graph.run(heatmaps, batch, &mut self.outputs)?;
        let per_heatmaps = heatmaps.len() / batch.max(1);
        let params = &self.outputs[0];
        let per_params = params.len() / batch.max(1);
        Ok((0..batch)
            .map(|b| {
                self.object(&heatmaps[b * per_heatmaps..][..per_heatmaps], &params[b * per_params..][..per_params])
            })
            .collect())
    }

    /// Lifts one object's heatmaps (`[K, h, w]`) and parameter vector to a prediction.
    fn object(&self, heatmaps: &[f32], params: &[f32]) -> Result<Prediction> {
        let k = self.skeleton.num_keypoints();
        let (keypoints_2d, scores) = heatmap::decode(heatmaps, k, &self.geometry, self.model.heatmap.sigma);
        let values: Vec<f64> = params.iter().map(|&v| v as f64).collect();
        let params = SkeletonParams::from_vector(self.skeleton.num_bases(), &values)?;
        let shape = self.skeleton.shape(params.alpha.as_slice())?;
        let camera_points = camera::transform(&shape, &params);
        let centre = self.model.crop.principal_point;
        let projected = project_shape(&shape, &params, centre)?;
        if let Some(i) = (0..k).find(|&i| !keypoints_2d[(0, i)].is_finite()) {
            return Err(ModelError::NonFinite {
                name: format!("heatmap of {}", self.skeleton.keypoint_names[i]),
                value: f64::NAN,
            });
        }
        let confidence = scores.iter().map(|s| s.clamp(0.0, 1.0)).sum::<f32>() / k.max(1) as f32;
        Ok(Prediction { keypoints_2d, scores, params, shape, camera_points, projected, confidence })
    }
}

/// A loaded model directory: keypoint estimator and interpreter.
pub struct Predictor {
    pub interpreter: Interpreter,
    keypoints: Box<dyn Graph>,
    keypoint_outputs: Vec<Vec<f32>>,
}

impl Predictor {
    /// Loads `dir/model.json` and both graphs. A directory without a keypoint estimator is an
    /// error here: it can lift heatmaps ([`Interpreter`]) but not read images.
    pub fn load(dir: &Path, backend: Backend, threads: usize) -> Result<Predictor> {
        let interpreter = Interpreter::load(dir, backend, threads)?;
        let model = &interpreter.model;
        let keypoints_io = model.graphs.keypoints.as_ref().ok_or_else(|| ModelError::MalformedAsset {
            asset: dir.join(MODEL_JSON).display().to_string(),
            reason: "no keypoint estimator (graphs.keypoints): train one with `inn3d train --stage keypoints`".into(),
        })?;
        let keypoints = infer::load(&dir.join(&keypoints_io.file), backend, threads)?;
        let expected_input = 3 * model.input.width * model.input.height;
        if keypoints.input_values() != expected_input {
            return Err(ModelError::ShapeMismatch {
                what: format!("{} input", keypoints_io.file),
                expected: expected_input,
                got: keypoints.input_values(),
            });
        }
        if keypoints.output_values()[0] != interpreter.graph.input_values() {
            return Err(ModelError::ShapeMismatch {
                what: "heatmaps between the two graphs".into(),
                expected: interpreter.graph.input_values(),
                got: keypoints.output_values()[0],
            });
        }
        Ok(Predictor { interpreter, keypoints, keypoint_outputs: Vec::new() })
    }

    /// The model directory's contract.
    pub fn model(&self) -> &ModelJson {
        &self.interpreter.model
    }

    /// The skeleton this model predicts.
    pub fn skeleton(&self) -> &Skeleton {
        &self.interpreter.skeleton
    }

    /// Which inference backend runs the graphs (`ort` or `tract`).
    pub fn backend(&self) -> &'static str {
        self.keypoints.backend()
    }

    /// The image input (width, height) a crop is scaled to.
    pub fn input_size(&self) -> [usize; 2] {
        [self.model().input.width, self.model().input.height]
    }

    /// The input plane (width, height) results are expressed in.
    pub fn plane_size(&self) -> [usize; 2] {
        self.model().plane_size()
    }

    /// Values of one crop: `3 · width · height` (planar RGB in [0, 1]).
    pub fn crop_values(&self) -> usize {
        self.keypoints.input_values()
    }

    /// Runs `batch` crops (`[batch, 3, H, W]`, row-major) through both graphs. Per object, an
    /// error when the network's output is not finite or puts the skeleton behind the camera.
    pub fn predict(&mut self, crops: &[f32], batch: usize) -> Result<Vec<Result<Prediction>>> {
        self.heatmaps(crops, batch)?;
        self.interpreter.lift(&self.keypoint_outputs[0], batch)
    }

    /// The keypoint estimator alone: `[batch, K, h, w]` heatmaps of `batch` crops.
    pub fn heatmaps(&mut self, crops: &[f32], batch: usize) -> Result<&[f32]> {
        self.keypoint_outputs.resize(self.keypoints.output_names().len(), Vec::new());
        self.keypoints.run(crops, batch, &mut self.keypoint_outputs)?;
        Ok(&self.keypoint_outputs[0])
    }
}
