//! Aligned depth for mock scenes, from the renderer's depth buffer, and the metric truth it
//! implies. A mock scene pastes each render into the frame at 1:1, and the camera_info's
//! pinhole (`scene::camera_info`) then places an object of a given metric size where
//! `inn3d_model::metric_pose::metric_placement` says; each object here gets a true size (the
//! category's typical size times a random factor, as real chairs differ), so the size prior is
//! off by that factor and depth can measure it. A pixel of the object reads its centroid's
//! depth plus its surface's offset along z in metres; everything else is a wall behind the
//! objects; readings carry noise and gaps, as a depth camera's do.

use inn3d_model::camera::transform;
use inn3d_model::crop::{BoxXywh, CropWindow};
use inn3d_model::depth::DepthEncoding;
use inn3d_model::metric_pose::{Intrinsics, metric_placement};
use inn3d_model::render::RenderedSample;
use inn3d_model::skeleton::Skeleton;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a scene's depth image is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneDepth {
    /// The camera_info's focal length, pixels (principal point at the image centre).
    pub focal: f64,
    /// The category's typical skeleton diagonal, metres.
    pub object_size: f64,
    /// Each object's true size is `object_size` times a factor uniform in `[1 − s, 1 + s]`.
    pub size_spread: f64,
    pub encoding: DepthEncoding,
    /// Relative standard deviation of each reading (uniform noise).
    pub noise: f64,
    /// Fraction of pixels with no reading.
    pub dropout: f64,
}

impl SceneDepth {
    /// Sizes ±30 % about `object_size` (the node's default prior deviation is 25 %), 1 %
    /// noise and 2 % gaps, as a structured-light camera at a few metres.
    pub fn new(focal: f64, object_size: f64, encoding: DepthEncoding) -> SceneDepth {
        SceneDepth { focal, object_size, size_spread: 0.3, encoding, noise: 0.01, dropout: 0.02 }
    }
}

/// Where an object truly is: its skeleton's centroid in the camera optical frame, metres, and
/// its diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricTruth {
    pub position: Vector3<f64>,
    pub object_size: f64,
}

/// One pasted render: its depth buffer, where it lies in the frame, and its true size.
pub struct PastedDepth<'a> {
    pub render: &'a RenderedSample,
    pub depth: &'a [f32],
    /// Its top-left corner in the frame.
    pub origin: [usize; 2],
    /// Which object of the stream it is (its true size is drawn from this).
    pub index: u64,
}

/// An object's metric truth, its centroid's camera-aligned `z` in the render's units, and the
/// metres per such unit.
struct Placement {
    truth: MetricTruth,
    centroid_z: f64,
    metres_per_unit: f64,
}

/// Metres of depth along the optical axis for a frame of `width × height`, row-major.
pub struct DepthFrame {
    width: usize,
    height: usize,
    metres: Vec<f64>,
}

impl SceneDepth {
    /// The true size of object `index` of a stream seeded with `seed`: the same object always
    /// has the same size (a trajectory keeps it), whatever else is drawn.
    pub fn true_size(&self, seed: u64, index: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x512E_D397);
        rng.set_stream(index);
        self.object_size * (1.0 + self.size_spread * rng.random_range(-1.0..=1.0))
    }

    /// Where `pasted` truly lies in a `size` (width, height) frame of a stream seeded with
    /// `seed`, and how its render's depth maps to metres.
    fn placement(&self, pasted: &PastedDepth<'_>, size: [usize; 2], seed: u64) -> Placement {
        let s = &pasted.render.sample;
        let (pw, ph) = (pasted.render.width, pasted.render.height);
        let [ox, oy] = pasted.origin.map(|v| v as f64);
        let bbox = BoxXywh { cx: ox + pw as f64 / 2.0, cy: oy + ph as f64 / 2.0, width: pw as f64, height: ph as f64 };
        let window = CropWindow::new(bbox, 1.0, [pw, ph], size).expect("a pasted render lies inside its frame");
        let q = transform(&s.keypoints_3d, &s.params);
        let centroid = Vector3::new(q.row(0).mean(), q.row(1).mean(), q.row(2).mean());
        let object_size = self.true_size(seed, pasted.index);
        let (position, metres_per_unit) = metric_placement(
            &centroid,
            s.params.inv_focal,
            Skeleton::diagonal(&s.keypoints_3d),
            &window,
            self.intrinsics(size),
            object_size,
        );
        Placement { truth: MetricTruth { position, object_size }, centroid_z: centroid.z, metres_per_unit }
    }

    fn intrinsics(&self, [width, height]: [usize; 2]) -> Intrinsics {
        Intrinsics { fx: self.focal, fy: self.focal, cx: width as f64 / 2.0, cy: height as f64 / 2.0 }
    }

    /// The frame's depth: each pasted object's surface at its true metric placement, a wall
    /// 2 m behind the farthest object elsewhere.
    pub fn frame(&self, size: [usize; 2], pasted: &[PastedDepth<'_>], seed: u64) -> (DepthFrame, Vec<MetricTruth>) {
        let placements: Vec<Placement> = pasted.iter().map(|p| self.placement(p, size, seed)).collect();
        let wall = placements.iter().map(|p| p.truth.position.z).fold(0.0, f64::max) + 2.0;
        let [width, height] = size;
        let mut metres = vec![wall; width * height];
        for (p, placed) in pasted.iter().zip(&placements) {
            let Placement { truth, centroid_z, metres_per_unit } = placed;
            let [ox, oy] = p.origin;
            for row in 0..p.render.height {
                for col in 0..p.render.width {
                    let z = p.depth[row * p.render.width + col];
                    if z.is_finite() {
                        let at = (oy + row) * width + ox + col;
                        metres[at] = truth.position.z + (z as f64 - centroid_z) * metres_per_unit;
                    }
                }
            }
        }
        (DepthFrame { width, height, metres }, placements.into_iter().map(|p| p.truth).collect())
    }
}

impl DepthFrame {
    /// As a sensor_msgs/Image in `depth`'s encoding, with its noise and gaps drawn from `rng`.
    pub fn to_image(&self, header: Header, depth: &SceneDepth, rng: &mut ChaCha8Rng) -> Image {
        let half_width = depth.noise * 3f64.sqrt();
        let mut reading = |m: f64| {
            let gap = rng.random_bool(depth.dropout.clamp(0.0, 1.0));
            let noisy = m * (1.0 + half_width * rng.random_range(-1.0..=1.0));
            (!gap && noisy > 0.0).then_some(noisy)
        };
        let (data, bytes_per_pixel) = match depth.encoding {
            DepthEncoding::Millimetres16 => {
                let mm = |m: Option<f64>| m.map_or(0, |m| (m * 1e3).round().clamp(0.0, u16::MAX as f64) as u16);
                (self.metres.iter().flat_map(|&m| mm(reading(m)).to_le_bytes()).collect(), 2)
            }
            DepthEncoding::Metres32 => {
                let f = |m: Option<f64>| m.map_or(f32::NAN, |m| m as f32);
                (self.metres.iter().flat_map(|&m| f(reading(m)).to_le_bytes()).collect(), 4)
            }
        };
        Image {
            header,
            height: self.height as u32,
            width: self.width as u32,
            encoding: depth.encoding.as_ros().into(),
            is_bigendian: 0,
            step: (bytes_per_pixel * self.width) as u32,
            data,
        }
    }
}
