//! A loaded model directory run on batches of crops: the keypoint estimator's graph (float or
//! int8, mirror averaging), then the [`Interpreter`] on its heatmaps, with where the time went.

use std::path::Path;

use super::{Interpreter, Prediction};
use crate::contract::{MODEL_JSON, ModelJson};
use crate::error::{ModelError, Result};
use crate::estimator_graph;
use crate::flip;
use crate::hypotheses::Hypotheses;
use crate::infer::int8::{EstimatorChoice, Int8Mode};
use crate::infer::{Backend, Graph, Threads};
use crate::refine::Refinement;
use crate::skeleton::Skeleton;

/// How a model directory's graphs are run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inference {
    pub backend: Backend,
    /// When the keypoint estimator runs its int8 graph ([`Predictor::load_with`]).
    pub int8_estimator: Int8Mode,
    /// Test-time mirror averaging of the estimator's heatmaps ([`flip`]).
    pub mirror_averaging: bool,
    /// The refinement after the interpreter ([`Refinement`]; `None`: off).
    pub refinement: Option<Refinement>,
    /// View hypotheses after it ([`Hypotheses`]; `None`: off).
    pub view_hypotheses: Option<Hypotheses>,
}

/// A loaded model directory: keypoint estimator and interpreter.
pub struct Predictor {
    pub interpreter: Interpreter,
    keypoints: Box<dyn Graph>,
    /// Whether `keypoints` is the estimator's int8 graph, and why.
    estimator_choice: EstimatorChoice,
    keypoint_outputs: Vec<Vec<f32>>,
    /// Mirror partners of the keypoints while test-time mirror averaging is on ([`flip`]).
    mirror_partners: Option<Vec<Option<usize>>>,
    /// The crops and their mirror images, one batch, while mirror averaging is on.
    mirror_batch: Vec<f32>,
    /// The last batch's mirror-averaged heatmaps (while mirror averaging is on).
    averaged: Vec<f32>,
    /// Where the last `predict` spent its time.
    last_times: StageTimes,
}

/// Where one `predict` call spent its time (milliseconds).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// The keypoint estimator's graph (both passes with mirror averaging, and the averaging).
    pub estimator_ms: f64,
    /// Decoding the heatmaps, the interpreter's graph, the projection and any refinement.
    pub lift_ms: f64,
}

/// The keypoint estimator's answer for a batch of crops.
pub struct EstimatorMaps<'a> {
    /// The heatmaps of the crops themselves, `[batch, K, h, w]`: what the interpreter lifts (stage 3
    /// fine-tuned it on these) and what the baseline fits.
    pub heatmaps: &'a [f32],
    /// What the 2D keypoints are decoded from: with mirror averaging, `heatmaps` averaged with the
    /// mirrored crops' ([`flip`]); without, `heatmaps` itself.
    pub keypoint_heatmaps: &'a [f32],
}

impl Predictor {
    /// Loads `dir/model.json` and both graphs, the estimator's int8 graph where `auto` chooses it
    /// ([`Predictor::load_with`]). A directory without a keypoint estimator is an error here: it
    /// can lift heatmaps ([`Interpreter`]) but not read images.
    pub fn load(dir: &Path, backend: Backend, threads: impl Into<Threads>) -> Result<Predictor> {
        Predictor::load_with(dir, backend, threads, Int8Mode::Auto)
    }

    /// [`Predictor::load`], with the estimator's graph chosen by `int8` ([`estimator_graph`]):
    /// the int8 graph needs a model directory that has one made from its float graph as it is now
    /// (`scripts/quantize-estimator`) and ONNX Runtime (tract plans no int8 graphs); `auto` also
    /// needs it safe, as accurate and faster on this CPU.
    pub fn load_with(dir: &Path, backend: Backend, threads: impl Into<Threads>, int8: Int8Mode) -> Result<Predictor> {
        let threads = threads.into();
        let interpreter = Interpreter::load(dir, backend, threads)?;
        let model = &interpreter.model;
        let keypoints_io = model.graphs.keypoints.as_ref().ok_or_else(|| ModelError::MalformedAsset {
            asset: dir.join(MODEL_JSON).display().to_string(),
            reason: "no keypoint estimator (graphs.keypoints): train one with `inn3d train --stage keypoints`".into(),
        })?;
        let (keypoints, estimator_choice) = estimator_graph::load(dir, keypoints_io, backend, threads, int8)?;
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
        Ok(Predictor {
            interpreter,
            keypoints,
            estimator_choice,
            keypoint_outputs: Vec::new(),
            mirror_partners: None,
            mirror_batch: Vec::new(),
            averaged: Vec::new(),
            last_times: StageTimes::default(),
        })
    }

    /// [`Predictor::load_with`] run as `inference` says.
    pub fn open(dir: &Path, inference: Inference, threads: impl Into<Threads>) -> Result<Predictor> {
        let mut predictor = Predictor::load_with(dir, inference.backend, threads, inference.int8_estimator)?;
        predictor.set_mirror_averaging(inference.mirror_averaging);
        predictor.interpreter.set_refinement(inference.refinement);
        predictor.interpreter.set_hypotheses(inference.view_hypotheses);
        Ok(predictor)
    }

