//! Aligned depth (an RGB-D camera's depth registered to the colour image) for the metric pose.
//!
//! One image fixes an object's shape and rotation, not its size ([`crate::metric_pose`]): every
//! skeleton scaled about the camera centre projects to the same pixels. Depth fixes that scale.
//! At each visible keypoint the depth image gives the distance `d_i` of the surface there, the
//! size-prior pose puts the keypoint at depth `z_i`, and the pose scaled by the median of
//! `d_i / z_i` agrees with the depth at most keypoints: robust to the keypoints that hit the
//! background behind a thin leg or an occluder in front (up to half of them).

use nalgebra::Matrix2xX;

use crate::metric_pose::CameraPose;
use crate::metrics::median;

/// The encodings of sensor_msgs/Image a depth camera publishes (REP-118).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthEncoding {
    /// `16UC1`: unsigned millimetres, 0 where the sensor has no reading.
    Millimetres16,
    /// `32FC1`: float metres, NaN or 0 where the sensor has no reading.
    Metres32,
}

impl DepthEncoding {
    /// From sensor_msgs/Image.encoding (`mono16` is what some drivers call `16UC1`).
    pub fn from_ros(encoding: &str) -> Option<DepthEncoding> {
        match encoding {
            "16UC1" | "mono16" => Some(DepthEncoding::Millimetres16),
            "32FC1" => Some(DepthEncoding::Metres32),
            _ => None,
        }
    }

    pub fn as_ros(self) -> &'static str {
        match self {
            DepthEncoding::Millimetres16 => "16UC1",
            DepthEncoding::Metres32 => "32FC1",
        }
    }

    fn bytes_per_pixel(self) -> usize {
        match self {
            DepthEncoding::Millimetres16 => 2,
            DepthEncoding::Metres32 => 4,
        }
    }
}

/// Why a depth image was refused (each kind is counted by the node).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DepthError {
    #[error("unsupported depth encoding {0:?} (16UC1 in millimetres, 32FC1 in metres)")]
    Encoding(String),
    #[error("empty depth image {width}x{height}")]
    Empty { width: usize, height: usize },
    #[error("depth step {step} is less than width {width} x {bytes_per_pixel} bytes")]
    Step { step: usize, width: usize, bytes_per_pixel: usize },
    #[error("{got} depth bytes, expected step {step} x height {height} = {expected}")]
    Size { got: usize, step: usize, height: usize, expected: usize },
}

impl DepthError {
    /// Short name for diagnostics counters.
    pub fn kind(&self) -> &'static str {
        match self {
            DepthError::Encoding(_) => "depth_encoding",
            DepthError::Empty { .. } => "depth_empty",
            DepthError::Step { .. } => "depth_step",
            DepthError::Size { .. } => "depth_size",
        }
    }
}

/// A depth image read in place (a message's data), checked.
#[derive(Debug, Clone, Copy)]
pub struct DepthImage<'a> {
    data: &'a [u8],
    pub width: usize,
    pub height: usize,
    step: usize,
    encoding: DepthEncoding,
    big_endian: bool,
}

impl<'a> DepthImage<'a> {
    /// Rows of `step` bytes in `encoding`, as sensor_msgs/Image holds them: `data` must hold
    /// `step × height` bytes.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        step: usize,
        encoding: &str,
        big_endian: bool,
    ) -> Result<DepthImage<'a>, DepthError> {
        let encoding = DepthEncoding::from_ros(encoding).ok_or_else(|| DepthError::Encoding(encoding.to_string()))?;
        if width == 0 || height == 0 {
            return Err(DepthError::Empty { width, height });
        }
        let bytes_per_pixel = encoding.bytes_per_pixel();
        if step < width.saturating_mul(bytes_per_pixel) {
            return Err(DepthError::Step { step, width, bytes_per_pixel });
        }
        let expected = step.saturating_mul(height);
        if data.len() < expected {
            return Err(DepthError::Size { got: data.len(), step, height, expected });
        }
        Ok(DepthImage { data, width, height, step, encoding, big_endian })
    }

    /// The depth at pixel (`col`, `row`) in metres; `None` outside the image or where the
    /// sensor has no reading (0, NaN, infinite or negative).
    pub fn metres_at(&self, col: usize, row: usize) -> Option<f64> {
        if col >= self.width || row >= self.height {
            return None;
        }
        let at = row * self.step + col * self.encoding.bytes_per_pixel();
        let metres = match self.encoding {
            DepthEncoding::Millimetres16 => {
                let b = [self.data[at], self.data[at + 1]];
                let mm = if self.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) };
                mm as f64 * 1e-3
            }
            DepthEncoding::Metres32 => {
                let b = [self.data[at], self.data[at + 1], self.data[at + 2], self.data[at + 3]];
                (if self.big_endian { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }) as f64
            }
        };
        (metres.is_finite() && metres > 0.0).then_some(metres)
    }

    /// The surface's depth near (`x`, `y`) (image pixels): the lower quartile of the readings in
    /// the (2·[`PATCH_RADIUS`] + 1)² pixels around it. A keypoint on a thin part (a leg's end, a
    /// seat's corner) has the background behind half of its patch; the lower quartile is the
    /// nearer surface, the object's.
    pub fn surface_near(&self, x: f64, y: f64) -> Option<f64> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let (col, row) = (x.floor() as i64, y.floor() as i64);
        let mut readings = Vec::with_capacity((2 * PATCH_RADIUS as usize + 1).pow(2));
        for r in row - PATCH_RADIUS..=row + PATCH_RADIUS {
            for c in col - PATCH_RADIUS..=col + PATCH_RADIUS {
                if r >= 0 && c >= 0 {
                    readings.extend(self.metres_at(c as usize, r as usize));
                }
            }
        }
        if readings.len() < MIN_PATCH_READINGS {
            return None;
        }
        readings.sort_by(f64::total_cmp);
        Some(readings[readings.len() / 4])
    }
}

