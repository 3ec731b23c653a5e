//! One frame through the models, as the node serves it: the frame's detections become boxes,
//! each box goes to the model of its class (one model: every box), each model's [`Lifter`]
//! lifts its boxes in one batch (checks, crops, inference, image pixels, metric poses), and what
//! was refused is counted by reason. No ROS transport here (the live node, the bag evaluator and
//! the tests share it); bad detections are skipped and counted, never fatal.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use inn3d_model::crop::{BoxXywh, CropWindow, Interleaved8};
use inn3d_model::depth::{DepthFit, DepthImage, NoDepthFit};
use inn3d_model::detect::coco_classes;
use inn3d_model::infer::Threads;
use inn3d_model::lifter::{BoxInput, LiftSettings, Lifted, LiftedObject, Lifter, SkipReason};
use inn3d_model::metric_pose::{CameraPose, Intrinsics, typical_diagonal};
use inn3d_model::predict::{Inference, Prediction, Predictor};
use inn3d_model::refine::Refinement;
use inn3d_model::skeleton::Skeleton;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::vision_msgs::{Detection2D, Detection2DArray};
use nalgebra::Matrix2xX;

use crate::config::NodeConfig;
use crate::image::{ImageError, view};
use crate::stage::Stage;

/// One lifted object.
#[derive(Debug, Clone)]
pub struct ObjectResult {
    pub detection_id: String,
    /// Stable across frames while the object stays in view (`track::Tracker`); names its markers
    /// and /tf frame.
    pub track_id: u32,
    pub class_id: String,
    pub detection_score: f64,
    /// The detection box as given (image pixels).
    pub bbox: BoxXywh,
    pub window: CropWindow,
    /// Estimated keypoints and the reprojected skeleton, image pixels (2×N).
    pub keypoints_image: Matrix2xX<f64>,
    pub projected_image: Matrix2xX<f64>,
    pub prediction: Prediction,
    pub pose: CameraPose,
    /// The skeleton of the model that lifted it (its category, keypoint names and edges).
    pub skeleton: Arc<Skeleton>,
    /// That model's index among the pipeline's ([`Pipeline::categories`]).
    pub model_index: usize,
    /// Its skeleton's diagonal in metres as placed: the size prior, or what depth measured.
    pub object_size: f64,
    /// What the frame's depth said (`None`: no depth came with the frame).
    pub depth_fit: Option<Result<DepthFit, NoDepthFit>>,
}

impl ObjectResult {
    fn new(input: &BoxInput, lifted: LiftedObject, lane: &Lane, model_index: usize) -> ObjectResult {
        ObjectResult {
            detection_id: input.id.clone(),
            track_id: 0,
            class_id: input.class_id.clone(),
            detection_score: input.score,
            bbox: lifted.detection,
            window: lifted.window,
            keypoints_image: lifted.keypoints,
            projected_image: lifted.reprojected,
            prediction: lifted.prediction,
            pose: lifted.pose,
            skeleton: lane.skeleton.clone(),
            model_index,
            object_size: lifted.object_size,
            depth_fit: lifted.depth_fit,
        }
    }

    pub fn category(&self) -> &str {
        &self.skeleton.category
    }
}

/// What one frame produced.
#[derive(Debug, Default)]
pub struct FrameResult {
    pub objects: Vec<ObjectResult>,
    /// Skipped inputs by reason (diagnostics counters).
    pub skipped: BTreeMap<SkipReason, u64>,
    /// Every model's inference of the frame, summed.
    pub inference_ms: f64,
    /// Milliseconds per stage, summed over the models: crop, estimator, lift (decode,
    /// interpreter, projection), pose.
    pub stages: Vec<(Stage, f64)>,
}

/// A model failed to load.
#[derive(Debug, thiserror::Error)]
#[error("loading the model from {}", dir.display())]
pub struct ModelLoadError {
    pub dir: PathBuf,
    #[source]
    pub source: inn3d_model::ModelError,
}

/// One model's boxes of a frame: their indices among the frame's inputs, and the settings they
/// are lifted with.
struct Batch {
    lane: usize,
    indices: Vec<usize>,
    boxes: Vec<BoxInput>,
    settings: LiftSettings,
}

