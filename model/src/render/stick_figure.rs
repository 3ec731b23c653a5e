//! The procedural object's solids: each skeleton edge a capsule, each keypoint a sphere, panels
//! as flat-shaded triangles, every point projected as the labels were (the box jitter included).

use nalgebra::{Matrix3xX, Vector3};

use super::box_jitter;
use super::raster::{Canvas, Material, Projected};
use crate::camera::{self, SkeletonParams};
use crate::error::Result;
use crate::skeleton::Skeleton;
use crate::synth::Sample;

/// How points beyond the keypoints are projected as the keypoints were: the input plane, the
/// box jitter's scale and shift, and the limb radius in camera units.
pub struct Projection {
    pub plane: [f64; 2],
    pub jitter: Option<(f64, [f64; 2])>,
    pub world_radius: f64,
}

impl Projection {
    /// `y` (object frame) under `params`, each point a solid of `thickness` limbs.
    pub fn points(&self, y: &Matrix3xX<f64>, params: &SkeletonParams, thickness: f64) -> Result<Vec<Projected>> {
        let centre = [self.plane[0] / 2.0, self.plane[1] / 2.0];
        let mut x = camera::project_shape(y, params, centre)?;
        let world_radius = self.world_radius * thickness;
        if let Some((s, d)) = self.jitter {
            x = box_jitter::apply(&x, self.plane, s, d);
        }
        let scale = self.jitter.map_or(1.0, |(s, _)| s);
        let q = camera::transform(y, params);
        Ok(q.column_iter()
            .zip(x.column_iter())
            .map(|(c, p)| Projected {
                x: p[0],
                y: p[1],
                depth: c.z,
                radius: world_radius * scale / camera::depth_factor(c.z, params.inv_focal),
                world_radius,
            })
            .collect())
    }
}

/// Keypoints `y` (object frame) under `params`, placed where `sample.keypoints_2d` put them
/// (so the labels are the projections), with the limb radius projected per point.
pub fn project_solid(
    y: &Matrix3xX<f64>,
    params: &SkeletonParams,
    sample: &Sample,
    world_radius: f64,
) -> Vec<Projected> {
    let q = camera::transform(y, params);
    q.column_iter()
        .enumerate()
        .map(|(i, c)| {
            let scale = 1.0 / crate::camera::depth_factor(c.z, params.inv_focal);
            Projected {
                x: sample.keypoints_2d[(0, i)],
                y: sample.keypoints_2d[(1, i)],
                depth: c.z,
                radius: world_radius * scale,
                world_radius,
            }
        })
        .collect()
}

pub fn draw_object(
    canvas: &mut Canvas,
    skeleton: &Skeleton,
    points: &[Projected],
    joint_scale: f64,
    material: &Material,
) {
    for &[a, b] in &skeleton.edges {
        canvas.capsule(points[a], points[b], material);
    }
    for p in points {
        let joint = Projected { radius: p.radius * joint_scale, world_radius: p.world_radius * joint_scale, ..*p };
        canvas.sphere(joint, material);
    }
}

/// Each panel as two triangles, shaded with their normals from the view-frame keypoints `view`.
pub fn draw_panels(
    canvas: &mut Canvas,
    panels: &[[usize; 4]],
    points: &[Projected],
    view: &Matrix3xX<f64>,
    m: &Material,
) {
    for &[a, b, c, d] in panels {
        for [i, j, k] in [[a, b, c], [a, c, d]] {
            let corners = [i, j, k].map(|v| view.column(v).into_owned());
            flat_triangle(canvas, [points[i], points[j], points[k]], corners, m);
        }
    }
}

/// One flat-shaded triangle: `points` on the canvas, its normal from the same corners `view` in
/// view coordinates; a degenerate one is skipped.
pub fn flat_triangle(canvas: &mut Canvas, points: [Projected; 3], view: [Vector3<f64>; 3], m: &Material) {
    let [p, q, r] = view;
    let n = (q - p).cross(&(r - p));
    let len = n.norm();
    if len < 1e-12 {
        return;
    }
    let normal = [(n.x / len) as f32, (n.y / len) as f32, (n.z / len) as f32];
    canvas.triangle(points, normal, m);
}
