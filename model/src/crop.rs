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
    ///
    /// Separable: each image row a sample needs is interpolated along x once, for every column's
    /// sub-samples, and kept while the next output rows need it; then the rows are blended along
    /// y. The arithmetic per sample is the 2×2 bilinear's, in the same order, so the values are
    /// those of blending four texels per sample (`tests::separable_equals_four_texel_bilinear`),
    /// reading each pair of texels once per image row instead of once per sample. The kept rows
    /// are planar and sub-sample-major (channel, then sub-sample, then output column), so the
    /// blend runs along whole output rows, which the compiler vectorizes; each pixel still sums
    /// its sub-samples in the same order, so the floats do not change.
    pub fn sample(&self, image: &Interleaved8<'_>, out_size: [usize; 2], out: &mut Vec<f32>) -> Result<()> {
        let start = out.len();
        out.resize(start + 3 * out_size[0] * out_size[1], 0.0);
        self.sample_into(image, out_size, &mut out[start..])
    }

    /// [`CropWindow::sample`] into `planes`, which holds exactly the `[3, out_h, out_w]` values
    /// (all overwritten): one crop's slot of a batch, so crops can be sampled side by side.
    pub fn sample_into(&self, image: &Interleaved8<'_>, out_size: [usize; 2], planes: &mut [f32]) -> Result<()> {
        let [ow, oh] = out_size;
        if planes.len() != 3 * ow * oh {
            return Err(ModelError::InvalidInput(format!("{} values for a 3x{oh}x{ow} crop", planes.len())));
        }
        if ow == 0 || oh == 0 {
            return Ok(()); // nothing to sample (and `chunks_exact` below needs a width)
        }
        let (columns, rows, n) = self.subsamples(out_size);
        let norm = 1.0 / (255.0 * (n * n) as f32);
        let outside = |y: i64| y + 1 < 0 || y >= image.height as i64;
        // In the kept rows' order: sub-sample `s` of column `col` at `s * ow + col`.
        let columns = &columns;
        let taps = ColumnTaps::new((0..n).flat_map(|s| (0..ow).map(move |col| columns[col * n + s])), image.width);
        let mut cache = RowCache::default();
        let mut acc = vec![0f32; ow];
        for row in 0..oh {
            let sub_rows = &rows[row * n..(row + 1) * n];
            if sub_rows.iter().all(|&(yi, _)| outside(yi)) {
                // Every texel it reads is padding: zeros.
                (0..3).for_each(|c| planes[c * ow * oh + row * ow..][..ow].fill(0.0));
                continue;
            }
            cache.keep_from(sub_rows[0].0);
            for &(yi, _) in sub_rows {
                cache.ensure(image, &taps, yi);
                cache.ensure(image, &taps, yi + 1);
            }
            for c in 0..3 {
                acc.fill(0.0);
                for &(yi, ty) in sub_rows {
                    let above = 1.0 - ty;
                    let (top, bottom) = (cache.channel(yi, c), cache.channel(yi + 1, c));
                    for (top, bottom) in top.chunks_exact(ow).zip(bottom.chunks_exact(ow)) {
                        for ((a, &t), &b) in acc.iter_mut().zip(top).zip(bottom) {
                            *a += t * above + b * ty;
                        }
                    }
                }
                let plane = &mut planes[c * ow * oh + row * ow..][..ow];
                plane.iter_mut().zip(&acc).for_each(|(p, a)| *p = a * norm);
            }
        }
        Ok(())
    }

    /// The sub-samples' image positions in pixel-centre coordinates, per output column and row
    /// (`n` each): the integer pixel left of (above) each and the fraction past it; and `n`.
    fn subsamples(&self, [ow, oh]: [usize; 2]) -> (Vec<Subsample>, Vec<Subsample>, usize) {
        let step = self.region.width / ow as f64;
        let n = step.floor().clamp(1.0, 4.0) as usize;
        let (x0, y0) = self.origin();
        let subsample = |origin: f64, i: usize, s: usize| -> (i64, f32) {
            let v = origin + (i as f64 + (s as f64 + 0.5) / n as f64) * step - 0.5;
            let f = v.floor();
            (f as i64, (v - f) as f32)
        };
        let along = |origin: f64, count: usize| -> Vec<Subsample> {
            (0..count).flat_map(|i| (0..n).map(move |s| (i, s))).map(|(i, s)| subsample(origin, i, s)).collect()
        };
        (along(x0, ow), along(y0, oh), n)
    }
}

