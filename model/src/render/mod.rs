//! Rendered training images for the keypoint estimator (stage 1). The paper trains it on real
//! annotated photos that cannot be downloaded here; instead each synthetic object of `synth`
//! (shape, viewpoint, 1/f and translation sampled as for the interpreter) is rendered as a solid:
//! every skeleton edge a shaded cylinder, every keypoint a sphere, z-buffered under the paper's
//! camera (Eq. 3), over a randomised background with distractors, occluders, blur and noise.
//! The keypoint labels are the projected 3D keypoints themselves (moved with the object when a
//! detector's box jitter is on), so they are exact; visibility comes from the z-buffer. Solid
//! panels between keypoints (`panels.rs`), box jitter (`box_jitter.rs`) and real furniture meshes
//! in place of the stick figure (`mesh_object.rs`, from a `meshes` library) are opt-in
//! (`changes.rs`: what a training config or the command line turns on).

pub mod background;
pub mod box_jitter;
pub mod cantilever;
pub mod changes;
pub mod materials;
pub mod mesh_object;
pub mod occluders;
pub mod panels;
pub mod photo_background;
pub mod raster;
pub mod stick_figure;
pub mod trajectory;

use std::path::PathBuf;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use background::Degradation;
pub use box_jitter::BoxJitter;
pub use changes::RenderChanges;
use materials::random_material;
use raster::{Canvas, Material, Projected};
use stick_figure::{Projection, draw_object, draw_panels, project_solid};
pub use trajectory::Trajectory;

use crate::camera;
use crate::crop::{BoxXywh, CropWindow};
use crate::error::Result;
use crate::heatmap;
use crate::meshes::{MeshLibrary, MeshSplit, library::PlacedMesh};
use crate::skeleton::{Range, Skeleton};
use crate::synth::{Generator, Sample, SynthConfig};

/// How objects and scenes are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderConfig {
    /// Cylinder radius of the edges as a fraction of the skeleton's diagonal.
    pub limb_radius: Range,
    /// Joint sphere radius relative to the limb radius.
    pub joint_scale: f64,
    /// Largest number of distractor objects (other samples, shifted) painted into the background.
    pub max_distractors: usize,
    /// Probability of an occluding bar in front of the object.
    pub occluder_probability: f64,
    /// Probability that a render has solid panels between its keypoints (`panels.rs`: seat,
    /// back, table top, mattress, car body), in a second material half of the time. 0 (the
    /// default, and what a recipe without the field meant) draws the stick figure only.
    #[serde(default)]
    pub panel_probability: f64,
    /// Probability that a four-legged chair's stick figure is drawn as a cantilever armchair
    /// instead (`cantilever.rs`: bent side frames, a thick cushion); 0 by default.
    #[serde(default)]
    pub cantilever_probability: f64,
    /// Probability of a table in front of the object (`occluders.rs`), as a room photo's
    /// chair behind its table; 0 by default.
    #[serde(default)]
    pub table_occluder_probability: f64,
    /// A detector's imprecise crop (`box_jitter.rs`); none by default.
    #[serde(default)]
    pub box_jitter: BoxJitter,
    /// Real furniture meshes in place of the stick figure; none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meshes: Option<MeshSource>,
    /// Real photographs as backgrounds (`photo_background.rs`); none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_photos: Option<photo_background::PhotoSource>,
    pub degradation: Degradation,
}

impl RenderConfig {
    /// The object alone: no distractors, occluder, blur, gain, noise or JPEG (tests, figures).
    pub fn plain() -> RenderConfig {
        RenderConfig {
            max_distractors: 0,
            occluder_probability: 0.0,
            degradation: Degradation {
                defocus_probability: 0.0,
                motion_probability: 0.0,
                gain: 0.0,
                noise_sigma: 0.0,
                jpeg_probability: 0.0,
                ..Degradation::default()
            },
            ..RenderConfig::default()
        }
    }
}

/// Which meshes of a library (`inn3d meshes import`) a render draws, and how often.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshSource {
    pub library: PathBuf,
    pub split: MeshSplit,
    /// Probability that a render is a mesh (else the stick figure).
    pub probability: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            limb_radius: [0.012, 0.03],
            joint_scale: 1.3,
            max_distractors: 2,
            occluder_probability: 0.2,
            panel_probability: 0.0,
            cantilever_probability: 0.0,
            table_occluder_probability: 0.0,
            box_jitter: BoxJitter::default(),
            meshes: None,
            background_photos: None,
            degradation: Degradation::default(),
        }
    }
}

