//! Mock scenes of known objects: rendered objects (`inn3d_model::render`) pasted side by side on
//! a random background, with the detections a perfect detector would give and the ground truth.
//! Used by `mock_camera` and by the tests that publish frames through another DDS stack.

use inn3d_model::contract::ModelJson;
use inn3d_model::render::background::paint_background;
use inn3d_model::render::raster::Canvas;
use inn3d_model::render::{RenderConfig, RenderedSample, Renderer, Trajectory};
use inn3d_model::synth::SynthConfig;
use inn3d_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion};
use inn3d_msgs::inn3d_msgs::{ObjectKeypoints, ObjectKeypointsArray, Skeleton3D, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::{CameraInfo, Image};
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::{
    BoundingBox2D, Detection2D, Detection2DArray, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::image::encode_rgb8;
use crate::scene_depth::{MetricTruth, PastedDepth, SceneDepth};
use inn3d_model::metric_pose::quaternion_xyzw;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{objects} object(s) of {pw}x{ph} pixels do not fit side by side in {width}x{height} (1..=4 objects)")]
    DoesNotFit { objects: usize, pw: usize, ph: usize, width: usize, height: usize },
    #[error(transparent)]
    Model(#[from] inn3d_model::ModelError),
}

/// One frame: the image, its detections, and the ground truth (2D in image pixels; 3D in the
/// object frame with rotation, translation and 1/f as the renderer drew it), all with `header`.
pub struct Scene {
    pub image: Image,
    pub detections: Detection2DArray,
    pub keypoints: ObjectKeypointsArray,
    pub skeletons: Skeleton3DArray,
    /// With [`SceneMaker::with_depth`]: the aligned depth image, and where each object truly is.
    pub depth: Option<Image>,
    pub metric_truth: Vec<MetricTruth>,
}

/// Draws scenes of a model's category: object `k` of the stream is render index `k` of a
/// renderer seeded with `seed`, so a seed gives the same frames everywhere.
pub struct SceneMaker {
    model: ModelJson,
    renderer: Renderer,
    rng: ChaCha8Rng,
    next_index: u64,
    frames: u64,
    width: usize,
    height: usize,
    objects: usize,
    /// When set, object `k` is render `k` seen along the path, frame `n` at `n / rate` seconds,
    /// each in the middle of its slot; otherwise every frame draws new objects at random places.
    trajectory: Option<(Trajectory, f64)>,
    /// How depth images are made, and the draws of their noise.
    depth: Option<(SceneDepth, ChaCha8Rng)>,
    seed: u64,
}

impl SceneMaker {
    pub fn new(model: ModelJson, width: usize, height: usize, objects: usize, seed: u64) -> Result<Self, SceneError> {
        Self::with_render(model, width, height, objects, seed, RenderConfig::default())
    }

    /// Scenes drawn with `render` (e.g. real furniture meshes from a library in place of the
    /// stick figures: `RenderConfig::meshes`).
    pub fn with_render(
        model: ModelJson,
        width: usize,
        height: usize,
        objects: usize,
        seed: u64,
        render: RenderConfig,
    ) -> Result<Self, SceneError> {
        let [pw, ph] = model.plane_size();
        if !(1..=4).contains(&objects) || width < pw * objects || height < ph {
            return Err(SceneError::DoesNotFit { objects, pw, ph, width, height });
        }
        let renderer = Renderer::new(model.skeleton(), SynthConfig::default(), render, seed)?;
        let rng = ChaCha8Rng::seed_from_u64(seed ^ 0xCA3E);
        Ok(Self {
            model,
            renderer,
            rng,
            next_index: 0,
            frames: 0,
            width,
            height,
            objects,
            trajectory: None,
            depth: None,
            seed,
        })
    }

    /// Frames along `trajectory` at `rate` frames a second (the stamps' rate) instead of new
    /// objects every frame.
    pub fn with_trajectory(mut self, trajectory: Trajectory, rate: f64) -> Self {
        self.trajectory = Some((trajectory, rate));
        self
    }

    /// Every frame also gets an aligned depth image and the objects' metric truth
    /// (`scene_depth`); the colour frames stay as they were.
    pub fn with_depth(mut self, depth: SceneDepth) -> Self {
        self.depth = Some((depth, ChaCha8Rng::seed_from_u64(self.seed ^ 0xDE97)));
        self
    }

    pub fn model(&self) -> &ModelJson {
        &self.model
    }

    /// The next frame, stamped with `header`; detection ids are `<frame>-<object>`.
    pub fn next(&mut self, header: &Header) -> Result<Scene, SceneError> {
        let (width, height) = (self.width, self.height);
        let [pw, ph] = self.model.plane_size();
        let mut canvas = Canvas::new(width, height);
        paint_background(&mut canvas, &mut self.rng);
        let (mut detections, mut keypoints, mut skeletons) = (Vec::new(), Vec::new(), Vec::new());
        let slot = width / self.objects;
        let mut pasted = Vec::new();
        for o in 0..self.objects {
            let (index, (r, depth), ox, oy) = match self.trajectory {
                Some((path, rate)) => {
                    let r = self.renderer.render_trajectory_with_depth(o as u64, path, self.frames as f64 / rate)?;
                    (o as u64, r, o * slot + (slot - pw) / 2, (height - ph) / 2)
                }
                None => {
                    let index = self.next_index;
                    let r = self.renderer.render_with_depth(index)?;
                    self.next_index += 1;
                    (index, r, o * slot + self.rng.random_range(0..=slot - pw), self.rng.random_range(0..=height - ph))
                }
            };
            for row in 0..ph {
                let dst = 3 * ((oy + row) * width + ox);
                canvas.rgb[dst..dst + pw * 3].copy_from_slice(&r.rgb[row * pw * 3..(row + 1) * pw * 3]);
            }
            let id = format!("{}-{o}", self.frames);
            let placed = Placed { header, id: &id, origin: [ox, oy] };
            detections.push(placed.detection(&self.model.category, [pw, ph]));
            keypoints.push(placed.keypoints(&self.model, &r));
            skeletons.push(placed.skeleton(&self.model, &r));
            if self.depth.is_some() {
                pasted.push((r, depth, [ox, oy], index));
            }
        }
        self.frames += 1;
        let (depth, metric_truth) = match &mut self.depth {
            Some((config, noise)) => {
                let pasted: Vec<PastedDepth<'_>> = pasted
                    .iter()
                    .map(|(render, depth, origin, index)| PastedDepth { render, depth, origin: *origin, index: *index })
                    .collect();
                let (frame, truth) = config.frame([width, height], &pasted, self.seed);
                (Some(frame.to_image(header.clone(), config, noise)), truth)
            }
            None => (None, Vec::new()),
        };
        Ok(Scene {
            depth,
            metric_truth,
            image: encode_rgb8(header.clone(), width, height, canvas.rgb),
            detections: Detection2DArray { header: header.clone(), detections },
            keypoints: ObjectKeypointsArray { header: header.clone(), objects: keypoints },
            skeletons: Skeleton3DArray { header: header.clone(), skeletons },
        })
    }
}

/// One rendered object pasted into a frame: the frame's header, its detection id and where its
/// crop's top-left corner lies; its three truth messages.
struct Placed<'a> {
    header: &'a Header,
    id: &'a str,
    origin: [usize; 2],
}

impl Placed<'_> {
    /// The object's box: the whole pasted crop of `size` (width, height).
    fn bbox(&self, [pw, ph]: [usize; 2]) -> BoundingBox2D {
        let [ox, oy] = self.origin;
        BoundingBox2D {
            center: Pose2D { position: Point2D { x: (ox + pw / 2) as f64, y: (oy + ph / 2) as f64 }, theta: 0.0 },
            size_x: pw as f64,
            size_y: ph as f64,
        }
    }

    fn detection(&self, category: &str, size: [usize; 2]) -> Detection2D {
        Detection2D {
            header: self.header.clone(),
            results: vec![ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: category.to_string(), score: 1.0 },
                pose: PoseWithCovariance::default(),
            }],
            bbox: self.bbox(size),
            id: self.id.to_string(),
        }
    }

    /// The true keypoints, in frame pixels.
    fn keypoints(&self, model: &ModelJson, r: &RenderedSample) -> ObjectKeypoints {
        let [ox, oy] = self.origin;
        let s = &r.sample;
        ObjectKeypoints {
            header: self.header.clone(),
            detection_id: self.id.to_string(),
            category: model.category.clone(),
            names: model.keypoint_names.clone(),
            points: s
                .keypoints_2d
                .column_iter()
                .map(|c| Point2D { x: c[0] + ox as f64, y: c[1] + oy as f64 })
                .collect(),
            scores: vec![1.0; s.keypoints_2d.ncols()],
            visible: r.visible.clone(),
            bbox: self.bbox(model.plane_size()),
            confidence: 1.0,
        }
    }

    /// The true skeleton and camera pose (crop units: `metric` false).
    fn skeleton(&self, model: &ModelJson, r: &RenderedSample) -> Skeleton3D {
        let s = &r.sample;
        let [x, y, z, w] = quaternion_xyzw(&s.params.rotation());
        let t = s.params.translation;
        Skeleton3D {
            header: self.header.clone(),
            detection_id: self.id.to_string(),
            category: model.category.clone(),
            names: model.keypoint_names.clone(),
            points: s.keypoints_3d.column_iter().map(|c| Point { x: c[0], y: c[1], z: c[2] }).collect(),
            edges: model.edges.iter().flat_map(|&[a, b]| [a as u32, b as u32]).collect(),
            alpha: s.params.alpha.iter().copied().collect(),
            pose: PoseWithCovariance {
                pose: Pose { position: Point { x: t.x, y: t.y, z: t.z }, orientation: Quaternion { x, y, z, w } },
                covariance: [0.0; 36],
            },
            inv_focal: s.params.inv_focal,
            confidence: 1.0,
            metric: false,
        }
    }
}

/// A pinhole CameraInfo with focal length `f` pixels and the principal point at the centre.
pub fn camera_info(header: Header, width: usize, height: usize, f: f64) -> CameraInfo {
    let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
    CameraInfo {
        header,
        height: height as u32,
        width: width as u32,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..CameraInfo::default()
    }
}