/// A sub-sample's position along one axis: the pixel left of (above) it and the fraction past it.
type Subsample = (i64, f32);

/// The column sub-samples of a crop, in the kept rows' order: the image columns they read
/// (`first..first + width`, clipped to the image), and per tap the indices of the pixels left and
/// right of it in that span (`width`, one past it, for a pixel outside the image, which reads
/// zero) and the weights of the two.
struct ColumnTaps {
    first: usize,
    width: usize,
    left: Vec<usize>,
    right: Vec<usize>,
    before: Vec<f32>,
    fraction: Vec<f32>,
}

impl ColumnTaps {
    fn new(taps: impl Iterator<Item = Subsample> + Clone, image_width: usize) -> ColumnTaps {
        let inside = |x: i64| (0..image_width as i64).contains(&x).then_some(x as usize);
        let used = || taps.clone().flat_map(|(xi, _)| [inside(xi), inside(xi + 1)]).flatten();
        let first = used().min().unwrap_or(0);
        let width = used().max().map_or(0, |last| last + 1 - first);
        let index = |x: i64| inside(x).map_or(width, |x| x - first);
        let (mut left, mut right, mut before, mut fraction) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (xi, f) in taps {
            left.push(index(xi));
            right.push(index(xi + 1));
            before.push(1.0 - f);
            fraction.push(f);
        }
        ColumnTaps { first, width, left, right, before, fraction }
    }

    fn len(&self) -> usize {
        self.left.len()
    }
}

/// Image rows interpolated along x at every column sub-sample, by row index, each planar (red,
/// green, blue planes of one value per tap); rows are asked for in increasing order, so those
/// above the current output row are dropped (their buffers reused).
#[derive(Default)]
struct RowCache {
    rows: Vec<(i64, Vec<f32>)>,
    spare: Vec<Vec<f32>>,
    /// Scratch: the current image row's pixels as floats (`ensure`).
    pixels: Vec<f32>,
}

impl RowCache {
    fn keep_from(&mut self, first: i64) {
        while let Some(i) = self.rows.iter().position(|(y, _)| *y < first) {
            let (_, buffer) = self.rows.swap_remove(i);
            self.spare.push(buffer);
        }
    }

    fn ensure(&mut self, image: &Interleaved8<'_>, taps: &ColumnTaps, y: i64) {
        if self.rows.iter().any(|(r, _)| *r == y) {
            return;
        }
        let mut buffer = self.spare.pop().unwrap_or_default();
        buffer.clear();
        buffer.resize(3 * taps.len(), 0.0);
        if let Some(bytes) = image.row_bytes(y) {
            // The row's pixels the taps read, as floats per channel, a zero after each channel's.
            let span = taps.width + 1;
            self.pixels.clear();
            self.pixels.resize(3 * span, 0.0);
            let pixels = bytes.chunks_exact(image.bytes_per_pixel).skip(taps.first).take(taps.width);
            for (k, pixel) in pixels.enumerate() {
                for (c, &offset) in image.rgb_offsets.iter().enumerate() {
                    self.pixels[c * span + k] = pixel[offset] as f32;
                }
            }
            for (channel, values) in buffer.chunks_exact_mut(taps.len()).zip(self.pixels.chunks_exact(span)) {
                let weights = taps.before.iter().zip(&taps.fraction);
                for (((out, &l), &r), (&before, &tx)) in
                    channel.iter_mut().zip(&taps.left).zip(&taps.right).zip(weights)
                {
                    *out = values[l] * before + values[r] * tx;
                }
            }
        }
        self.rows.push((y, buffer));
    }