/// Half the side of the patch read around a keypoint, pixels.
pub const PATCH_RADIUS: i64 = 2;
/// A patch with fewer readings than this (the sensor saw nothing there) gives no depth.
const MIN_PATCH_READINGS: usize = 5;
/// Fewer keypoints with depth than this, and the size prior stays.
pub const MIN_DEPTH_KEYPOINTS: usize = 3;
/// The relative deviation of a depth-fitted scale is at least this (a depth camera's noise at
/// a few metres is 1–2 %).
pub const MIN_DEPTH_REL_STD: f64 = 0.01;

/// What the depth said about one object's scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthFit {
    /// The factor the size-prior pose is scaled by about the camera centre.
    pub scale: f64,
    /// Keypoints whose depth entered the fit.
    pub keypoints: usize,
    /// The scale's relative deviation: the ratios' spread (1.4826 × MAD / median) over √n,
    /// at least [`MIN_DEPTH_REL_STD`].
    pub rel_std: f64,
}

/// Why an object kept its size prior although depth came with its frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NoDepthFit {
    #[error("the pose is not metric (no camera_info)")]
    NotMetric,
    #[error("fewer than {MIN_DEPTH_KEYPOINTS} visible keypoints have a depth reading")]
    TooFewReadings,
}

impl NoDepthFit {
    /// Short name for diagnostics counters.
    pub fn kind(self) -> &'static str {
        match self {
            NoDepthFit::NotMetric => "depth_not_metric",
            NoDepthFit::TooFewReadings => "depth_too_few_readings",
        }
    }
}

