//! Aligned depth against the size prior (issue 37, item 4): rendered scenes of each model's
//! category with their depth image (`inn3d_node::scene_depth`: the renderer's depth buffer,
//! every object at a true size within ±30 % of the prior, 1 % noise, 2 % gaps, a wall behind),
//! each frame lifted twice by the node's pipeline, once without the depth (the size prior
//! places the pose) and once with it; the translation error of the skeleton's centroid
//! against the metric truth. No DDS: the depth's pairing by stamp is the node's
//! (`node/tests/node_core.rs`), not measured here.
//!
//! `cargo bench --workspace --bench depth -- [--frames 100] [--models chair_photo,sofa,table,bed]
//! [--encoding 16UC1|32FC1] [--json FILE]`; the table is `inn3d_model::eval::depth_placement`'s,
//! and `docs/results/depth.md` holds it.

use std::path::{Path, PathBuf};

use inn3d_launch::ParamValue;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::depth::DepthEncoding;
use inn3d_model::eval::depth_placement::{DepthPlacement, PlacementRow};
use inn3d_model::metric_pose::{Intrinsics, typical_diagonal};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::config::NodeConfig;
use inn3d_node::depth_queue::depth_view;
use inn3d_node::image::view;
use inn3d_node::pipeline::{FrameResult, Pipeline};
use inn3d_node::scene::{SceneMaker, camera_info};
use inn3d_node::scene_depth::{MetricTruth, SceneDepth};
use inn3d_node::stage::Stage;

const FOCAL: f64 = 525.0;
const SIZE: [usize; 2] = [640, 480];

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted.get(((sorted.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN)
}

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models").join(name)
}

/// What one way of placing gave on every object.
#[derive(Default)]
struct Errors {
    translation: Vec<f64>,
    depth: Vec<f64>,
    size: Vec<f64>,
    fitted: usize,
    pose_ms: Vec<f64>,
}

impl Errors {
    fn add(&mut self, result: &FrameResult, truths: &[MetricTruth]) {
        for (object, truth) in result.objects.iter().zip(truths) {
            self.translation.push((object.pose.position - truth.position).norm());
            self.depth.push((object.pose.position.z - truth.position.z).abs());
            self.size.push((object.object_size / truth.object_size - 1.0).abs());
            self.fitted += usize::from(matches!(object.depth_fit, Some(Ok(_))));
        }
        let pose = result.stages.iter().find(|(s, _)| *s == Stage::Pose).map(|(_, ms)| *ms);
        self.pose_ms.extend(pose);
    }

    fn row(mut self, model: &str, method: &str) -> PlacementRow {
        for v in [&mut self.translation, &mut self.depth, &mut self.size] {
            v.sort_by(f64::total_cmp);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        PlacementRow {
            model: model.into(),
            method: method.into(),
            objects: self.translation.len(),
            depth_fitted: self.fitted,
            translation_median_m: quantile(&self.translation, 0.5),
            translation_mean_m: mean(&self.translation),
            translation_p90_m: quantile(&self.translation, 0.9),
            depth_median_m: quantile(&self.depth, 0.5),
            size_error_median: quantile(&self.size, 0.5),
            pose_ms_mean: mean(&self.pose_ms),
        }
    }
}

fn main() {
    let frames: usize = arg("--frames").map_or(100, |v| v.parse().expect("--frames N"));
    let models = arg("--models").unwrap_or_else(|| "chair_photo,sofa,table,bed".into());
    let encoding = arg("--encoding").unwrap_or_else(|| "16UC1".into());
    let encoding = DepthEncoding::from_ros(&encoding).expect("--encoding 16UC1 or 32FC1");
    let mut rows = Vec::new();
    let mut scene_depth = None;
    for model in models.split(',') {
        let dir = bundled(model);
        let json = ModelJson::read(&dir.join(MODEL_JSON)).expect("a bundled model");
        let prior = typical_diagonal(&json.category).unwrap_or(1.0);
        let depth = SceneDepth::new(FOCAL, prior, encoding);
        scene_depth = Some(depth);
        let mut params = NodeConfig::defaults();
        params.insert("object_size".into(), ParamValue::Double(prior));
        let config = NodeConfig::from_params(&params).expect("the default parameters");
        let mut pipeline = Pipeline::new(&dir, config).expect("the bundled model loads");
        let mut scenes = SceneMaker::new(json, SIZE[0], SIZE[1], 1, 4242).expect("a 640x480 scene").with_depth(depth);
        let (mut prior_errors, mut depth_errors) = (Errors::default(), Errors::default());
        for k in 0..frames {
            let header = Header { stamp: Time { sec: k as i32, nanosec: 0 }, frame_id: "camera".into() };
            let scene = scenes.next(&header).expect("a scene");
            let k_matrix = camera_info(header, SIZE[0], SIZE[1], FOCAL).k;
            let intrinsics = Intrinsics::from_k(&k_matrix);
            let frame = view(&scene.image).expect("an rgb8 frame");
            let depth_message = scene.depth.as_ref().expect("scenes with depth");
            let depth_image = depth_view(depth_message).expect("a depth image");
            let without = pipeline.process_frame(&frame, Some(&scene.detections), intrinsics, None);
            let with = pipeline.process_frame(&frame, Some(&scene.detections), intrinsics, Some(&depth_image));
            prior_errors.add(&without, &scene.metric_truth);
            depth_errors.add(&with, &scene.metric_truth);
        }
        rows.push(prior_errors.row(model, "size prior"));
        rows.push(depth_errors.row(model, &format!("depth {}", encoding.as_ros())));
    }
    let depth = scene_depth.expect("at least one model");
    let cpu = inn3d_model::infer::cpu::CpuInt8::detect().model_name;
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let run = DepthPlacement {
        cpu: format!("{cpu}, {cpus} CPUs; 640×480 frames of one object, f = {FOCAL} px"),
        frames,
        size_spread: depth.size_spread,
        depth_noise: depth.noise,
        depth_dropout: depth.dropout,
        rows,
    };
    println!("{}", run.format_table());
    if let Some(path) = arg("--json") {
        std::fs::write(&path, serde_json::to_string_pretty(&run).expect("JSON") + "\n").expect("writing --json");
        println!("wrote {path}");
    }
}