    /// Channel `c` of row `y` (ensured before): one value per tap.
    fn channel(&self, y: i64, c: usize) -> &[f32] {
        let row = &self.rows.iter().find(|(r, _)| *r == y).expect("row ensured").1;
        let taps = row.len() / 3;
        &row[c * taps..(c + 1) * taps]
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

    /// A pixel's red, green and blue as 0..255 floats; zeros outside the image.
    #[cfg(test)]
    fn texel(&self, x: i64, y: i64) -> [f32; 3] {
        let x = usize::try_from(x).ok().filter(|&x| x < self.width);
        match (self.row_bytes(y), x) {
            (Some(row), Some(x)) => self.rgb_offsets.map(|c| row[x * self.bytes_per_pixel + c] as f32),
            _ => [0.0; 3],
        }
    }

    /// Row `y`'s pixels' bytes (without the row padding); `None` outside the image.
    fn row_bytes(&self, y: i64) -> Option<&'a [u8]> {
        let y = usize::try_from(y).ok().filter(|&y| y < self.height)?;
        let start = y * self.step;
        Some(&self.data[start..start + self.width * self.bytes_per_pixel])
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampler as first written: four texels blended per sub-sample.
    fn four_texel_reference(window: &CropWindow, image: &Interleaved8<'_>, [ow, oh]: [usize; 2]) -> Vec<f32> {
        let (columns, rows, n) = window.subsamples([ow, oh]);
        let norm = 1.0 / (255.0 * (n * n) as f32);
        let mut planes = vec![0.0; 3 * ow * oh];
        for row in 0..oh {
            for col in 0..ow {
                let mut acc = [0f32; 3];
                for &(yi, ty) in &rows[row * n..(row + 1) * n] {
                    for &(xi, tx) in &columns[col * n..(col + 1) * n] {
                        let (t00, t10) = (image.texel(xi, yi), image.texel(xi + 1, yi));
                        let (t01, t11) = (image.texel(xi, yi + 1), image.texel(xi + 1, yi + 1));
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
        planes
    }

    #[test]
    fn separable_equals_four_texel_bilinear() {
        // A 4-byte BGRx frame with row padding, so channel offsets and the step are exercised.
        let (w, h, step) = (97, 61, 97 * 4 + 12);
        let data: Vec<u8> = (0..step * h).map(|i| ((i * 7919 + i / 13) % 251) as u8).collect();
        let image = Interleaved8::new(&data, [w, h], step, 4, [2, 1, 0]).unwrap();
        let boxes = [
            (48.0, 30.0, 20.0, 25.0, [12, 16]),   // enlarging
            (48.0, 30.0, 40.0, 50.0, [24, 32]),   // about 2x smaller, fractions off the pixels
            (48.5, 30.5, 96.0, 60.0, [48, 48]),   // exactly 2x, the detector's case
            (10.0, 5.0, 60.0, 80.0, [12, 16]),    // 5x: n clamps at 4, and half outside the frame
            (90.0, 58.0, 30.0, 30.0, [30, 30]),   // at the corner: mostly zeros
            (48.0, 30.0, 300.0, 200.0, [40, 30]), // the whole frame inside a larger window
        ];
        for (cx, cy, width, height, size) in boxes {
            let window = CropWindow::new(BoxXywh { cx, cy, width, height }, 1.0, size, [w, h]).unwrap();
            let mut got = vec![7.0];
            window.sample(&image, size, &mut got).unwrap();
            assert_eq!(got[0], 7.0, "appends");
            let want = four_texel_reference(&window, &image, size);
            assert_eq!(got.len() - 1, want.len());
            let same = got[1..].iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "box ({cx}, {cy}, {width}, {height}) into {size:?}");
        }
    }
}