/// The scale that makes the metric `pose` agree with `depth` at its visible keypoints:
/// `keypoints` (image pixels, 2×N, in the pose's order) with `scores` at least `min_score`.
pub fn fit_depth_scale(
    depth: &DepthImage<'_>,
    pose: &CameraPose,
    keypoints: &Matrix2xX<f64>,
    scores: &[f32],
    min_score: f32,
) -> Result<DepthFit, NoDepthFit> {
    if !pose.metric {
        return Err(NoDepthFit::NotMetric);
    }
    let ratios: Vec<f64> = keypoints
        .column_iter()
        .zip(pose.points.column_iter())
        .zip(scores)
        .filter(|&(_, &s)| s >= min_score)
        .filter_map(|((uv, p), _)| {
            let z = p[2];
            let d = depth.surface_near(uv[0], uv[1])?;
            (z > 0.0).then_some(d / z)
        })
        .collect();
    if ratios.len() < MIN_DEPTH_KEYPOINTS {
        return Err(NoDepthFit::TooFewReadings);
    }
    let scale = median(&ratios);
    let deviations: Vec<f64> = ratios.iter().map(|r| (r - scale).abs()).collect();
    let spread = 1.4826 * median(&deviations) / scale;
    let rel_std = (spread / (ratios.len() as f64).sqrt()).max(MIN_DEPTH_REL_STD);
    Ok(DepthFit { scale, keypoints: ratios.len(), rel_std })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3xX, UnitQuaternion, Vector3};

    fn image_16(width: usize, height: usize, mm: impl Fn(usize, usize) -> u16) -> Vec<u8> {
        let mut data = Vec::with_capacity(width * height * 2);
        for row in 0..height {
            for col in 0..width {
                data.extend_from_slice(&mm(col, row).to_le_bytes());
            }
        }
        data
    }

    #[test]
    fn readings_decode_in_both_encodings_and_gaps_are_none() {
        let data = image_16(4, 2, |c, _| if c == 0 { 0 } else { 1500 });
        let depth = DepthImage::new(&data, 4, 2, 8, "16UC1", false).unwrap();
        assert_eq!(depth.metres_at(0, 0), None, "0 is no reading");
        assert_eq!(depth.metres_at(1, 1), Some(1.5));
        assert_eq!(depth.metres_at(4, 0), None);
        let floats: Vec<u8> = [f32::NAN, 2.25].iter().flat_map(|v| v.to_be_bytes()).collect();
        let depth = DepthImage::new(&floats, 2, 1, 8, "32FC1", true).unwrap();
        assert_eq!((depth.metres_at(0, 0), depth.metres_at(1, 0)), (None, Some(2.25)));
    }

    #[test]
    fn malformed_depth_images_are_refused_with_their_kind() {
        let data = vec![0u8; 16];
        let kind = |r: Result<DepthImage<'_>, DepthError>| r.map(|_| ()).map_err(|e| e.kind());
        assert_eq!(kind(DepthImage::new(&data, 4, 2, 8, "rgb8", false)), Err("depth_encoding"));
        assert_eq!(kind(DepthImage::new(&data, 0, 2, 8, "16UC1", false)), Err("depth_empty"));
        assert_eq!(kind(DepthImage::new(&data, 4, 2, 6, "16UC1", false)), Err("depth_step"));
        assert_eq!(kind(DepthImage::new(&data, 4, 2, 16, "32FC1", false)), Err("depth_size"));
        assert_eq!(kind(DepthImage::new(&data, 4, 2, 8, "16UC1", false)), Ok(()));
    }

    /// A pose of four keypoints at depth 2 m, seen at pixels 10 apart.
    fn pose_at_two_metres() -> (CameraPose, Matrix2xX<f64>) {
        let points = Matrix3xX::from_columns(&[
            Vector3::new(0.0, 0.0, 2.0),
            Vector3::new(0.1, 0.0, 2.0),
            Vector3::new(0.0, 0.1, 2.1),
            Vector3::new(0.1, 0.1, 1.9),
        ]);
        let pixels = Matrix2xX::from_column_slice(&[10.0, 10.0, 20.0, 10.0, 10.0, 20.0, 20.0, 20.0]);
        let pose = CameraPose {
            position: Vector3::new(0.05, 0.05, 2.0),
            points,
            orientation: UnitQuaternion::identity(),
            covariance: [0.0; 36],
            metric: true,
        };
        (pose, pixels)
    }

    #[test]
    fn the_scale_follows_the_depth_and_ignores_a_keypoint_on_the_background() {
        let (pose, pixels) = pose_at_two_metres();
        // The object is really 1.5x as far (3 m at the first keypoint); the last keypoint's
        // patch lies on a wall at 9 m; everything else is a wall too.
        let data = image_16(32, 32, |c, r| match (c, r) {
            (8..=12, 8..=12) | (18..=22, 8..=12) => 3000,
            (8..=12, 18..=22) => 3150,
            _ => 9000,
        });
        let depth = DepthImage::new(&data, 32, 32, 64, "16UC1", false).unwrap();
        let fit = fit_depth_scale(&depth, &pose, &pixels, &[1.0; 4], 0.5).unwrap();
        assert_eq!(fit.keypoints, 4);
        assert!((fit.scale - 1.5).abs() < 0.02, "{fit:?}");
        let low_scores = fit_depth_scale(&depth, &pose, &pixels, &[1.0, 0.1, 0.1, 1.0], 0.5);
        assert_eq!(low_scores, Err(NoDepthFit::TooFewReadings), "keypoints below the score do not count");
        let not_metric = CameraPose { metric: false, ..pose };
        assert_eq!(fit_depth_scale(&depth, &not_metric, &pixels, &[1.0; 4], 0.5), Err(NoDepthFit::NotMetric));
    }

    #[test]
    fn a_keypoint_on_a_thin_part_reads_the_part_not_the_wall_behind() {
        // A leg two pixels wide at 2 m in front of a wall at 5 m: 10 of the patch's 25 pixels.
        let data = image_16(16, 16, |c, _| if c == 8 || c == 9 { 2000 } else { 5000 });
        let depth = DepthImage::new(&data, 16, 16, 32, "16UC1", false).unwrap();
        assert_eq!(depth.surface_near(8.5, 8.0), Some(2.0));
    }
}
