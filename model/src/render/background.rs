//! Domain randomisation around the object: procedural backgrounds (colour gradients, smooth
//! noise, blurred clutter) and image degradations (defocus and motion blur, colour gain, sensor
//! noise), so the keypoint estimator sees the object, not the renderer.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::raster::Canvas;

fn random_colour(rng: &mut ChaCha8Rng) -> [f32; 3] {
    std::array::from_fn(|_| rng.random_range(0.0..1.0f32))
}

/// Fills the canvas with a smooth random colour field (bilinear over a coarse grid of random
/// colours) plus filled rectangles and discs of random colours, then blurs the clutter.
pub fn paint_background(canvas: &mut Canvas, rng: &mut ChaCha8Rng) {
    let (w, h) = (canvas.width, canvas.height);
    let (gw, gh) = (rng.random_range(2..8usize), rng.random_range(2..8usize));
    let grid: Vec<[f32; 3]> = (0..gw * gh).map(|_| random_colour(rng)).collect();
    for row in 0..h {
        let fy = row as f32 / h as f32 * (gh - 1) as f32;
        let (y0, ty) = (fy.floor() as usize, fy.fract());
        let y1 = (y0 + 1).min(gh - 1);
        for col in 0..w {
            let fx = col as f32 / w as f32 * (gw - 1) as f32;
            let (x0, tx) = (fx.floor() as usize, fx.fract());
            let x1 = (x0 + 1).min(gw - 1);
            let i = 3 * (row * w + col);
            let (a, b, c, d) = (grid[y0 * gw + x0], grid[y0 * gw + x1], grid[y1 * gw + x0], grid[y1 * gw + x1]);
            for (ch, out) in canvas.rgb[i..i + 3].iter_mut().enumerate() {
                let top = a[ch] * (1.0 - tx) + b[ch] * tx;
                let bottom = c[ch] * (1.0 - tx) + d[ch] * tx;
                *out = (255.0 * (top * (1.0 - ty) + bottom * ty)) as u8;
            }
        }
    }
    for _ in 0..rng.random_range(0..12) {
        let colour: [u8; 3] = random_colour(rng).map(|v| (255.0 * v) as u8);
        let (cx, cy) = (rng.random_range(0.0..w as f64), rng.random_range(0.0..h as f64));
        let (rx, ry) = (rng.random_range(3.0..0.4 * w as f64), rng.random_range(3.0..0.4 * h as f64));
        let disc = rng.random_bool(0.5);
        for row in (cy - ry).max(0.0) as usize..((cy + ry) as usize).min(h) {
            for col in (cx - rx).max(0.0) as usize..((cx + rx) as usize).min(w) {
                let (u, v) = ((col as f64 - cx) / rx, (row as f64 - cy) / ry);
                if !disc || u * u + v * v <= 1.0 {
                    let i = 3 * (row * w + col);
                    canvas.rgb[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    let radius = rng.random_range(0..3);
    box_blur(canvas, radius, radius);
}

/// Separable box blur with half-widths `rx`, `ry` (0 leaves that axis alone).
pub fn box_blur(canvas: &mut Canvas, rx: usize, ry: usize) {
    let (w, h) = (canvas.width, canvas.height);
    let pass = |src: &[u8], dst: &mut [u8], horizontal: bool, r: usize| {
        let (n, m) = if horizontal { (h, w) } else { (w, h) };
        for line in 0..n {
            for pos in 0..m {
                let (lo, hi) = (pos.saturating_sub(r), (pos + r).min(m - 1));
                let mut acc = [0u32; 3];
                for q in lo..=hi {
                    let i = if horizontal { line * w + q } else { q * w + line };
                    for c in 0..3 {
                        acc[c] += src[3 * i + c] as u32;
                    }
                }
                let i = if horizontal { line * w + pos } else { pos * w + line };
                for c in 0..3 {
                    dst[3 * i + c] = (acc[c] / (hi - lo + 1) as u32) as u8;
                }
            }
        }
    };
    let mut tmp = canvas.rgb.clone();
    if rx > 0 {
        pass(&canvas.rgb, &mut tmp, true, rx);
        canvas.rgb.copy_from_slice(&tmp);
    }
    if ry > 0 {
        pass(&canvas.rgb, &mut tmp, false, ry);
        canvas.rgb.copy_from_slice(&tmp);
    }
}

/// How strongly a frame is degraded after rendering.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Degradation {
    /// Probability of a defocus (square box) blur of half-width 1–2.
    pub defocus_probability: f64,
    /// Probability of a horizontal or vertical motion blur of half-width 1–3.
    pub motion_probability: f64,
    /// Largest per-channel gain deviation (colour cast and exposure), e.g. 0.25 for ×[0.75, 1.25].
    pub gain: f64,
    /// Largest standard deviation of additive Gaussian sensor noise, in 8-bit levels.
    pub noise_sigma: f64,
    /// Probability of a JPEG round trip (block and ringing artefacts of compressed cameras and
    /// bags) at a quality drawn from `jpeg_quality`. Absent in older run specs: none.
    #[serde(default)]
    pub jpeg_probability: f64,
    #[serde(default = "default_jpeg_quality")]
    pub jpeg_quality: [u8; 2],
}

fn default_jpeg_quality() -> [u8; 2] {
    [30, 90]
}

impl Default for Degradation {
    fn default() -> Self {
        Degradation {
            defocus_probability: 0.3,
            motion_probability: 0.2,
            gain: 0.25,
            noise_sigma: 8.0,
            jpeg_probability: 0.4,
            jpeg_quality: default_jpeg_quality(),
        }
    }
}

/// Blur, gain, sensor noise and JPEG compression, drawn from `rng` (in that order, so a
/// setting added last leaves the draws before it as they were).
pub fn degrade(canvas: &mut Canvas, d: &Degradation, rng: &mut ChaCha8Rng) {
    if rng.random_bool(d.defocus_probability.clamp(0.0, 1.0)) {
        let r = rng.random_range(1..=2);
        box_blur(canvas, r, r);
    }
    if rng.random_bool(d.motion_probability.clamp(0.0, 1.0)) {
        let r = rng.random_range(1..=3);
        if rng.random_bool(0.5) { box_blur(canvas, r, 0) } else { box_blur(canvas, 0, r) }
    }
    let gain: [f64; 3] = std::array::from_fn(|_| 1.0 + rng.random_range(-d.gain..=d.gain));
    let sigma = rng.random_range(0.0..=d.noise_sigma.max(0.0));
    let noise = Normal::new(0.0, sigma.max(1e-9)).expect("finite sigma");
    for (i, v) in canvas.rgb.iter_mut().enumerate() {
        let n = if sigma > 0.0 { noise.sample(rng) } else { 0.0 };
        *v = (*v as f64 * gain[i % 3] + n).round().clamp(0.0, 255.0) as u8;
    }
    if rng.random_bool(d.jpeg_probability.clamp(0.0, 1.0)) {
        let [lo, hi] = d.jpeg_quality;
        jpeg_round_trip(canvas, rng.random_range(lo.min(hi)..=hi.max(lo)).clamp(1, 100));
    }
}

/// Encodes the canvas as JPEG at `quality` and decodes it back (the `image` crate's codecs).
fn jpeg_round_trip(canvas: &mut Canvas, quality: u8) {
    let mut bytes = Vec::new();
    let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    let (w, h) = (canvas.width as u32, canvas.height as u32);
    let encoded = image::ImageEncoder::write_image(encoder, &canvas.rgb, w, h, image::ExtendedColorType::Rgb8);
    // An in-memory encode of a valid RGB buffer does not fail; if it did, the frame stays clean.
    if encoded.is_ok()
        && let Ok(decoded) = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
    {
        canvas.rgb = decoded.into_rgb8().into_raw();
    }
}
