//! From the crop-space result to the camera optical frame (REP-103: x right, y down, z forward).
//!
//! The interpreter's camera looks along +z of the crop with x right and y down, so its axes are
//! the optical frame's. What it cannot know is the metric scale (one image fixes shape and
//! rotation, not size): a size prior in metres for the skeleton's diagonal fixes it, and the
//! depth follows from the pinhole model, Z = f_x · size / (diagonal in image pixels). The
//! covariance states that ambiguity: the prior's relative deviation becomes a deviation of Z
//! along the viewing ray.

use nalgebra::{Matrix2xX, Matrix3, Matrix3xX, UnitQuaternion, Vector3};

use crate::crop::CropWindow;
use crate::predict::Prediction;
use crate::skeleton::Skeleton;

/// The pinhole intrinsics of a camera (ROS: CameraInfo.K).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// Focal lengths a pinhole camera can have, pixels: below 1 px a pixel spans more than 90° (no
/// lens does), above 10⁶ px a 640-pixel image spans under 0.04° (beyond any telephoto). A K
/// outside would give metric poses off by orders of magnitude, so it is refused.
pub const FOCAL_RANGE_PX: [f64; 2] = [1.0, 1e6];
/// Largest `f_y / f_x` (or its inverse): square-ish pixels, with room for anamorphic lenses.
pub const MAX_PIXEL_ASPECT: f64 = 10.0;
/// Largest |principal point| in pixels (it may lie outside the image, not a million pixels out).
pub const MAX_PRINCIPAL_POINT_PX: f64 = 1e6;

impl Intrinsics {
    /// From the row-major 3×3 K (sensor_msgs/CameraInfo.k). `None` when K is unset (zeros), not
    /// finite, or degenerate: focal lengths outside [`FOCAL_RANGE_PX`], pixels more than
    /// [`MAX_PIXEL_ASPECT`] from square, or a principal point further than
    /// [`MAX_PRINCIPAL_POINT_PX`].
    pub fn from_k(k: &[f64; 9]) -> Option<Intrinsics> {
        let i = Intrinsics { fx: k[0], fy: k[4], cx: k[2], cy: k[5] };
        let focal = |f: f64| (FOCAL_RANGE_PX[0]..=FOCAL_RANGE_PX[1]).contains(&f);
        let centre = |c: f64| c.is_finite() && c.abs() <= MAX_PRINCIPAL_POINT_PX;
        let aspect = (i.fy / i.fx).max(i.fx / i.fy);
        let ok = focal(i.fx) && focal(i.fy) && aspect <= MAX_PIXEL_ASPECT && centre(i.cx) && centre(i.cy);
        ok.then_some(i)
    }
}

/// A category's typical skeleton diagonal in metres, the size prior a node serving several
/// categories gives each (`launch_cfg/objects.launch.yaml` gives the same per node): a chair
/// 0.5 × 0.5 × 0.9 m, a sofa 2.0 × 0.9 × 0.85, a bed 2.1 × 1.6 × 1.0, a dining table
/// 1.5 × 0.9 × 0.75, a car 4.5 × 1.8 × 1.5. `None` for a category not listed.
pub fn typical_diagonal(category: &str) -> Option<f64> {
    match category {
        "chair" | "swivelchair" | "chair_keypointnet" => Some(1.1),
        "sofa" => Some(2.35),
        "bed" => Some(2.8),
        "table" => Some(1.9),
        "car" => Some(5.07),
        _ => None,
    }
}

/// An object's skeleton and pose in the camera frame.
#[derive(Debug, Clone)]
pub struct CameraPose {
    /// 3D keypoints (3×N): metres when `metric`, else crop-plane pixels about the crop centre.
    pub points: Matrix3xX<f64>,
    /// Object-frame origin (the skeleton's centroid) in the camera frame.
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    /// Row-major 6×6 (x, y, z, rotation about x, y, z).
    pub covariance: [f64; 36],
    pub metric: bool,
}

impl CameraPose {
    /// The pose at another `position` and `orientation` (a track filter's), with `shape`'s
    /// keypoints (object frame, the interpreter's units) placed there at this pose's scale: the
    /// size prior's (`object_size` metres for the diagonal) when metric, else the crop's units.
    pub fn placed(
        &self,
        shape: &Matrix3xX<f64>,
        orientation: UnitQuaternion<f64>,
        position: Vector3<f64>,
        covariance: [f64; 36],
        object_size: f64,
    ) -> CameraPose {
        let scale = if self.metric { object_size / Skeleton::diagonal(shape).max(1e-9) } else { 1.0 };
        let mean = Vector3::new(shape.row(0).mean(), shape.row(1).mean(), shape.row(2).mean());
        let rotation = orientation.to_rotation_matrix();
        let mut points = Matrix3xX::zeros(shape.ncols());
        for (i, y) in shape.column_iter().enumerate() {
            points.set_column(i, &(position + rotation * (y - mean) * scale));
        }
        CameraPose { points, position, orientation, covariance, metric: self.metric }
    }
}

/// Places the prediction in the camera frame with `intrinsics` and the size prior, or in crop
/// units without intrinsics.
pub fn camera_pose(
    p: &Prediction,
    window: &CropWindow,
    intrinsics: Option<Intrinsics>,
    object_size: f64,
    object_size_rel_std: f64,
) -> CameraPose {
    let rotation = p.params.rotation();
    let orientation = UnitQuaternion::from_matrix(&rotation);
    let q = &p.camera_points;
    let centroid = Vector3::new(q.row(0).mean(), q.row(1).mean(), q.row(2).mean());
    let diagonal = Skeleton::diagonal(&p.shape).max(1e-9);
    let Some(k) = intrinsics else {
        return CameraPose {
            points: q.clone(),
            position: centroid,
            orientation,
            // In crop units the object's own size is the scale of what is uncertain (its depth
            // there is only the skeleton's offset from T, often near zero).
            covariance: covariance(diagonal, object_size_rel_std, 0.1),
            metric: false,
        };
    };
    let (position, metres_per_unit) = metric_placement(&centroid, p.params.inv_focal, diagonal, window, k, object_size);
    let mut points = Matrix3xX::zeros(q.ncols());
    for (i, c) in q.column_iter().enumerate() {
        points.set_column(i, &(position + (c - centroid) * metres_per_unit));
    }
    let z = position.z;
    CameraPose { points, position, orientation, covariance: covariance(z, object_size_rel_std, 0.1), metric: true }
}

