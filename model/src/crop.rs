//! Crops of a camera image for the keypoint estimator (DESIGN.md: crop each detection, square-pad,
//! jitter-free): the detection box grown about its centre to the input plane's aspect ratio,
//! resampled to the network input, zeros outside the image; and the map from input-plane
//! pixels back to image pixels.

use nalgebra::Matrix2xX;

use crate::error::{ModelError, Result};

/// An axis-aligned box in image pixels: centre and size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxXywh {
    pub cx: f64,
    pub cy: f64,
    pub width: f64,
    pub height: f64,
}

/// Where a crop lies in the image: the grown box, and the plane it maps to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropWindow {
    /// The region of the image the input plane covers (the box grown to the plane's aspect).
    pub region: BoxXywh,
    pub plane_size: [usize; 2],
}

impl CropWindow {
    /// Grows `detection` (scaled by `margin` ≥ 1 first) to the aspect ratio of `plane_size`.
    /// Errors on a box that is empty, not finite, or entirely outside a `width × height` image.
    pub fn new(detection: BoxXywh, margin: f64, plane_size: [usize; 2], image: [usize; 2]) -> Result<CropWindow> {
        let d = detection;
        let finite = [d.cx, d.cy, d.width, d.height, margin].iter().all(|v| v.is_finite());
        if !finite || d.width <= 0.0 || d.height <= 0.0 || margin <= 0.0 {
            return Err(ModelError::InvalidInput(format!(
                "detection box {d:?} (margin {margin}) is empty or not finite"
            )));
        }
        let (iw, ih) = (image[0] as f64, image[1] as f64);
        let (x0, y0, x1, y1) =
            (d.cx - d.width / 2.0, d.cy - d.height / 2.0, d.cx + d.width / 2.0, d.cy + d.height / 2.0);
        if x1 <= 0.0 || y1 <= 0.0 || x0 >= iw || y0 >= ih {
            return Err(ModelError::InvalidInput(format!("detection box {d:?} lies outside the {iw}x{ih} image")));
        }
        let aspect = plane_size[0] as f64 / plane_size[1] as f64;
        let (mut w, mut h) = (d.width * margin, d.height * margin);
        if w / h < aspect {
            w = h * aspect;
        } else {
            h = w / aspect;
        }
        Ok(CropWindow { region: BoxXywh { cx: d.cx, cy: d.cy, width: w, height: h }, plane_size })
    }

    /// Image pixels per input-plane pixel.
    pub fn scale(&self) -> f64 {
        self.region.width / self.plane_size[0] as f64
    }

    /// Image position of the window's top-left corner (the plane's origin).
    fn origin(&self) -> (f64, f64) {
        (self.region.cx - self.region.width / 2.0, self.region.cy - self.region.height / 2.0)
    }

    /// Input-plane points (2×N) → image pixels.
    pub fn plane_to_image(&self, points: &Matrix2xX<f64>) -> Matrix2xX<f64> {
        let s = self.scale();
        let (x0, y0) = self.origin();
        Matrix2xX::from_fn(
            points.ncols(),
            |r, c| if r == 0 { x0 + points[(0, c)] * s } else { y0 + points[(1, c)] * s },
        )
    }

    /// Image pixels (2×N) → input-plane points.
    pub fn image_to_plane(&self, points: &Matrix2xX<f64>) -> Matrix2xX<f64> {
        let s = self.scale();
        let (x0, y0) = self.origin();
        Matrix2xX::from_fn(
            points.ncols(),
            |r, c| if r == 0 { (points[(0, c)] - x0) / s } else { (points[(1, c)] - y0) / s },
        )
    }

    /// Samples the window from a row-major RGB8 image into planar `[3, out_h, out_w]` floats in
    /// [0, 1] (appended to `out`): bilinear, averaging `n × n` samples per output pixel when
    /// shrinking by `n` or more, zeros outside the image.
    pub fn sample_rgb8(&self, rgb: &[u8], image: [usize; 2], out_size: [usize; 2], out: &mut Vec<f32>) -> Result<()> {
        let [iw, ih] = image;
        if rgb.len() < iw * ih * 3 {
            return Err(ModelError::InvalidInput(format!("{} bytes for a {iw}x{ih} RGB image", rgb.len())));
        }
        let [ow, oh] = out_size;
        let step = self.region.width / ow as f64;
        let n = step.floor().clamp(1.0, 4.0) as usize;
        let (x0, y0) = self.origin();
        let start = out.len();
        out.resize(start + 3 * ow * oh, 0.0);
        let planes = &mut out[start..];
        let texel = |x: i64, y: i64, c: usize| -> f32 {
            if x < 0 || y < 0 || x >= iw as i64 || y >= ih as i64 {
                0.0
            } else {
                rgb[3 * (y as usize * iw + x as usize) + c] as f32
            }
        };
        let norm = 1.0 / (255.0 * (n * n) as f32);
        for row in 0..oh {
            for col in 0..ow {
                let mut acc = [0f32; 3];
                for sy in 0..n {
                    for sx in 0..n {
                        // Image position of the sub-sample, in pixel-centre coordinates.
                        let x = x0 + (col as f64 + (sx as f64 + 0.5) / n as f64) * step - 0.5;
                        let y = y0 + (row as f64 + (sy as f64 + 0.5) / n as f64) * step - 0.5;
                        let (fx, fy) = (x.floor(), y.floor());
                        let (tx, ty) = ((x - fx) as f32, (y - fy) as f32);
                        let (xi, yi) = (fx as i64, fy as i64);
                        for (c, a) in acc.iter_mut().enumerate() {
                            let top = texel(xi, yi, c) * (1.0 - tx) + texel(xi + 1, yi, c) * tx;
                            let bottom = texel(xi, yi + 1, c) * (1.0 - tx) + texel(xi + 1, yi + 1, c) * tx;
                            *a += top * (1.0 - ty) + bottom * ty;
                        }
                    }
                }
                for (c, a) in acc.iter().enumerate() {
                    planes[c * ow * oh + row * ow + col] = a * norm;
                }
            }
        }
        Ok(())
    }
}
