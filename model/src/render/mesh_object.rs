//! A library mesh (`meshes`) drawn in place of a sample's stick figure. The sample keeps its
//! viewpoint, translation and 1/f; its shape becomes the mesh's: the mesh and its placed keypoints
//! are scaled and moved onto the sampled keypoints (least squares, no rotation: both frames are
//! the skeleton's), so the labels are the projected mesh keypoints and `alpha` is their fit in
//! the category's basis (`Skeleton::fit_shape`).

use nalgebra::{Matrix2xX, Matrix3xX, Vector3};

use super::raster::{Canvas, Material, Projected};
use crate::camera::project_shape;
use crate::camera::{self, SkeletonParams};
use crate::meshes::library::PlacedMesh;
use crate::skeleton::Skeleton;
use crate::synth::Sample;

/// A mesh placed in a sample's object frame, and its projection.
pub struct MeshInstance<'a> {
    pub mesh: &'a PlacedMesh,
    /// Vertices in the object frame (3×V).
    pub vertices: Matrix3xX<f64>,
    /// Vertices in input pixels (2×V).
    pub projected: Matrix2xX<f64>,
}

/// Gives `sample` the shape of `mesh` (3D and 2D keypoints, alpha) and returns the placed mesh;
/// `None`, leaving the sample as it was, when a vertex would be behind the camera.
pub fn substitute<'a>(
    sample: &mut Sample,
    mesh: &'a PlacedMesh,
    skeleton: &Skeleton,
    centre: [f64; 2],
) -> Option<MeshInstance<'a>> {
    let (scale, shift) = similarity_onto(&mesh.keypoints, &sample.keypoints_3d);
    let place = |m: &Matrix3xX<f64>| {
        let mut out = m * scale;
        for mut c in out.column_iter_mut() {
            c += shift;
        }
        out
    };
    let keypoints = place(&mesh.keypoints);
    let vertices = place(&mesh.mesh.vertices);
    let projected = project_shape(&vertices, &sample.params, centre).ok()?;
    sample.keypoints_2d = project_shape(&keypoints, &sample.params, centre).ok()?;
    let fit = skeleton.fit_shape(&keypoints);
    if fit.alpha[0].abs() > 1e-9 {
        sample.shape_coefficients = fit.alpha.iter().skip(1).map(|a| a / fit.alpha[0]).collect();
    }
    sample.params.alpha = fit.alpha;
    sample.keypoints_3d = keypoints;
    Some(MeshInstance { mesh, vertices, projected })
}

/// Scale `s` and shift `t` minimising `‖s·from + t − to‖` over the columns.
fn similarity_onto(from: &Matrix3xX<f64>, to: &Matrix3xX<f64>) -> (f64, Vector3<f64>) {
    let n = from.ncols().max(1) as f64;
    let (mf, mt) = (from.column_sum() / n, to.column_sum() / n);
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in from.column_iter().zip(to.column_iter()) {
        num += (a - mf).dot(&(b - mt));
        den += (a - mf).norm_squared();
    }
    let s = if den > 0.0 { num / den } else { 1.0 };
    (s, mt - mf * s)
}

/// Draws every triangle of `instance` under `params`, flat-shaded with `material`'s light; each OBJ
/// material keeps its own colour when `own_colours`, else all take `material`'s albedo.
pub fn draw(
    canvas: &mut Canvas,
    instance: &MeshInstance,
    params: &SkeletonParams,
    material: &Material,
    own_colours: bool,
) {
    let view = camera::transform(&instance.vertices, params);
    let mesh = &instance.mesh.mesh;
    let point = |i: u32| {
        let i = i as usize;
        Projected {
            x: instance.projected[(0, i)],
            y: instance.projected[(1, i)],
            depth: view[(2, i)],
            radius: 0.0,
            world_radius: 0.0,
        }
    };
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let m = if own_colours {
            Material { albedo: mesh.albedo[mesh.triangle_material[t] as usize], ..*material }
        } else {
            *material
        };
        super::stick_figure::flat_triangle(
            canvas,
            tri.map(point),
            tri.map(|i| view.column(i as usize).into_owned()),
            &m,
        );
    }
}