/// Where an object of `object_size` metres (its skeleton's diagonal, `diagonal` interpreter
/// units) lies in the camera frame when the interpreter puts its centroid at `centroid` (crop
/// units, camera-aligned, with `inv_focal`) in `window`: the centroid's position in metres and
/// the metres per interpreter unit. The centroid's pixel and the diagonal's span in image pixels
/// give the depth by the pinhole model, Z = f_x · size / (diagonal in image pixels).
pub fn metric_placement(
    centroid: &Vector3<f64>,
    inv_focal: f64,
    diagonal: f64,
    window: &CropWindow,
    k: Intrinsics,
    object_size: f64,
) -> (Vector3<f64>, f64) {
    let plane_centre = window.plane_size.map(|v| v as f64 / 2.0);
    let d = crate::camera::depth_factor(centroid.z, inv_focal);
    let uv_plane = Matrix2xX::from_column_slice(&[plane_centre[0] + centroid.x / d, plane_centre[1] + centroid.y / d]);
    let uv = window.plane_to_image(&uv_plane);
    let diagonal_px = diagonal.max(1e-9) / d * window.scale();
    let z = k.fx * object_size / diagonal_px.max(1e-9);
    let position = Vector3::new((uv[(0, 0)] - k.cx) * z / k.fx, (uv[(1, 0)] - k.cy) * z / k.fy, z);
    (position, object_size / diagonal.max(1e-9))
}

impl CameraPose {
    /// This metric pose scaled by `scale` about the camera centre (the same pixels, `scale`
    /// times as far and as large: what aligned depth measured, [`crate::depth`]), its depth
    /// deviation `rel_std` of the new depth.
    pub fn scaled(&self, scale: f64, rel_std: f64) -> CameraPose {
        let position = self.position * scale;
        CameraPose {
            points: &self.points * scale,
            position,
            orientation: self.orientation,
            covariance: covariance(position.z, rel_std, 0.1),
            metric: self.metric,
        }
    }
}

/// Depth deviation `rel_std · z` along the ray (here: z), a tenth of it across; `angle_std`
/// radians on each rotation axis.
fn covariance(z: f64, rel_std: f64, angle_std: f64) -> [f64; 36] {
    let along = (rel_std * z).powi(2);
    let across = (0.1 * rel_std * z).powi(2);
    let mut c = [0.0; 36];
    let diag = [across, across, along, angle_std.powi(2), angle_std.powi(2), angle_std.powi(2)];
    for (i, v) in diag.iter().enumerate() {
        c[i * 6 + i] = *v;
    }
    c
}

/// Rotation matrix as a ROS quaternion tuple (x, y, z, w).
pub fn quaternion_xyzw(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(r);
    [q.i, q.j, q.k, q.w]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_intrinsics_are_refused() {
        let k = |fx: f64, fy: f64, cx: f64| [fx, 0.0, cx, 0.0, fy, 240.0, 0.0, 0.0, 1.0];
        assert!(Intrinsics::from_k(&k(525.0, 525.0, 320.0)).is_some());
        for (fx, fy, cx) in [
            (1e308, 1e308, 320.0),
            (1e-308, 1e-308, 320.0),
            (525.0, 0.0, 320.0),
            (525.0, 52_500.0, 320.0),
            (525.0, 525.0, 1e12),
            (f64::INFINITY, 525.0, 320.0),
        ] {
            assert!(Intrinsics::from_k(&k(fx, fy, cx)).is_none(), "fx {fx} fy {fy} cx {cx}");
        }
    }

    #[test]
    fn placing_a_pose_where_it_is_gives_its_points_back() {
        use crate::camera::{Angles, SkeletonParams, transform};
        use crate::crop::BoxXywh;
        use nalgebra::DVector;
        let shape = Matrix3xX::from_column_slice(&[0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 30.0]);
        let params = SkeletonParams {
            alpha: DVector::from_vec(vec![1.0]),
            angles: Angles { elevation: 3.0, azimuth: 0.7, roll: 0.1 },
            translation: Vector3::new(5.0, -3.0, 100.0),
            inv_focal: 0.002,
        };
        let prediction = Prediction {
            keypoints_2d: Matrix2xX::zeros(4),
            scores: vec![1.0; 4],
            camera_points: transform(&shape, &params),
            params,
            shape: shape.clone(),
            projected: Matrix2xX::zeros(4),
            confidence: 1.0,
            view_margin: None,
        };
        let detection = BoxXywh { cx: 300.0, cy: 200.0, width: 120.0, height: 160.0 };
        let window = CropWindow::new(detection, 1.0, [64, 64], [640, 480]).unwrap();
        let k = Intrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
        for intrinsics in [Some(k), None] {
            let pose = camera_pose(&prediction, &window, intrinsics, 1.1, 0.25);
            let again = pose.placed(&shape, pose.orientation, pose.position, pose.covariance, 1.1);
            assert!((again.points - &pose.points).abs().max() < 1e-6, "metric: {}", pose.metric);
            assert_eq!(again.metric, intrinsics.is_some());
        }
    }
}
