//! sensor_msgs/Image → packed RGB8, with every way a message can be malformed named.

use inn3d_model::crop::Interleaved8;
use inn3d_msgs::sensor_msgs::Image;

/// Why a frame was refused (each kind is counted in diagnostics: `reason::Reason::Image`).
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

/// The pixels of a sensor_msgs/Image in place, checked.
pub fn view(image: &Image) -> Result<Interleaved8<'_>, ImageError> {
    view_bytes(&image.data, image.width, image.height, image.step, &image.encoding)
}

/// Rows of `step` bytes in `encoding` (a message's data or a shared-memory frame), checked:
/// `data` must hold `step × height` bytes, as sensor_msgs/Image defines it.
pub fn view_bytes<'a>(
    data: &'a [u8],
    width: u32,
    height: u32,
    step: u32,
    encoding: &str,
) -> Result<Interleaved8<'a>, ImageError> {
    let (bpp, offsets) = layout(encoding).ok_or_else(|| ImageError::Encoding(encoding.to_string()))?;
    if width == 0 || height == 0 {
        return Err(ImageError::Empty { width, height });
    }
    if (step as u64) < width as u64 * bpp as u64 {
        return Err(ImageError::Step { step, width, bytes_per_pixel: bpp });
    }
    let expected = step as usize * height as usize;
    if data.len() < expected {
        return Err(ImageError::Size { got: data.len(), step, height, expected });
    }
    // Built directly: the checks above are Interleaved8::new's, each with its own error kind,
    // and stricter (all `step × height` bytes, as sensor_msgs/Image defines data).
    Ok(Interleaved8 {
        data,
        width: width as usize,
        height: height as usize,
        step: step as usize,
        bytes_per_pixel: bpp as usize,
        rgb_offsets: offsets,
    })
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