/// One model the pipeline serves, and the detection classes routed to it.
struct Lane {
    /// The model directory it was loaded from.
    dir: PathBuf,
    lifter: Lifter,
    skeleton: Arc<Skeleton>,
    /// The detection classes it lifts: its category's COCO classes and its category's name.
    /// Empty with a single model: every class (`class_ids` still filters).
    classes: Vec<String>,
    settings: LiftSettings,
}

pub struct Pipeline {
    lanes: Vec<Lane>,
    /// The models' categories joined by commas, as every frame's output names them.
    category_list: String,
    /// Changed through [`Pipeline::set_config`] only, which applies it to the predictors and to
    /// the lifts' settings.
    config: NodeConfig,
}

/// A detection as the lifter takes it: the best hypothesis names the class.
pub fn box_input(d: &Detection2D) -> BoxInput {
    let best = d.results.iter().max_by(|a, b| a.hypothesis.score.total_cmp(&b.hypothesis.score));
    BoxInput {
        id: d.id.clone(),
        class_id: best.map(|h| h.hypothesis.class_id.clone()).unwrap_or_default(),
        score: best.map_or(1.0, |h| h.hypothesis.score),
        bbox: BoxXywh {
            cx: d.bbox.center.position.x,
            cy: d.bbox.center.position.y,
            width: d.bbox.size_x,
            height: d.bbox.size_y,
        },
    }
}

impl Pipeline {
    /// The models the configuration names (`models`, else `model_dir`, else the bundled chair);
    /// a missing or broken model directory is an error here, at start-up.
    pub fn from_config(config: NodeConfig) -> Result<Pipeline, ModelLoadError> {
        let dirs = crate::resolve_model_dirs(&config);
        Pipeline::with_models(&dirs, config)
    }

    /// One model, whatever `models` says.
    pub fn new(model_dir: &Path, config: NodeConfig) -> Result<Pipeline, ModelLoadError> {
        Pipeline::with_models(&[model_dir.to_path_buf()], config)
    }

    /// These models, each lifting its category's classes (one model: every class).
    pub fn with_models(dirs: &[PathBuf], config: NodeConfig) -> Result<Pipeline, ModelLoadError> {
        let inference = Inference {
            backend: config.backend,
            int8_estimator: config.int8_estimator,
            mirror_averaging: config.mirror_averaging,
            refinement: config.refine.then(Refinement::default),
            view_hypotheses: None,
        };
        let threads = Threads { intra_op: config.inference_threads, spinning: config.inference_spinning };
        let mut lanes = Vec::with_capacity(dirs.len());
        for dir in dirs {
            let predictor = Predictor::open(dir, inference, threads)
                .map_err(|source| ModelLoadError { dir: dir.clone(), source })?;
            let skeleton = Arc::new(predictor.skeleton().clone());
            let classes = match dirs.len() {
                1 => Vec::new(),
                _ => lane_classes(&skeleton.category),
            };
            lanes.push(Lane {
                dir: dir.clone(),
                lifter: Lifter::new(predictor),
                skeleton,
                classes,
                settings: LiftSettings::every_box(1.0),
            });
        }
        let category_list = lanes.iter().map(|lane| lane.skeleton.category.as_str()).collect::<Vec<_>>().join(",");
        let mut pipeline = Pipeline { lanes, category_list, config };
        pipeline.apply_settings();
        Ok(pipeline)
    }

    /// A new configuration (`ros2 param set`): the runtime parameters the predictors hold
    /// (mirror averaging, the refinement) are applied to them here, once.
    pub fn set_config(&mut self, config: NodeConfig) {
        for lane in &mut self.lanes {
            let predictor = lane.lifter.predictor_mut();
            if predictor.mirror_averaging() != config.mirror_averaging {
                predictor.set_mirror_averaging(config.mirror_averaging);
            }
            if predictor.refinement() != config.refine {
                predictor.set_refinement(config.refine.then(Refinement::default));
            }
        }
        self.config = config;
        self.apply_settings();
    }

    /// Each model's lift settings from the configuration: its size prior is `object_sizes[i]`
    /// (with several models; else its category's typical size) or `object_size` (one model).
    fn apply_settings(&mut self) {
        let several = self.lanes.len() > 1;
        let c = &self.config;
        for (i, lane) in self.lanes.iter_mut().enumerate() {
            let object_size = match several {
                false => c.object_size,
                true => c
                    .object_sizes
                    .get(i)
                    .copied()
                    .or(typical_diagonal(&lane.skeleton.category))
                    .unwrap_or(c.object_size),
            };
            lane.settings = LiftSettings {
                class_ids: c.class_ids.clone(),
                min_score: c.min_detection_score,
                max_objects: c.max_objects,
                crop_margin: c.crop_margin,
                object_size,
                object_size_rel_std: c.object_size_rel_std,
                depth_min_score: c.keypoint_score_threshold as f32,
            };
        }
    }

    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// The first model's predictor (the only one, unless `models` names several).
    pub fn predictor(&self) -> &Predictor {
        self.lanes[0].lifter.predictor()
    }

