//! Running an exported model directory (the DESIGN.md contract) on image crops: keypoint
//! estimator → heatmaps → 2D keypoints and the 3D interpreter → parameters → the 3D skeleton
//! `Y = Σ alpha_k B_k` (Eq. 1), its camera-frame points `R·Y + T` and projection (Eq. 2, 3).
//! What the node, `inn3d predict` and the bag evaluator share.

use std::path::Path;

use nalgebra::{Matrix2xX, Matrix3xX};

use crate::camera::{self, SkeletonParams};
use crate::camera::{about_centre, project_shape};
use crate::contract::{MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result};
use crate::heatmap::{self, HeatmapGeometry};
use crate::hypotheses::{HeatmapEvidence, Hypotheses};
use crate::infer::{self, Backend, Graph, Threads};
use crate::refine::Refinement;
use crate::skeleton::{ParamRanges, Skeleton};

mod predictor;

pub use predictor::{EstimatorMaps, Inference, Predictor, StageTimes};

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
    /// With view hypotheses on ([`crate::hypotheses`]): the kept view's heatmap support minus the
    /// runner-up's, the view's confidence.
    pub view_margin: Option<f64>,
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
    /// The refinement after the network ([`Refinement`]; off unless set).
    refinement: Option<Refinement>,
    /// View hypotheses after the refinement ([`Hypotheses`]; off unless set).
    hypotheses: Option<Hypotheses>,
}

impl Interpreter {
    /// Loads `dir/model.json` and its interpreter graph (the one for the estimator's heatmaps).
    pub fn load(dir: &Path, backend: Backend, threads: impl Into<Threads>) -> Result<Interpreter> {
        Interpreter::load_graph(dir, backend, threads.into(), |m| &m.graphs.interpreter)
    }

    /// Loads the interpreter for heatmaps drawn from labelled points: `graphs.labels_interpreter`
    /// (a fine-tuned model's stage-2 interpreter) when there is one, else `graphs.interpreter`.
    pub fn load_for_labels(dir: &Path, backend: Backend, threads: impl Into<Threads>) -> Result<Interpreter> {
        Interpreter::load_graph(dir, backend, threads.into(), |m| {
            m.graphs.labels_interpreter.as_ref().unwrap_or(&m.graphs.interpreter)
        })
    }

    fn load_graph(
        dir: &Path,
        backend: Backend,
        threads: Threads,
        which: impl Fn(&ModelJson) -> &crate::contract::model_json::GraphIo,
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
        Ok(Interpreter { model, skeleton, graph, geometry, outputs: Vec::new(), refinement: None, hypotheses: None })
    }

