//! sensor_msgs/Image → packed RGB8, with every way a message can be malformed named.

use inn3d_msgs::sensor_msgs::Image;

/// Why a frame was refused (each kind is counted in diagnostics).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    #[error("unsupported encoding {0:?} (rgb8, bgr8, mono8, rgba8, bgra8)")]
    Encoding(String),
    #[error("empty image {width}x{height}")]
    Empty { width: u32, height: u32 },
    #[error("step {step} is less than width {width} x {bytes_per_pixel} bytes")]
    Step { step: u32, width: u32, bytes_per_pixel: u32 },
    #[error("{got} data bytes, expected step {step} x height {height} = {expected}")]
    Size { got: usize, step: u32, height: u32, expected: usize },
}

impl ImageError {
    /// Short name for diagnostics counters.
    pub fn kind(&self) -> &'static str {
        match self {
            ImageError::Encoding(_) => "image_encoding",
            ImageError::Empty { .. } => "image_empty",
            ImageError::Step { .. } => "image_step",
            ImageError::Size { .. } => "image_size",
        }
    }
}

/// A decoded frame: packed RGB8, row-major, no padding.
#[derive(Debug, Clone)]
pub struct RgbFrame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// Bytes per pixel and the byte offsets of R, G, B (mono: all 0).
fn layout(encoding: &str) -> Option<(u32, [usize; 3])> {
    Some(match encoding {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" | "8UC1" => (1, [0, 0, 0]),
        _ => return None,
    })
}

/// Checks the geometry and converts to RGB8.
pub fn decode(image: &Image) -> Result<RgbFrame, ImageError> {
    let (bpp, offsets) = layout(&image.encoding).ok_or_else(|| ImageError::Encoding(image.encoding.clone()))?;
    if image.width == 0 || image.height == 0 {
        return Err(ImageError::Empty { width: image.width, height: image.height });
    }
    if (image.step as u64) < image.width as u64 * bpp as u64 {
        return Err(ImageError::Step { step: image.step, width: image.width, bytes_per_pixel: bpp });
    }
    let expected = image.step as usize * image.height as usize;
    if image.data.len() < expected {
        return Err(ImageError::Size { got: image.data.len(), step: image.step, height: image.height, expected });
    }
    let (w, h) = (image.width as usize, image.height as usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for row in image.data.chunks_exact(image.step as usize).take(h) {
        for px in row[..w * bpp as usize].chunks_exact(bpp as usize) {
            rgb.extend(offsets.iter().map(|&o| px[o]));
        }
    }
    Ok(RgbFrame { width: w, height: h, rgb })
}

/// A packed RGB8 frame as a sensor_msgs/Image (for the debug overlay and the mock camera).
pub fn encode_rgb8(header: inn3d_msgs::std_msgs::Header, width: usize, height: usize, rgb: Vec<u8>) -> Image {
    Image {
        header,
        height: height as u32,
        width: width as u32,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 3 * width as u32,
        data: rgb,
    }
}
