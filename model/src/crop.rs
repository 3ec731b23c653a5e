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

    /// Samples the window from a packed row-major RGB8 image (see [`CropWindow::sample`]).
    pub fn sample_rgb8(&self, rgb: &[u8], image: [usize; 2], out_size: [usize; 2], out: &mut Vec<f32>) -> Result<()> {
        self.sample(&Interleaved8::packed_rgb(rgb, image[0], image[1])?, out_size, out)
    }

    /// Samples the window from an 8-bit image as it lies in memory (rows of `step` bytes, any
    /// channel order: a received message or a shared-memory frame, read in place) into planar
    /// `[3, out_h, out_w]` floats in [0, 1] (appended to `out`): bilinear, averaging `n × n`
    /// samples per output pixel when shrinking by `n` or more, zeros outside the image.
    pub fn sample(&self, image: &Interleaved8<'_>, out_size: [usize; 2], out: &mut Vec<f32>) -> Result<()> {
        let (iw, ih) = (image.width, image.height);
        let [ow, oh] = out_size;
        let step = self.region.width / ow as f64;
        let n = step.floor().clamp(1.0, 4.0) as usize;
        let (x0, y0) = self.origin();
        let start = out.len();
        out.resize(start + 3 * ow * oh, 0.0);
        let planes = &mut out[start..];
        let (data, row_step, bpp, rgb) = (image.data, image.step, image.bytes_per_pixel, image.rgb_offsets);
        // A pixel's three channels; zeros outside the image.
        let texel = |x: i64, y: i64| -> [f32; 3] {
            if x < 0 || y < 0 || x >= iw as i64 || y >= ih as i64 {
                [0.0; 3]
            } else {
                let at = y as usize * row_step + x as usize * bpp;
                rgb.map(|c| data[at + c] as f32)
            }
        };
        // The sub-samples' image positions in pixel-centre coordinates, per output column and
        // row: the integer pixel left of (above) each and the fraction past it. Computed once
        // per crop instead of once per pixel; the arithmetic is unchanged, so are the values.
        let subsample = |origin: f64, i: usize, s: usize| -> (i64, f32) {
            let v = origin + (i as f64 + (s as f64 + 0.5) / n as f64) * step - 0.5;
            let f = v.floor();
            (f as i64, (v - f) as f32)
        };
        let columns: Vec<(i64, f32)> =
            (0..ow).flat_map(|col| (0..n).map(move |sx| (col, sx))).map(|(col, sx)| subsample(x0, col, sx)).collect();
        let rows: Vec<(i64, f32)> =
            (0..oh).flat_map(|row| (0..n).map(move |sy| (row, sy))).map(|(row, sy)| subsample(y0, row, sy)).collect();
        let norm = 1.0 / (255.0 * (n * n) as f32);
        for row in 0..oh {
            for col in 0..ow {
                let mut acc = [0f32; 3];
                for &(yi, ty) in &rows[row * n..(row + 1) * n] {
                    for &(xi, tx) in &columns[col * n..(col + 1) * n] {
                        let (t00, t10) = (texel(xi, yi), texel(xi + 1, yi));
                        let (t01, t11) = (texel(xi, yi + 1), texel(xi + 1, yi + 1));
                        for (c, a) in acc.iter_mut().enumerate() {
                            let top = t00[c] * (1.0 - tx) + t10[c] * tx;
                            let bottom = t01[c] * (1.0 - tx) + t11[c] * tx;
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

/// An 8-bit interleaved image where it lies in memory: `height` rows of `step` bytes, each
/// pixel `bytes_per_pixel` bytes with red, green and blue at `rgb_offsets` (all three equal for
/// grey). Borrowed, so a crop reads a frame without copying it first.
#[derive(Debug, Clone, Copy)]
pub struct Interleaved8<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub step: usize,
    pub bytes_per_pixel: usize,
    pub rgb_offsets: [usize; 3],
}

impl<'a> Interleaved8<'a> {
    /// Checks that `data` holds the rows the geometry says (the last row may end after its
    /// pixels, without the padding).
    pub fn new(
        data: &'a [u8],
        [width, height]: [usize; 2],
        step: usize,
        bytes_per_pixel: usize,
        rgb_offsets: [usize; 3],
    ) -> Result<Interleaved8<'a>> {
        let bad = |m: String| Err(ModelError::InvalidInput(m));
        if width == 0 || height == 0 {
            return bad(format!("empty {width}x{height} image"));
        }
        if bytes_per_pixel == 0 || rgb_offsets.iter().any(|&o| o >= bytes_per_pixel) {
            return bad(format!("channel offsets {rgb_offsets:?} outside a {bytes_per_pixel}-byte pixel"));
        }
        if step < width * bytes_per_pixel {
            return bad(format!("step {step} is less than width {width} x {bytes_per_pixel} bytes"));
        }
        let needed = step * (height - 1) + width * bytes_per_pixel;
        if data.len() < needed {
            return bad(format!("{} bytes for a {width}x{height} image with step {step}", data.len()));
        }
        Ok(Interleaved8 { data, width, height, step, bytes_per_pixel, rgb_offsets })
    }

    /// Packed RGB8 without row padding.
    pub fn packed_rgb(rgb: &'a [u8], width: usize, height: usize) -> Result<Interleaved8<'a>> {
        Interleaved8::new(rgb, [width, height], 3 * width, 3, [0, 1, 2])
    }

    /// The pixels as packed RGB8 (a copy: for drawing overlays and saving).
    pub fn to_packed_rgb(&self) -> Vec<u8> {
        let mut rgb = Vec::with_capacity(self.width * self.height * 3);
        for y in 0..self.height {
            let row = &self.data[y * self.step..y * self.step + self.width * self.bytes_per_pixel];
            for px in row.chunks_exact(self.bytes_per_pixel) {
                rgb.extend(self.rgb_offsets.iter().map(|&o| px[o]));
            }
        }
        rgb
    }
}