    /// Which inference backend runs the graph (`ort` or `tract`).
    pub fn backend(&self) -> &'static str {
        self.graph.backend()
    }

    /// The heatmap cells over the input plane.
    pub fn geometry(&self) -> HeatmapGeometry {
        self.geometry
    }

    /// Turns the refinement after the network on (with these settings) or off: each lifted
    /// object's parameters are then fitted to its decoded keypoints, weighted by their scores.
    pub fn set_refinement(&mut self, refinement: Option<Refinement>) {
        self.refinement = refinement;
    }

    /// Turns the view hypotheses on (with these settings) or off ([`crate::hypotheses`]).
    pub fn set_hypotheses(&mut self, hypotheses: Option<Hypotheses>) {
        self.hypotheses = hypotheses;
    }

    /// `prediction` turned to the best-supported of its view hypotheses on `keypoint_heatmaps`
    /// (`[K, h, w]`), with the view's margin.
    pub fn with_view_hypotheses(
        &self,
        prediction: &Prediction,
        hypotheses: &Hypotheses,
        keypoint_heatmaps: &[f32],
    ) -> Result<Prediction> {
        let evidence = HeatmapEvidence {
            heatmaps: keypoint_heatmaps,
            geometry: &self.geometry,
            principal_point: self.model.crop.principal_point,
        };
        let choice = hypotheses.choose(&self.skeleton, self.refinement_ranges(), &prediction.params, &evidence);
        let mut chosen = self.with_params(choice.params, prediction.keypoints_2d.clone(), prediction.scores.clone())?;
        chosen.view_margin = Some(choice.margin);
        Ok(chosen)
    }

    /// The refinement after the network, when it is on.
    pub fn refinement(&self) -> Option<&Refinement> {
        self.refinement.as_ref()
    }

    /// `prediction` with its parameters refined by `refinement` against `points` (2×N, plane
    /// pixels), keypoint `i` weighted by `weights[i]`, and the skeleton, camera points and
    /// reprojection recomputed; its 2D keypoints and scores are kept.
    pub fn refined(
        &self,
        prediction: &Prediction,
        refinement: &Refinement,
        points: &Matrix2xX<f64>,
        weights: &[f32],
    ) -> Result<Prediction> {
        let about_centre = self.about_principal_point(points);
        let params = refinement.refine_within(
            &self.skeleton,
            self.refinement_ranges(),
            &prediction.params,
            &about_centre,
            weights,
        );
        self.with_params(params, prediction.keypoints_2d.clone(), prediction.scores.clone())
    }

    /// The heatmaps the interpreter was trained on for keypoints at input-plane positions
    /// `points` (2×N): a Gaussian of the model's sigma per keypoint, peak 1; an all-zero map where
    /// `present` is false (what an estimator shows for a keypoint it cannot see).
    pub fn heatmaps_for(&self, points: &Matrix2xX<f64>, present: &[bool]) -> Vec<f32> {
        heatmap::render_present(points, present, &self.geometry, self.model.heatmap.sigma)
    }

    /// `points` (2×N, plane pixels) about the principal point, as the projection gives them.
    pub fn about_principal_point(&self, points: &Matrix2xX<f64>) -> Matrix2xX<f64> {
        about_centre(points, self.model.crop.principal_point)
    }

    /// The ranges the refinement and the view hypotheses keep the parameters in: model.json's
    /// `parameters.refinement_ranges` where it has them, else the skeleton's.
    fn refinement_ranges(&self) -> &ParamRanges {
        self.model.parameters.refinement_ranges.as_ref().unwrap_or(&self.skeleton.ranges)
    }

    /// Lifts `batch` stacks of heatmaps (`[batch, K, h, w]`) to predictions. Per object, an error
    /// when the network's output is not finite or puts the skeleton behind the camera.
    pub fn lift(&mut self, heatmaps: &[f32], batch: usize) -> Result<Vec<Result<Prediction>>> {
        self.lift_decoding(heatmaps, heatmaps, batch)
    }

    /// [`Interpreter::lift`] of `heatmaps`, with the 2D keypoints decoded from `keypoint_heatmaps`
    /// (same layout; the mirror-averaged ones, see [`EstimatorMaps`]).
    pub fn lift_decoding(
        &mut self,
        heatmaps: &[f32],
        keypoint_heatmaps: &[f32],
        batch: usize,
    ) -> Result<Vec<Result<Prediction>>> {
        self.outputs.resize(self.graph.output_names().len(), Vec::new());
        self.graph.run(heatmaps, batch, &mut self.outputs)?;
        let per_heatmaps = heatmaps.len() / batch.max(1);
        let params = &self.outputs[0];
        let per_params = params.len() / batch.max(1);
        Ok((0..batch)
            .map(|b| {
                let maps = &keypoint_heatmaps[b * per_heatmaps..][..per_heatmaps];
                self.object(maps, &params[b * per_params..][..per_params])
            })
            .collect())
    }

    /// One object's prediction from its parameter vector, its 2D keypoints decoded from
    /// `keypoint_heatmaps` (`[K, h, w]`), refined against them when the refinement is on.
    fn object(&self, keypoint_heatmaps: &[f32], params: &[f32]) -> Result<Prediction> {
        let k = self.skeleton.num_keypoints();
        let (keypoints_2d, scores) = heatmap::decode(keypoint_heatmaps, k, &self.geometry, self.model.heatmap.sigma);
        let values: Vec<f64> = params.iter().map(|&v| v as f64).collect();
        let params = SkeletonParams::from_vector(self.skeleton.num_bases(), &values)?;
        if let Some(i) = (0..k).find(|&i| !keypoints_2d[(0, i)].is_finite()) {
            return Err(ModelError::NonFinite {
                name: format!("heatmap of {}", self.skeleton.keypoint_names[i]),
                value: f64::NAN,
            });
        }
        let mut prediction = self.with_params(params, keypoints_2d, scores)?;
        if let Some(r) = &self.refinement {
            prediction = self.refined(&prediction, r, &prediction.keypoints_2d, &prediction.scores)?;
        }
        match &self.hypotheses {
            Some(h) => self.with_view_hypotheses(&prediction, h, keypoint_heatmaps),
            None => Ok(prediction),
        }
    }

    /// The prediction of `params`: skeleton (Eq. 1), camera points and projection (Eq. 2, 3).
    fn with_params(
        &self,
        params: SkeletonParams,
        keypoints_2d: Matrix2xX<f64>,
        scores: Vec<f32>,
    ) -> Result<Prediction> {
        let k = self.skeleton.num_keypoints();
        let shape = self.skeleton.shape(params.alpha.as_slice())?;
        let camera_points = camera::transform(&shape, &params);
        let centre = self.model.crop.principal_point;
        let projected = project_shape(&shape, &params, centre)?;
        let confidence = scores.iter().map(|s| s.clamp(0.0, 1.0)).sum::<f32>() / k.max(1) as f32;
        Ok(Prediction { keypoints_2d, scores, params, shape, camera_points, projected, confidence, view_margin: None })
    }
}
