//! Reader for the Occlusion-Net CAD car keypoints (`pca_3d_cad.npy`: 472 cars × 12 keypoints ×
//! [3 labels, x, y, z]), used only to validate the hand-designed car bases. Those data are for
//! non-commercial research: inn3d reads a copy the user supplies and ships nothing derived from it.
//!
//! The file's label columns do not name points consistently, so points are named by geometry:
//! the CAD frame has x forward, y up and z to the car's right; in our frame (x left, y up,
//! z forward) the four lowest points are wheels, the four highest the roof corners, the rest the
//! lights, and front/back and left/right are the signs of z and x about each group's centre.

use std::path::Path;

use nalgebra::{Matrix3xX, Vector3};

use super::Skeleton;
use crate::error::{ModelError, Result};

fn npy_err(path: &Path, reason: impl ToString) -> ModelError {
    ModelError::Tensor { path: path.to_path_buf(), reason: reason.to_string() }
}

/// Reads the file and returns each car in `car`'s keypoint order, in our object frame, plus the
/// number of cars whose points could not be named uniquely (left out).
pub fn read_occlusion_net(path: &Path, car: &Skeleton) -> Result<(Vec<Matrix3xX<f64>>, usize)> {
    let bytes = std::fs::read(path).map_err(|source| ModelError::Io { path: path.to_path_buf(), source })?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| npy_err(path, e))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    if shape.len() != 3 || shape[1] != 12 || shape[2] != 6 {
        return Err(npy_err(path, format!("shape {shape:?}, expected [cars, 12, 6]")));
    }
    let data: Vec<f64> = npy.into_vec().map_err(|e| npy_err(path, e))?;
    let name = |s: &str| car.keypoint_index(s).ok_or_else(|| npy_err(path, format!("car skeleton has no {s}")));
    let slots = [
        // group, (front, left) -> keypoint name
        ["left_front_wheel", "right_front_wheel", "left_back_wheel", "right_back_wheel"],
        ["left_front_light", "right_front_light", "left_back_trunk", "right_back_trunk"],
        ["upper_left_windshield", "upper_right_windshield", "upper_left_rearwindow", "upper_right_rearwindow"],
    ]
    .map(|g| g.map(name));
    let slots: Vec<Vec<usize>> =
        slots.into_iter().map(|g| g.into_iter().collect::<Result<Vec<_>>>()).collect::<Result<_>>()?;
    let mut cars = Vec::new();
    let mut rejected = 0;
    for c in 0..shape[0] {
        let pts: Vec<Vector3<f64>> = (0..12)
            .map(|k| {
                let o = (c * 12 + k) * 6 + 3;
                Vector3::new(-data[o + 2], data[o + 1], data[o])
            })
            .collect();
        let mut by_height: Vec<usize> = (0..12).collect();
        by_height.sort_by(|&a, &b| pts[a].y.total_cmp(&pts[b].y));
        let groups = [&by_height[0..4], &by_height[8..12], &by_height[4..8]];
        let mut y = Matrix3xX::from_element(12, f64::NAN);
        let mut ok = true;
        for (g, members) in [(0usize, groups[0]), (2, groups[1]), (1, groups[2])] {
            let centre: Vector3<f64> = members.iter().map(|&i| pts[i]).sum::<Vector3<f64>>() / 4.0;
            for &i in members {
                let (front, left) = (pts[i].z > centre.z, pts[i].x > centre.x);
                let slot = match (front, left) {
                    (true, true) => 0,
                    (true, false) => 1,
                    (false, true) => 2,
                    (false, false) => 3,
                };
                let target = slots[g][slot];
                if y[(0, target)].is_finite() {
                    ok = false;
                }
                y.set_column(target, &pts[i]);
            }
        }
        if ok {
            cars.push(y);
        } else {
            rejected += 1;
        }
    }
    Ok((cars, rejected))
}
