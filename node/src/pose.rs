//! From the crop-space result to the camera optical frame (REP-103: x right, y down, z forward).
//!
//! The interpreter's camera looks along +z of the crop with x right and y down, so its axes are
//! the optical frame's. What it cannot know is the metric scale (one image fixes shape and
//! rotation, not size): a size prior in metres for the skeleton's diagonal fixes it, and the
//! depth follows from the pinhole model, Z = f_x · size / (diagonal in image pixels). The
//! covariance states that ambiguity: the prior's relative deviation becomes a deviation of Z
//! along the viewing ray.

use inn3d_model::crop::CropWindow;
use inn3d_model::predict::Prediction;
use inn3d_model::skeleton::Skeleton;
use inn3d_msgs::sensor_msgs::CameraInfo;
use nalgebra::{Matrix2xX, Matrix3, Matrix3xX, UnitQuaternion, Vector3};

/// The pinhole intrinsics from CameraInfo.K.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// `None` when K is unset (zeros) or not finite.
    pub fn from_camera_info(info: &CameraInfo) -> Option<Intrinsics> {
        let k = &info.k;
        let i = Intrinsics { fx: k[0], fy: k[4], cx: k[2], cy: k[5] };
        let ok = [i.fx, i.fy, i.cx, i.cy].iter().all(|v| v.is_finite()) && i.fx > 0.0 && i.fy > 0.0;
        ok.then_some(i)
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
            covariance: covariance(centroid.z.abs().max(1.0), object_size_rel_std, 0.1),
            metric: false,
        };
    };
    // Where the centroid appears in the image, and how many image pixels the diagonal spans there.
    let plane_centre = window.plane_size.map(|v| v as f64 / 2.0);
    let d = 1.0 + p.params.inv_focal * centroid.z;
    let uv_plane = Matrix2xX::from_column_slice(&[plane_centre[0] + centroid.x / d, plane_centre[1] + centroid.y / d]);
    let uv = window.plane_to_image(&uv_plane);
    let diagonal_px = diagonal / d * window.scale();
    let z = k.fx * object_size / diagonal_px.max(1e-9);
    let position = Vector3::new((uv[(0, 0)] - k.cx) * z / k.fx, (uv[(1, 0)] - k.cy) * z / k.fy, z);
    let metres_per_unit = object_size / diagonal;
    let mut points = Matrix3xX::zeros(q.ncols());
    for (i, c) in q.column_iter().enumerate() {
        points.set_column(i, &(position + (c - centroid) * metres_per_unit));
    }
    CameraPose { points, position, orientation, covariance: covariance(z, object_size_rel_std, 0.1), metric: true }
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
