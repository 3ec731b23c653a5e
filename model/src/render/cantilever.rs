//! A cantilever armchair drawn on a chair's keypoints: IKEA's POANG and its kind, the commonest
//! chair of the real IKEA photos and the one the estimator reads back to front
//! (`docs/results/real_photos.md`). In place of four straight legs each side is one bent frame,
//! a closed loop from the front leg end up a forward curve to an armrest, back along it, down
//! behind the seat to the back leg end and along a floor runner to the front again; seat and back
//! are one thick cushion. The frame passes through the leg-end keypoints and the cushion through
//! the seat and back keypoints, so the labels stay the projected keypoints, and the z-buffer
//! hides what the frame and cushion cover.

use nalgebra::{Matrix3xX, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::materials::{random_material, wood_material};
use super::raster::{Canvas, Material};
use super::stick_figure::{Projection, draw_panels};
use crate::camera;
use crate::error::Result;
use crate::skeleton::Skeleton;
use crate::synth::Sample;

/// The chair keypoints the frame is built on, per side (right, then left).
const SIDES: [[&str; 5]; 2] = [
    ["leg_front_right", "leg_back_right", "seat_front_right", "seat_back_right", "top_right"],
    ["leg_front_left", "leg_back_left", "seat_front_left", "seat_back_left", "top_left"],
];

/// The edges a cantilever chair does not have: the four straight legs.
const LEGS: [[&str; 2]; 4] = [
    ["leg_front_right", "seat_front_right"],
    ["leg_front_left", "seat_front_left"],
    ["leg_back_left", "seat_back_left"],
    ["leg_back_right", "seat_back_right"],
];

/// One drawn cantilever chair, in the object frame: the keypoints followed by the frame's own
/// points, the frame's segments and the cushion's edges as index pairs into them.
#[derive(Debug, Clone)]
pub struct CantileverChair {
    pub points: Matrix3xX<f64>,
    pub frame: Vec<[usize; 2]>,
    pub cushion: Vec<[usize; 2]>,
    /// Frame thickness relative to the stick figure's limb, and the cushion's.
    pub frame_scale: f64,
    pub cushion_scale: f64,
}

impl CantileverChair {
    /// Draws the chair of `sample` (whose keypoints it was built on): its frame in wood or the
    /// object's material, its cushion (outline and the skeleton's `panels`) in a material of its
    /// own half of the time.
    pub fn draw(
        &self,
        canvas: &mut Canvas,
        panels: &[[usize; 4]],
        sample: &Sample,
        view: &Projection,
        material: Material,
        rng: &mut ChaCha8Rng,
    ) -> Result<()> {
        let frame_material = if rng.random_bool(0.6) { wood_material(material, rng) } else { material };
        let cushion_material = if rng.random_bool(0.5) { random_material(rng) } else { material };
        let frame = view.points(&self.points, &sample.params, self.frame_scale)?;
        for &[a, b] in &self.frame {
            canvas.capsule(frame[a], frame[b], &frame_material);
        }
        let cushion = view.points(&self.points, &sample.params, self.cushion_scale)?;
        for &[a, b] in &self.cushion {
            canvas.capsule(cushion[a], cushion[b], &cushion_material);
        }
        let keypoints = &cushion[..sample.keypoints_3d.ncols()];
        let camera_frame = camera::transform(&sample.keypoints_3d, &sample.params);
        draw_panels(canvas, panels, keypoints, &camera_frame, &cushion_material);
        Ok(())
    }
}

/// Indices of the five keypoints of each side, `None` for a skeleton without them (only the
/// chair skeletons with four legs have them).
fn side_indices(skeleton: &Skeleton) -> Option<[[usize; 5]; 2]> {
    let mut out = [[0; 5]; 2];
    for (slots, names) in out.iter_mut().zip(SIDES) {
        for (slot, name) in slots.iter_mut().zip(names) {
            *slot = skeleton.keypoint_index(name)?;
        }
    }
    Some(out)
}

/// Whether `skeleton` can be drawn as a cantilever chair.
pub fn applies(skeleton: &Skeleton) -> bool {
    side_indices(skeleton).is_some()
}

/// The skeleton's edges but its straight legs: the cushion's outline.
fn cushion_edges(skeleton: &Skeleton) -> Vec<[usize; 2]> {
    let legs: Vec<[usize; 2]> =
        LEGS.iter().filter_map(|[a, b]| Some([skeleton.keypoint_index(a)?, skeleton.keypoint_index(b)?])).collect();
    skeleton.edges.iter().copied().filter(|&[a, b]| !legs.iter().any(|l| *l == [a, b] || *l == [b, a])).collect()
}

/// A cantilever chair on keypoints `y` (object frame) with proportions drawn from `rng`; `None`
/// for a skeleton without the four-legged chair's keypoints.
pub fn build(skeleton: &Skeleton, y: &Matrix3xX<f64>, rng: &mut ChaCha8Rng) -> Option<CantileverChair> {
    let sides = side_indices(skeleton)?;
    let at = |i: usize| -> Vector3<f64> { y.column(i).into_owned() };
    let arm_height = rng.random_range(0.2..0.45);
    let arm_out = rng.random_range(0.05..0.2);
    let front_bulge = rng.random_range(0.1..0.35);
    let back_drop = rng.random_range(0.35..0.65);
    let mut extra: Vec<Vector3<f64>> = Vec::new();
    let mut frame = Vec::new();
    let n = y.ncols();
    for (side, other) in [(sides[0], sides[1]), (sides[1], sides[0])] {
        let [leg_front, leg_back, seat_front, seat_back, top] = side.map(at);
        let outward = (seat_front - at(other[2])) * arm_out;
        let forward = seat_front - seat_back;
        let front_curve = (leg_front + seat_front) * 0.5 + forward * front_bulge + outward * 0.5;
        let arm_front = seat_front + (seat_front - leg_front) * arm_height + outward + forward * 0.1;
        let arm_back = seat_back + (top - seat_back) * arm_height + outward;
        let drop = seat_back + (leg_back - seat_back) * back_drop + outward * 0.5 - forward * 0.15;
        let first = n + extra.len();
        extra.extend([front_curve, arm_front, arm_back, drop]);
        let loop_points = [side[0], first, first + 1, first + 2, first + 3, side[1], side[0]];
        frame.extend(loop_points.windows(2).map(|w| [w[0], w[1]]));
    }
    let mut points = Matrix3xX::zeros(n + extra.len());
    points.columns_mut(0, n).copy_from(y);
    for (k, p) in extra.iter().enumerate() {
        points.set_column(n + k, p);
    }
    Some(CantileverChair {
        points,
        frame,
        cushion: cushion_edges(skeleton),
        frame_scale: rng.random_range(0.8..1.5),
        cushion_scale: rng.random_range(1.5..3.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_frame_replaces_the_legs_and_passes_through_the_leg_ends() {
        let chair = Skeleton::builtin("chair").unwrap();
        let y = chair.base_shapes[0].clone();
        let c = build(&chair, &y, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(c.points.ncols(), y.ncols() + 8, "four frame points a side");
        assert_eq!(c.frame.len(), 12, "a closed loop of six segments a side");
        assert_eq!(c.cushion.len(), chair.edges.len() - 4, "no straight legs");
        for name in ["leg_front_right", "leg_back_left"] {
            let i = chair.keypoint_index(name).unwrap();
            assert!(c.frame.iter().any(|s| s.contains(&i)), "{name} is on the frame");
            assert!(!c.cushion.iter().any(|s| s.contains(&i)), "{name} is not on the cushion");
        }
        // The armrests stand above the seat and outside it.
        let arm = c.points.column(y.ncols() + 1);
        let seat = y.column(chair.keypoint_index("seat_front_right").unwrap());
        assert!(arm.y > seat.y && arm.x.abs() > seat.x.abs(), "arm {arm:?} seat {seat:?}");
        assert!(build(&Skeleton::builtin("table").unwrap(), &y, &mut ChaCha8Rng::seed_from_u64(1)).is_none());
    }
}
