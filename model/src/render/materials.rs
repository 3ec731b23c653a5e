//! Surface materials of the rendered solids: random furniture-like or any-colour albedos under a
//! light from the camera's side, and bent wood for a cantilever chair's frame.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::raster::Material;

/// A random albedo (furniture-like or any colour), ambient level and light from the camera's side.
pub fn random_material(rng: &mut ChaCha8Rng) -> Material {
    let albedo = if rng.random_bool(0.5) {
        [0.55, 0.35, 0.2].map(|v: f32| (v * rng.random_range(0.5..1.6f32)).min(1.0))
    } else {
        std::array::from_fn(|_| rng.random_range(0.08..1.0f32))
    };
    let (lx, ly) = (rng.random_range(-0.8..0.8f32), rng.random_range(-0.8..0.8f32));
    let lz = -(1.0 - (lx * lx + ly * ly).min(0.95)).sqrt();
    let norm = (lx * lx + ly * ly + lz * lz).sqrt();
    let tint: [f32; 3] = std::array::from_fn(|_| rng.random_range(0.8..1.0f32));
    Material {
        albedo,
        ambient: rng.random_range(0.2..0.5),
        light: [lx / norm, ly / norm, lz / norm],
        light_colour: tint.map(|t| t * rng.random_range(0.6..1.0f32).max(0.6)),
    }
}

/// Bent birch or stained wood, lit as `lit` is.
pub fn wood_material(lit: Material, rng: &mut ChaCha8Rng) -> Material {
    let tone = rng.random_range(0.35..1.1f32);
    Material { albedo: [0.85, 0.68, 0.45].map(|v| (v * tone).min(1.0)), ..lit }
}