    /// Every model: its directory and its predictor, in the order of `models`.
    pub fn models(&self) -> impl Iterator<Item = (&Path, &Predictor)> {
        self.lanes.iter().map(|lane| (lane.dir.as_path(), lane.lifter.predictor()))
    }

    /// The first model's category (the only one, unless `models` names several).
    pub fn category(&self) -> &str {
        &self.lanes[0].skeleton.category
    }

    /// Every model's category, in the order of `models`.
    pub fn categories(&self) -> Vec<&str> {
        self.lanes.iter().map(|lane| lane.skeleton.category.as_str()).collect()
    }

    /// [`Pipeline::categories`] joined by commas (one model: its category).
    pub fn category_list(&self) -> &str {
        &self.category_list
    }

    /// A received image (with its detections; none: the whole image is the object) through the
    /// pipeline, as the live node and bag evaluation both run it.
    pub fn process_message(
        &mut self,
        image: &Image,
        detections: Option<&Detection2DArray>,
        intrinsics: Option<Intrinsics>,
    ) -> Result<FrameResult, ImageError> {
        Ok(self.process_frame(&view(image)?, detections, intrinsics, None))
    }

    /// A frame read in place (a message's data or a shared-memory sample) with its detections
    /// and, where there is one, its aligned depth image; without detections, the whole image is
    /// one object of every model.
    pub fn process_frame(
        &mut self,
        frame: &Interleaved8<'_>,
        detections: Option<&Detection2DArray>,
        intrinsics: Option<Intrinsics>,
        depth: Option<&DepthImage<'_>>,
    ) -> FrameResult {
        let inputs: Vec<BoxInput> = match detections {
            Some(d) => d.detections.iter().map(box_input).collect(),
            None => self
                .lanes
                .iter()
                .map(|lane| BoxInput::whole_image([frame.width, frame.height], &lane.skeleton.category))
                .collect(),
        };
        self.process(frame, &inputs, intrinsics, depth)
    }

    /// Lifts every acceptable detection of `frame`, one batch per model; the refused ones are
    /// counted. The objects keep the order of `inputs`; the `max_objects` budget is spent in
    /// the order of the models. With boxes for several models, each model's batch runs on a
    /// thread of its own beside the others (`benches/categories.rs`: one after another, a
    /// four-category frame took 30 ms at p50 where the slowest of four single-category nodes
    /// took 21 ms; the graphs of one object use less than two cores).
    pub fn process(
        &mut self,
        frame: &Interleaved8<'_>,
        inputs: &[BoxInput],
        intrinsics: Option<Intrinsics>,
        depth: Option<&DepthImage<'_>>,
    ) -> FrameResult {
        let mut result = FrameResult::default();
        let routes: Vec<Option<usize>> = inputs.iter().map(|b| self.route(&b.class_id)).collect();
        let unrouted = routes.iter().filter(|r| r.is_none()).count() as u64;
        if unrouted > 0 {
            result.skipped.insert(SkipReason::UnknownClass, unrouted);
        }
        let batches = self.batches(frame, inputs, &routes);
        let lifted = self.lift_batches(frame, &batches, intrinsics, depth);
        let mut objects: Vec<(usize, ObjectResult)> = Vec::with_capacity(inputs.len());
        let mut stage_ms = [None; LIFT_STAGES.len()];
        for (batch, out) in batches.iter().zip(lifted) {
            let t = out.times;
            result.inference_ms += t.inference_ms.unwrap_or(0.0);
            for (sum, ms) in stage_ms.iter_mut().zip([t.crop_ms, t.estimator_ms, t.lift_ms, t.pose_ms]) {
                if let Some(ms) = ms {
                    *sum = Some(sum.unwrap_or(0.0) + ms);
                }
            }
            let lane = &self.lanes[batch.lane];
            for ((&i, input), object) in batch.indices.iter().zip(&batch.boxes).zip(out.objects) {
                match object {
                    Ok(o) => objects.push((i, ObjectResult::new(input, o, lane, batch.lane))),
                    Err(skipped) => *result.skipped.entry(skipped.reason).or_default() += 1,
                }
            }
        }
        objects.sort_by_key(|(i, _)| *i);
        result.objects = objects.into_iter().map(|(_, o)| o).collect();
        result.stages = LIFT_STAGES.into_iter().zip(stage_ms).filter_map(|(stage, ms)| Some((stage, ms?))).collect();
        result
    }