    /// Turns test-time mirror averaging on or off ([`flip`]): each crop and its mirror image go
    /// through the estimator, twice its time, and the 2D keypoints are decoded from the averaged
    /// heatmaps. The interpreter still lifts the crop's own heatmaps, the ones stage 3 fitted it
    /// to (averaged ones moved the reprojected PCK@0.1 by −0.6 to +1.4 points across categories),
    /// so the 3D answer does not change.
    pub fn set_mirror_averaging(&mut self, on: bool) {
        self.mirror_partners = on.then(|| flip::mirror_partners(&self.skeleton().keypoint_names));
    }

    /// Whether the keypoint estimator runs its int8 graph.
    pub fn estimator_int8(&self) -> bool {
        self.estimator_choice.int8
    }

    /// Which keypoint-estimator graph runs and why (logged once at load).
    pub fn estimator_choice(&self) -> EstimatorChoice {
        self.estimator_choice
    }

    /// Which keypoint-estimator graph runs, as the node's `/diagnostics` and `inn3d predict`'s
    /// JSON say it: `int8` or `float`.
    pub fn estimator_graph(&self) -> &'static str {
        self.estimator_choice.graph_name()
    }

    /// Whether test-time mirror averaging is on.
    pub fn mirror_averaging(&self) -> bool {
        self.mirror_partners.is_some()
    }

    /// Turns the refinement after the interpreter on or off ([`Interpreter::set_refinement`]).
    pub fn set_refinement(&mut self, refinement: Option<Refinement>) {
        self.interpreter.set_refinement(refinement);
    }

    /// Whether the refinement after the interpreter is on.
    pub fn refinement(&self) -> bool {
        self.interpreter.refinement().is_some()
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
        let start = std::time::Instant::now();
        self.run_estimator(crops, batch)?;
        let estimated = std::time::Instant::now();
        let heatmaps = &self.keypoint_outputs[0];
        let keypoint_heatmaps = if self.mirror_partners.is_some() { &self.averaged } else { heatmaps };
        let lifted = self.interpreter.lift_decoding(heatmaps, keypoint_heatmaps, batch);
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        self.last_times = StageTimes { estimator_ms: ms(estimated - start), lift_ms: ms(estimated.elapsed()) };
        lifted
    }

    /// Where the last [`Predictor::predict`] spent its time.
    pub fn last_stage_times(&self) -> StageTimes {
        self.last_times
    }

    /// The keypoint estimator alone on `batch` crops, one pass each (whatever
    /// [`Predictor::set_mirror_averaging`] says): `[batch, K, h, w]` heatmaps.
    pub fn heatmaps(&mut self, crops: &[f32], batch: usize) -> Result<&[f32]> {
        self.keypoint_outputs.resize(self.keypoints.output_names().len(), Vec::new());
        self.keypoints.run(crops, batch, &mut self.keypoint_outputs)?;
        Ok(&self.keypoint_outputs[0])
    }

    /// The keypoint estimator on `batch` crops, mirror-averaged when that is on.
    pub fn estimate(&mut self, crops: &[f32], batch: usize) -> Result<EstimatorMaps<'_>> {
        self.run_estimator(crops, batch)?;
        let heatmaps = &self.keypoint_outputs[0];
        let keypoint_heatmaps = if self.mirror_partners.is_some() { &self.averaged } else { heatmaps };
        Ok(EstimatorMaps { heatmaps, keypoint_heatmaps })
    }

    /// Fills `keypoint_outputs` with the crops' own outputs and, with mirror averaging, `averaged`.
    fn run_estimator(&mut self, crops: &[f32], batch: usize) -> Result<()> {
        let Some(partners) = &self.mirror_partners else {
            self.heatmaps(crops, batch)?;
            return Ok(());
        };
        self.keypoint_outputs.resize(self.keypoints.output_names().len(), Vec::new());
        self.mirror_batch.clear();
        self.mirror_batch.extend_from_slice(crops);
        flip::mirror_images(crops, self.model().input.width, &mut self.mirror_batch);
        self.keypoints.run(&self.mirror_batch, 2 * batch, &mut self.keypoint_outputs)?;
        let own_values = batch * self.keypoints.output_values()[0];
        let (own, mirrored) = self.keypoint_outputs[0].split_at(own_values);
        self.averaged.clear();
        self.averaged.extend_from_slice(own);
        let size = [self.interpreter.geometry.width, self.interpreter.geometry.height];
        flip::average_mirrored(&mut self.averaged, mirrored, partners, size);
        // Every output keeps the crops' own part: all hold `batch` samples.
        for (output, values) in self.keypoint_outputs.iter_mut().zip(self.keypoints.output_values()) {
            output.truncate(batch * values);
        }
        Ok(())
    }
}
