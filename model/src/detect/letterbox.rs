//! The frame scaled to fit the detector's input, at its top-left, zero pixels around: the
//! scale is the only thing to undo on the boxes.

use crate::crop::{BoxXywh, CropWindow, Interleaved8};
use crate::error::Result;

use super::spec::InputSpec;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    window: CropWindow,
    input_size: [usize; 2],
}

impl Letterbox {
    /// For an `image` (width, height) into an `input_size` (width, height) input.
    pub fn new(input_size: [usize; 2], image: [usize; 2]) -> Result<Letterbox> {
        let scale = (image[0] as f64 / input_size[0] as f64).max(image[1] as f64 / input_size[1] as f64);
        let (w, h) = (input_size[0] as f64 * scale, input_size[1] as f64 * scale);
        let square = BoxXywh { cx: w / 2.0, cy: h / 2.0, width: w, height: h };
        let window = CropWindow::new(square, 1.0, input_size, image)?;
        Ok(Letterbox { window, input_size })
    }

    /// Image pixels per input pixel.
    pub fn scale(&self) -> f64 {
        self.window.scale()
    }

    /// Appends the planar input, normalised as `input` says (channel order, mean, std on
    /// 0..255 values).
    pub fn sample(&self, image: &Interleaved8<'_>, input: &InputSpec, out: &mut Vec<f32>) -> Result<()> {
        let start = out.len();
        let [w, h] = self.input_size;
        self.window.sample(image, [w, h], out)?;
        let planes = &mut out[start..];
        let plane = w * h;
        if input.channels == "BGR" {
            let (red, rest) = planes.split_at_mut(plane);
            red.swap_with_slice(&mut rest[plane..2 * plane]);
        }
        for (c, values) in planes.chunks_mut(plane).enumerate() {
            let (mean, std) = (input.mean[c], input.std[c]);
            values.iter_mut().for_each(|v| *v = (*v * 255.0 - mean) / std);
        }
        Ok(())
    }

    /// Box corners in input pixels (x0, y0, x1, y1) → a box in image pixels.
    pub fn to_image(&self, [x0, y0, x1, y1]: [f32; 4]) -> BoxXywh {
        let s = self.scale();
        let (x0, y0, x1, y1) = (x0 as f64 * s, y0 as f64 * s, x1 as f64 * s, y1 as f64 * s);
        BoxXywh { cx: (x0 + x1) / 2.0, cy: (y0 + y1) / 2.0, width: x1 - x0, height: y1 - y0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wide_image_fills_the_width_and_boxes_scale_back() {
        let l = Letterbox::new([416, 416], [832, 416]).unwrap();
        assert!((l.scale() - 2.0).abs() < 1e-12);
        let b = l.to_image([10.0, 20.0, 110.0, 70.0]);
        assert_eq!((b.cx, b.cy, b.width, b.height), (120.0, 90.0, 200.0, 100.0));
    }

    #[test]
    fn the_image_lies_at_the_top_left_with_zero_pixels_around() {
        // An 8x4 white image into an 8x8 input (scale 1): the top half white, the rest padding.
        let rgb = [255u8; 8 * 4 * 3];
        let image = Interleaved8::packed_rgb(&rgb, 8, 4).unwrap();
        let l = Letterbox::new([8, 8], [8, 4]).unwrap();
        let spec = InputSpec {
            name: "x".into(),
            size: [8, 8],
            channels: "BGR".into(),
            mean: [10.0, 20.0, 30.0],
            std: [1.0, 2.0, 5.0],
        };
        let mut out = Vec::new();
        l.sample(&image, &spec, &mut out).unwrap();
        assert_eq!(out.len(), 3 * 64);
        for (c, plane) in out.chunks(64).enumerate() {
            let (white, padding) = ((255.0 - spec.mean[c]) / spec.std[c], -spec.mean[c] / spec.std[c]);
            assert!(plane[..32].iter().all(|&v| (v - white).abs() < 1e-3), "channel {c}: {plane:?}");
            assert!(plane[32..].iter().all(|&v| (v - padding).abs() < 1e-3), "channel {c}: {plane:?}");
        }
    }
}