/// One rendered object.
#[derive(Debug, Clone)]
pub struct RenderedSample {
    /// The synthetic object (parameters, 3D and 2D keypoints, target heatmaps).
    pub sample: Sample,
    pub width: usize,
    pub height: usize,
    /// Row-major RGB8.
    pub rgb: Vec<u8>,
    /// Per keypoint: not hidden behind another surface (from the z-buffer).
    pub visible: Vec<bool>,
}

impl RenderedSample {
    /// `[3, H, W]` planar floats in `[0, 1]`, the keypoint estimator's input layout.
    pub fn planar_f32(&self) -> Vec<f32> {
        planar_f32(&self.rgb, self.width, self.height)
    }

    /// The same at `1/factor` of the resolution, each output pixel the mean of a `factor × factor`
    /// block (so rendering at the input plane and shrinking is 4× supersampling at factor 2).
    pub fn planar_f32_shrunk(&self, factor: usize) -> Vec<f32> {
        shrink_planar(&self.planar_f32(), self.width, self.height, factor)
    }

    /// The keypoint estimator's input `input_width` pixels wide (the render's aspect): the
    /// render shrunk by block means when its width is an integer multiple of that, otherwise
    /// resampled by the crop sampler the node uses on camera images (a crop-size study's
    /// 96x128 or 144x192 from the 240x320 plane).
    pub fn network_input(&self, input_width: usize) -> Vec<f32> {
        let input_width = input_width.max(1);
        if self.width.is_multiple_of(input_width) {
            return self.planar_f32_shrunk(self.width / input_width);
        }
        let size = [input_width, input_width * self.height / self.width];
        let (w, h) = (self.width as f64, self.height as f64);
        let whole = BoxXywh { cx: w / 2.0, cy: h / 2.0, width: w, height: h };
        let mut out = Vec::new();
        CropWindow::new(whole, 1.0, size, [self.width, self.height])
            .and_then(|window| window.sample_rgb8(&self.rgb, [self.width, self.height], size, &mut out))
            .expect("a render is a whole, packed RGB8 image");
        out
    }
}

/// Planar `[3, H, W]` → `[3, H/f, W/f]` by block means.
pub fn shrink_planar(planar: &[f32], width: usize, height: usize, factor: usize) -> Vec<f32> {
    if factor <= 1 {
        return planar.to_vec();
    }
    let (w, h) = (width / factor, height / factor);
    let norm = 1.0 / (factor * factor) as f32;
    let mut out = vec![0f32; 3 * w * h];
    for c in 0..3 {
        let src = &planar[c * width * height..(c + 1) * width * height];
        for row in 0..h {
            for col in 0..w {
                let mut acc = 0.0;
                for dy in 0..factor {
                    let line = &src[(row * factor + dy) * width + col * factor..][..factor];
                    acc += line.iter().sum::<f32>();
                }
                out[c * w * h + row * w + col] = acc * norm;
            }
        }
    }
    out
}

/// Row-major RGB8 → planar `[3, H, W]` floats in `[0, 1]`.
pub fn planar_f32(rgb: &[u8], width: usize, height: usize) -> Vec<f32> {
    let n = width * height;
    let mut out = vec![0f32; 3 * n];
    for (i, px) in rgb.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * n + i] = px[c] as f32 / 255.0;
        }
    }
    out
}

/// A deterministic stream of rendered objects: sample `i` is a pure function of (seed, i).
#[derive(Debug, Clone)]
pub struct Renderer {
    pub generator: Generator,
    pub config: RenderConfig,
    seed: u64,
    panels: Vec<[usize; 4]>,
    meshes: Arc<Vec<PlacedMesh>>,
    photos: Arc<photo_background::PhotoBackgrounds>,
}

/// Depth margin (camera units) below which a surface in front of a keypoint does not hide it.
const VISIBILITY_EPSILON: f64 = 1e-3;
/// The same for a mesh keypoint, which lies on the surface, as a fraction of the object's diagonal.
const MESH_VISIBILITY_MARGIN: f64 = 0.02;

impl Renderer {
    pub fn new(skeleton: Skeleton, synth: SynthConfig, config: RenderConfig, seed: u64) -> Result<Renderer> {
        let panels = panels::panels(&skeleton);
        let meshes = match &config.meshes {
            Some(source) => MeshLibrary::load(&source.library, &skeleton, source.split)?,
            None => Vec::new(),
        };
        let photos = match &config.background_photos {
            Some(source) => photo_background::PhotoBackgrounds::load(&source.dir).unwrap_or_else(|e| {
                tracing::warn!(error = %e, "no background photos: rendering procedural backgrounds");
                Default::default()
            }),
            None => Default::default(),
        };
        let generator = Generator::new(skeleton, SynthConfig { salt_pepper: 0.0, ..synth }, seed)?;
        Ok(Renderer { generator, config, seed, panels, meshes: Arc::new(meshes), photos: Arc::new(photos) })
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.generator.skeleton
    }