    /// Each model's boxes, with its share of the `max_objects` budget: what the models before it
    /// accept is spent first (the last batch, often the only one, needs no count).
    fn batches(&self, frame: &Interleaved8<'_>, inputs: &[BoxInput], routes: &[Option<usize>]) -> Vec<Batch> {
        let mut batches: Vec<Batch> = self
            .lanes
            .iter()
            .enumerate()
            .filter_map(|(lane_index, lane)| {
                let indices: Vec<usize> = (0..inputs.len()).filter(|&i| routes[i] == Some(lane_index)).collect();
                let boxes: Vec<BoxInput> = indices.iter().map(|&i| inputs[i].clone()).collect();
                let settings = lane.settings.clone();
                (!indices.is_empty()).then_some(Batch { lane: lane_index, indices, boxes, settings })
            })
            .collect();
        let mut budget = self.config.max_objects;
        let last = batches.len().saturating_sub(1);
        for (k, batch) in batches.iter_mut().enumerate() {
            batch.settings.max_objects = budget;
            if k < last {
                budget -=
                    self.lanes[batch.lane].lifter.accepted(&batch.boxes, &batch.settings, [frame.width, frame.height]);
            }
        }
        batches
    }

    /// Every batch through its model: one here, several on scoped threads (one each; if a
    /// thread cannot be had, here).
    fn lift_batches(
        &mut self,
        frame: &Interleaved8<'_>,
        batches: &[Batch],
        intrinsics: Option<Intrinsics>,
        depth: Option<&DepthImage<'_>>,
    ) -> Vec<Lifted> {
        let mut lanes: Vec<Option<&mut Lane>> = self.lanes.iter_mut().map(Some).collect();
        let mut work: Vec<(&mut Lane, &Batch)> =
            batches.iter().map(|b| (lanes[b.lane].take().expect("one batch per model"), b)).collect();
        let lift =
            |lane: &mut Lane, batch: &Batch| lane.lifter.lift(frame, &batch.boxes, &batch.settings, intrinsics, depth);
        if work.len() < 2 {
            return work.into_iter().map(|(lane, batch)| lift(lane, batch)).collect();
        }
        let lifted: Vec<Option<Lifted>> = std::thread::scope(|scope| {
            let (here, beside) = work.split_first_mut().expect("two or more");
            let spawned: Vec<_> = beside
                .iter_mut()
                .map(|(lane, batch)| {
                    let (lane, batch): (&mut Lane, &Batch) = (lane, batch);
                    let builder = std::thread::Builder::new().name("inn3d-model".into());
                    builder.spawn_scoped(scope, move || lift(lane, batch)).ok()
                })
                .collect();
            let first = lift(here.0, here.1);
            let joined = spawned.into_iter().map(|h| h.map(|h| h.join().expect("a lift does not panic")));
            std::iter::once(Some(first)).chain(joined).collect()
        });
        lifted.into_iter().zip(work).map(|(out, (lane, batch))| out.unwrap_or_else(|| lift(lane, batch))).collect()
    }

    /// The model a detection of `class_id` goes to: the only one, or the first whose classes
    /// hold it.
    fn route(&self, class_id: &str) -> Option<usize> {
        match self.lanes.len() {
            1 => Some(0),
            _ => self.lanes.iter().position(|lane| lane.classes.iter().any(|c| c == class_id)),
        }
    }
}

/// The stages a lift times, in the order [`LiftTimes`](inn3d_model::lifter::LiftTimes) holds
/// them.
const LIFT_STAGES: [Stage; 4] = [Stage::Crop, Stage::Estimator, Stage::Lift, Stage::Pose];

/// The detection classes a model of `category` lifts beside others: its name and its COCO
/// classes (a sofa: `sofa`, `couch`).
fn lane_classes(category: &str) -> Vec<String> {
    std::iter::once(category).chain(coco_classes(category).iter().copied()).map(String::from).collect()
}
