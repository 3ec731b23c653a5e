//! Real photographs behind the rendered object (issue 18: renders closer to photos): a folder
//! of PNG/JPEG photos (e.g. `scripts/fetch-backgrounds`: Debian's wallpaper packages,
//! scikit-image's CC0 samples, room photos fetched by package name), of which a random window
//! at a random scale is resampled into the canvas instead of the procedural background. The
//! labels are untouched: they are still the projected 3D keypoints.

use std::path::{Path, PathBuf};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::raster::Canvas;
use crate::error::{ModelError, Result};

/// Photos are shrunk on load so that their longer side is at most this (memory, and the input
/// plane is 320 pixels high).
const MAX_SIDE: u32 = 640;

/// Where the photos come from and how often a render uses one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhotoSource {
    pub dir: PathBuf,
    /// Probability that a render's background is a photo (else procedural).
    pub probability: f64,
}

/// The loaded photos (RGB, row-major).
#[derive(Debug, Default)]
pub struct PhotoBackgrounds {
    photos: Vec<image::RgbImage>,
}

impl PhotoBackgrounds {
    /// Every PNG/JPEG directly in `dir` (name order). A missing folder, or one with no photo
    /// that decodes, is an error that says how to get photos; a photo that does not decode is
    /// skipped with a warning.
    pub fn load(dir: &Path) -> Result<PhotoBackgrounds> {
        let missing = |why: &str| {
            ModelError::InvalidConfig(format!(
                "background photos {}: {why} (scripts/fetch-backgrounds fetches some; leave --background-photos out for procedural backgrounds)",
                dir.display()
            ))
        };
        let entries = std::fs::read_dir(dir).map_err(|_| missing("not a readable folder"))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    let e = e.to_ascii_lowercase();
                    e == "png" || e == "jpg" || e == "jpeg"
                })
            })
            .collect();
        paths.sort();
        let mut photos = Vec::new();
        for path in &paths {
            match image::open(path) {
                Ok(img) => {
                    let img = if img.width().max(img.height()) > MAX_SIDE {
                        img.resize(MAX_SIDE, MAX_SIDE, image::imageops::FilterType::Triangle)
                    } else {
                        img
                    };
                    photos.push(img.to_rgb8());
                }
                Err(e) => tracing::warn!(path = %path.display(), error = %e, "background photo skipped"),
            }
        }
        if photos.is_empty() {
            return Err(missing("holds no PNG or JPEG photo"));
        }
        tracing::info!(dir = %dir.display(), photos = photos.len(), "background photos");
        Ok(PhotoBackgrounds { photos })
    }

    pub fn len(&self) -> usize {
        self.photos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.photos.is_empty()
    }

    /// Fills the canvas with a random window of a random photo (a quarter to all of its
    /// shorter side, the canvas's aspect, mirrored half of the time), bilinearly resampled.
    pub fn paint(&self, canvas: &mut Canvas, rng: &mut ChaCha8Rng) {
        let photo = &self.photos[rng.random_range(0..self.photos.len())];
        let (pw, ph) = (photo.width() as f64, photo.height() as f64);
        let aspect = canvas.width as f64 / canvas.height as f64;
        // The largest window of the canvas's aspect inside the photo, then a random fraction of it.
        let (full_w, full_h) = if pw / ph > aspect { (ph * aspect, ph) } else { (pw, pw / aspect) };
        let f = rng.random_range(0.25..=1.0);
        let (ww, wh) = (full_w * f, full_h * f);
        let (x0, y0) = (rng.random_range(0.0..=pw - ww), rng.random_range(0.0..=ph - wh));
        let mirror = rng.random_bool(0.5);
        let (sx, sy) = (ww / canvas.width as f64, wh / canvas.height as f64);
        for row in 0..canvas.height {
            let y = (y0 + (row as f64 + 0.5) * sy - 0.5).clamp(0.0, ph - 1.0);
            for col in 0..canvas.width {
                let c = if mirror { canvas.width - 1 - col } else { col };
                let x = (x0 + (c as f64 + 0.5) * sx - 0.5).clamp(0.0, pw - 1.0);
                let px = bilinear(photo, x, y);
                let i = 3 * (row * canvas.width + col);
                canvas.rgb[i..i + 3].copy_from_slice(&px);
            }
        }
    }
}

fn bilinear(img: &image::RgbImage, x: f64, y: f64) -> [u8; 3] {
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(img.width() - 1), (y0 + 1).min(img.height() - 1));
    let (tx, ty) = (x - x0 as f64, y - y0 as f64);
    let p = |x, y| img.get_pixel(x, y).0.map(f64::from);
    let (a, b, c, d) = (p(x0, y0), p(x1, y0), p(x0, y1), p(x1, y1));
    std::array::from_fn(|ch| {
        let top = a[ch] * (1.0 - tx) + b[ch] * tx;
        let bottom = c[ch] * (1.0 - tx) + d[ch] * tx;
        (top * (1.0 - ty) + bottom * ty).round() as u8
    })
}