    /// Background photos loaded (0 without `background_photos`, or when its folder had none).
    pub fn background_photos(&self) -> usize {
        self.photos.len()
    }

    /// Whether this render's background is a photo (draws from the stream only when photos are on).
    fn photo_background(&self, rng: &mut ChaCha8Rng) -> bool {
        match &self.config.background_photos {
            Some(source) if !self.photos.is_empty() && source.probability > 0.0 => {
                rng.random_bool(source.probability.min(1.0))
            }
            _ => false,
        }
    }

    fn rng(&self, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x0BAD_CAFE_F00D);
        rng.set_stream(index);
        rng
    }

    /// Renders sample `index` at the skeleton's input size.
    pub fn render(&self, index: u64) -> Result<RenderedSample> {
        Ok(self.render_with_depth(index)?.0)
    }

    /// [`Renderer::render`] and its depth buffer: per pixel (row-major) the camera-aligned `z`
    /// (the interpreter's units, Eq. 3) of the nearest surface drawn with depth (the object, an
    /// occluder), infinite where only background and distractors are.
    pub fn render_with_depth(&self, index: u64) -> Result<(RenderedSample, Vec<f32>)> {
        self.render_sample(index, self.generator.sample(index)?)
    }

    /// Renders sample `index` seen `time` seconds along `trajectory`: the same object, background
    /// and material in every frame of the path, the viewpoint moving smoothly.
    pub fn render_trajectory(&self, index: u64, trajectory: Trajectory, time: f64) -> Result<RenderedSample> {
        Ok(self.render_trajectory_with_depth(index, trajectory, time)?.0)
    }

    /// [`Renderer::render_trajectory`] and its depth buffer (as [`Renderer::render_with_depth`]).
    pub fn render_trajectory_with_depth(
        &self,
        index: u64,
        trajectory: Trajectory,
        time: f64,
    ) -> Result<(RenderedSample, Vec<f32>)> {
        let mut sample = trajectory.at(&self.generator.sample(index)?, self.skeleton().image_size, time)?;
        sample.heatmaps =
            heatmap::render(&sample.keypoints_2d, &self.generator.geometry(), self.generator.config.heatmap_sigma);
        self.render_sample(index, sample)
    }

    /// Renders `sample` with the draws (background, material, distractors) of render `index`,
    /// and its depth buffer.
    fn render_sample(&self, index: u64, mut sample: Sample) -> Result<(RenderedSample, Vec<f32>)> {
        let [w, h] = self.skeleton().image_size;
        let (w, h) = (w as usize, h as usize);
        let plane = [w as f64, h as f64];
        let mut rng = self.rng(index);
        // Each opt-in draws from the stream only when on, so renders without it keep their stream.
        let centre = [plane[0] / 2.0, plane[1] / 2.0];
        let mut mesh =
            self.choose_mesh(&mut rng).and_then(|m| mesh_object::substitute(&mut sample, m, self.skeleton(), centre));
        let mut jitter = None;
        if !self.config.box_jitter.is_none() {
            let (s, d) = self.config.box_jitter.draw(&sample.keypoints_2d, plane, &mut rng);
            sample.keypoints_2d = box_jitter::apply(&sample.keypoints_2d, plane, s, d);
            if let Some(m) = &mut mesh {
                m.projected = box_jitter::apply(&m.projected, plane, s, d);
            }
            jitter = Some((s, d));
        }
        let scale = jitter.map_or(1.0, |(s, _)| s);
        if mesh.is_some() || !self.config.box_jitter.is_none() {
            let g = self.generator.geometry();
            sample.heatmaps = heatmap::render(&sample.keypoints_2d, &g, self.generator.config.heatmap_sigma);
        }
        let mut canvas = Canvas::new(w, h);
        if self.photo_background(&mut rng) {
            self.photos.paint(&mut canvas, &mut rng);
        } else {
            background::paint_background(&mut canvas, &mut rng);
        }
        for d in 0..rng.random_range(0..=self.config.max_distractors) {
            self.paint_distractor(&mut canvas, index, d as u64, &mut rng)?;
        }
        let material = random_material(&mut rng);
        let limb = rng.random_range(self.config.limb_radius[0]..=self.config.limb_radius[1]);
        let diagonal = Skeleton::diagonal(&sample.keypoints_3d);
        let mut points = project_solid(&sample.keypoints_3d, &sample.params, &sample, limb * diagonal);
        for p in &mut points {
            p.radius *= scale;
        }
        let margin = match &mesh {
            Some(m) => {
                mesh_object::draw(&mut canvas, m, &sample.params, &material, rng.random_bool(0.5));
                MESH_VISIBILITY_MARGIN * diagonal
            }
            None => match self.maybe_cantilever(&sample, &mut rng) {
                Some(chair) => {
                    let view = Projection { plane, jitter, world_radius: limb * diagonal };
                    chair.draw(&mut canvas, &self.panels, &sample, &view, material, &mut rng)?;
                    chair.cushion_scale * limb * diagonal
                }
                None => {
                    draw_object(&mut canvas, self.skeleton(), &points, self.config.joint_scale, &material);
                    self.maybe_draw_panels(&mut canvas, &sample, &points, material, &mut rng);
                    self.config.joint_scale * limb * diagonal
                }
            },
        };
        if rng.random_bool(self.config.occluder_probability.clamp(0.0, 1.0)) {
            occluders::bar(&mut canvas, &points, &mut rng);
        }
        let p = self.config.table_occluder_probability;
        if p > 0.0 && rng.random_bool(p.min(1.0)) {
            occluders::table(&mut canvas, &points, &random_material(&mut rng), &mut rng);
        }
        let visible = points
            .iter()
            .map(|p| {
                canvas.contains(p.x, p.y) && canvas.depth_at(p.x, p.y) as f64 >= p.depth - margin - VISIBILITY_EPSILON
            })
            .collect();
        background::degrade(&mut canvas, &self.config.degradation, &mut rng);
        Ok((RenderedSample { sample, width: w, height: h, rgb: canvas.rgb, visible }, canvas.depth))
    }

    /// One of the library's meshes, with the source's probability (none without a library).
    fn choose_mesh(&self, rng: &mut ChaCha8Rng) -> Option<&PlacedMesh> {
        let source = self.config.meshes.as_ref()?;
        if self.meshes.is_empty() || !rng.random_bool(source.probability.clamp(0.0, 1.0)) {
            return None;
        }
        Some(&self.meshes[rng.random_range(0..self.meshes.len())])
    }

    /// The sample's stick figure as a cantilever chair, with the config's probability (draws
    /// from the stream only when that is on and the skeleton has the chair's legs).
    fn maybe_cantilever(&self, sample: &Sample, rng: &mut ChaCha8Rng) -> Option<cantilever::CantileverChair> {
        let p = self.config.cantilever_probability;
        if p <= 0.0 || !cantilever::applies(self.skeleton()) || !rng.random_bool(p.min(1.0)) {
            return None;
        }
        cantilever::build(self.skeleton(), &sample.keypoints_3d, rng)
    }

    fn maybe_draw_panels(
        &self,
        canvas: &mut Canvas,
        sample: &Sample,
        points: &[Projected],
        material: Material,
        rng: &mut ChaCha8Rng,
    ) {
        if self.config.panel_probability > 0.0 && rng.random_bool(self.config.panel_probability.min(1.0)) {
            let panel_material = if rng.random_bool(0.5) { random_material(rng) } else { material };
            let view = camera::transform(&sample.keypoints_3d, &sample.params);
            draw_panels(canvas, &self.panels, points, &view, &panel_material);
        }
    }

    /// Another object of the stream, shifted and shrunk, painted without depth (background).
    fn paint_distractor(&self, canvas: &mut Canvas, index: u64, d: u64, rng: &mut ChaCha8Rng) -> Result<()> {
        let other = self.generator.sample(index.wrapping_mul(31).wrapping_add(1_000_003 + d))?;
        let world = 0.02 * Skeleton::diagonal(&other.keypoints_3d);
        let mut points = project_solid(&other.keypoints_3d, &other.params, &other, world);
        // Mostly outside the frame, as a neighbour cut by a detector's crop.
        let side = |rng: &mut ChaCha8Rng| if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let (far, near) = (rng.random_range(0.5..0.8), rng.random_range(0.0..0.5));
        let (fx, fy) = if rng.random_bool(0.5) { (far, near) } else { (near, far) };
        let (sx, sy) = (side(rng) * fx * canvas.width as f64, side(rng) * fy * canvas.height as f64);
        for p in &mut points {
            p.x += sx;
            p.y += sy;
        }
        draw_object(canvas, self.skeleton(), &points, 1.3, &random_material(rng));
        canvas.depth.fill(f32::INFINITY);
        Ok(())
    }
}

/// Renders samples `indices` in parallel.
pub fn render_batch(renderer: &Renderer, indices: &[u64]) -> Result<Vec<RenderedSample>> {
    use rayon::prelude::*;
    indices.par_iter().map(|&i| renderer.render(i)).collect()
}
