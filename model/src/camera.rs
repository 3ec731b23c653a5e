//! The paper's camera model and projection layer (Eq. 2 and Eq. 3).
//!
//! The camera sits at distance `f` from the object's origin looking down +z (REP-103 optical
//! axes: x right, y down in the image), so a point `q = R·Y + T` projects to
//! `x = q_xy / (1 + q_z / f)` = `f·q_xy / (q_z + f)` (Eq. 3), in input pixels relative to the
//! principal point. The network predicts `inv_focal = 1/f`; `inv_focal = 0` is parallel projection.
//!
//! Rotation: `R = Rz(roll) · Rx(elevation) · Ry(azimuth)`: the object turns about its own up axis
//! (azimuth), the camera tilts about its x axis (elevation; π is a level camera that sees the
//! y-up object upright in the y-down image) and rolls about the optical axis. With roll = 0 this is
//! the original code's `Rx(θ1)·Ry(θ2)·Rz(θ3)`; we apply roll last so it is a true in-plane rotation.
//! The network represents each angle as a (sin, cos) pair, which is continuous; the angle is
//! `atan2(sin, cos)`, so the pair need not be normalised.

use nalgebra::{DMatrix, DVector, Matrix2xX, Matrix3, Matrix3xX, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result, ensure_finite};
use crate::skeleton::Skeleton;

/// Viewpoint angles in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Angles {
    pub elevation: f64,
    pub azimuth: f64,
    pub roll: f64,
}

/// The parameters `S = {alpha, R, T, 1/f}` the 3D interpreter predicts.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonParams {
    pub alpha: DVector<f64>,
    pub angles: Angles,
    /// Translation in input pixels (x, y, z).
    pub translation: Vector3<f64>,
    /// `1/f` in 1/pixels; 0 is parallel projection.
    pub inv_focal: f64,
}

/// Layout of the flat parameter vector: `[alpha (K) | sin/cos of elevation, azimuth, roll (6) | T (3) | 1/f]`.
pub const ROTATION_PARAMS: usize = 6;

/// Number of entries in the flat parameter vector of a skeleton with `num_bases` bases.
pub fn num_params(num_bases: usize) -> usize {
    num_bases + ROTATION_PARAMS + 3 + 1
}

/// Number of entries when angles are used directly instead of sin/cos pairs.
pub fn num_angle_params(num_bases: usize) -> usize {
    num_bases + 3 + 3 + 1
}

impl SkeletonParams {
    pub fn rotation(&self) -> Matrix3<f64> {
        rotation(&self.angles)
    }

    /// The flat vector `[alpha | sin/cos pairs | T | 1/f]` (the interpreter's output layout).
    pub fn to_vector(&self) -> DVector<f64> {
        let a = &self.angles;
        let mut v: Vec<f64> = self.alpha.iter().copied().collect();
        for t in [a.elevation, a.azimuth, a.roll] {
            v.extend([t.sin(), t.cos()]);
        }
        v.extend(self.translation.iter());
        v.push(self.inv_focal);
        DVector::from_vec(v)
    }

    /// Inverse of [`to_vector`](Self::to_vector). Errors name the first non-finite entry.
    pub fn from_vector(num_bases: usize, v: &[f64]) -> Result<SkeletonParams> {
        let expected = num_params(num_bases);
        if v.len() != expected {
            return Err(ModelError::ShapeMismatch { what: "skeleton parameter vector".into(), expected, got: v.len() });
        }
        for (i, &x) in v.iter().enumerate() {
            ensure_finite(&param_name(num_bases, i), x)?;
        }
        let r = &v[num_bases..num_bases + ROTATION_PARAMS];
        let t = &v[num_bases + ROTATION_PARAMS..];
        Ok(SkeletonParams {
            alpha: DVector::from_column_slice(&v[..num_bases]),
            angles: Angles { elevation: r[0].atan2(r[1]), azimuth: r[2].atan2(r[3]), roll: r[4].atan2(r[5]) },
            translation: Vector3::new(t[0], t[1], t[2]),
            inv_focal: t[3],
        })
    }

    /// Errors with the name and value of the first non-finite parameter.
    pub fn check_finite(&self) -> Result<()> {
        let v = self.to_angle_vector();
        for (i, &x) in v.iter().enumerate() {
            let name = angle_param_name(self.alpha.len(), i);
            ensure_finite(&name, x)?;
        }
        Ok(())
    }

    /// `[alpha | elevation, azimuth, roll | T | 1/f]`, the layout of [`projection_jacobian_angles`].
    pub fn to_angle_vector(&self) -> DVector<f64> {
        let a = &self.angles;
        let mut v: Vec<f64> = self.alpha.iter().copied().collect();
        v.extend([a.elevation, a.azimuth, a.roll]);
        v.extend(self.translation.iter());
        v.push(self.inv_focal);
        DVector::from_vec(v)
    }

    pub fn from_angle_vector(num_bases: usize, v: &[f64]) -> SkeletonParams {
        let k = num_bases;
        SkeletonParams {
            alpha: DVector::from_column_slice(&v[..k]),
            angles: Angles { elevation: v[k], azimuth: v[k + 1], roll: v[k + 2] },
            translation: Vector3::new(v[k + 3], v[k + 4], v[k + 5]),
            inv_focal: v[k + 6],
        }
    }
}

/// Human-readable name of entry `i` of the flat (sin/cos) parameter vector.
pub fn param_name(num_bases: usize, i: usize) -> String {
    const ROT: [&str; 6] = ["sin_elevation", "cos_elevation", "sin_azimuth", "cos_azimuth", "sin_roll", "cos_roll"];
    match i {
        i if i < num_bases => format!("alpha[{i}]"),
        i if i < num_bases + 6 => ROT[i - num_bases].to_string(),
        i if i < num_bases + 9 => format!("translation[{}]", i - num_bases - 6),
        _ => "inv_focal".to_string(),
    }
}

fn angle_param_name(num_bases: usize, i: usize) -> String {
    const ANG: [&str; 3] = ["elevation", "azimuth", "roll"];
    match i {
        i if i < num_bases => format!("alpha[{i}]"),
        i if i < num_bases + 3 => ANG[i - num_bases].to_string(),
        i if i < num_bases + 6 => format!("translation[{}]", i - num_bases - 3),
        _ => "inv_focal".to_string(),
    }
}

fn rot_x(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn rot_y(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rot_z(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}
fn d_rot_x(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(0.0, 0.0, 0.0, 0.0, -s, -c, 0.0, c, -s)
}
fn d_rot_y(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(-s, 0.0, c, 0.0, 0.0, 0.0, -c, 0.0, -s)
}
fn d_rot_z(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0)
}

/// `R = Rz(roll) · Rx(elevation) · Ry(azimuth)`.
pub fn rotation(a: &Angles) -> Matrix3<f64> {
    rot_z(a.roll) * rot_x(a.elevation) * rot_y(a.azimuth)
}

/// `∂R/∂(elevation, azimuth, roll)`.
fn rotation_derivatives(a: &Angles) -> [Matrix3<f64>; 3] {
    let (rz, rx, ry) = (rot_z(a.roll), rot_x(a.elevation), rot_y(a.azimuth));
    [rz * d_rot_x(a.elevation) * ry, rz * rx * d_rot_y(a.azimuth), d_rot_z(a.roll) * rx * ry]
}

/// The two Euler decompositions of a rotation; returns the one whose elevation is nearest
/// (on the circle) to `elevation_hint`.
pub fn angles_from_rotation(r: &Matrix3<f64>, elevation_hint: f64) -> Angles {
    // Row 3 of Rz·Rx·Ry is [-cos(el) sin(az), sin(el), cos(el) cos(az)]; column 2 gives roll.
    let s_el = r[(2, 1)].clamp(-1.0, 1.0);
    let horizontal = (r[(2, 0)].powi(2) + r[(2, 2)].powi(2)).sqrt();
    let branch = |c_el: f64| {
        let elevation = s_el.atan2(c_el);
        let (azimuth, roll) = if c_el.abs() > 1e-12 {
            ((-r[(2, 0)] / c_el).atan2(r[(2, 2)] / c_el), (-r[(0, 1)] / c_el).atan2(r[(1, 1)] / c_el))
        } else {
            // Gimbal lock (looking straight down the up axis): put everything in azimuth.
            ((r[(0, 2)]).atan2(r[(0, 0)]), 0.0)
        };
        Angles { elevation, azimuth, roll }
    };
    let (a, b) = (branch(horizontal), branch(-horizontal));
    if angle_distance(a.elevation, elevation_hint) <= angle_distance(b.elevation, elevation_hint) { a } else { b }
}

/// How far the camera is above the object's horizon (radians, in (−π, π]): the elevation less
/// π, the level camera, on the circle; positive when it looks down on the object.
pub fn above_horizon(elevation: f64) -> f64 {
    elevation.rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// An angle (radians) wrapped into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let d = a.rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d }
}

/// Absolute difference of two angles on the circle, in `[0, π]`.
pub fn angle_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// The perspective divisor of Eq. 3, `1 + z/f`: a point at depth `z` in camera-aligned
/// coordinates projects to `q_xy / depth_factor`; zero or below, it is at or behind the camera.
pub fn depth_factor(z: f64, inv_focal: f64) -> f64 {
    1.0 + inv_focal * z
}

/// Eq. 3 for one point `q` in camera-aligned coordinates.
pub fn project_point(q: &Vector3<f64>, inv_focal: f64) -> [f64; 2] {
    let d = depth_factor(q.z, inv_focal);
    [q.x / d, q.y / d]
}

/// Points `R·Y + T` (3×N) in camera-aligned coordinates, before projection.
pub fn transform(y: &Matrix3xX<f64>, p: &SkeletonParams) -> Matrix3xX<f64> {
    let mut q = p.rotation() * y;
    for mut c in q.column_iter_mut() {
        c += p.translation;
    }
    q
}

/// The projection layer `X = P(R·Σ alpha_k B_k + T)` (Eq. 2): 2×N input pixels about the
/// principal point. Errors on a parameter that is not finite or a point behind the camera.
pub fn project(skeleton: &Skeleton, p: &SkeletonParams) -> Result<Matrix2xX<f64>> {
    p.check_finite()?;
    let q = transform(&skeleton.shape(p.alpha.as_slice())?, p);
    let mut x = Matrix2xX::zeros(q.ncols());
    for (i, c) in q.column_iter().enumerate() {
        let d = depth_factor(c.z, p.inv_focal);
        if d <= 0.0 {
            return Err(ModelError::InvalidConfig(format!(
                "keypoint {i} ({}) is at or behind the camera (1 + z/f = {d})",
                skeleton.keypoint_names[i]
            )));
        }
        x[(0, i)] = c.x / d;
        x[(1, i)] = c.y / d;
    }
    Ok(x)
}

/// The projection and its Jacobian with respect to `[alpha | elevation, azimuth, roll | T | 1/f]`
/// (2N × (K + 7); rows `2i`, `2i+1` are keypoint `i`'s x and y).
///
/// With `q = R·Y + T`, `d = 1 + q_z/f`: `∂x/∂q = [1/d, 0, −x·(1/f)/d]`, `∂x/∂(1/f) = −x·q_z/d`
/// (and likewise for y), `∂q/∂alpha_k = R·B_k`, `∂q/∂T = I`, `∂q/∂θ = (∂R/∂θ)·Y`.
pub fn projection_jacobian_angles(skeleton: &Skeleton, p: &SkeletonParams) -> Result<(Matrix2xX<f64>, DMatrix<f64>)> {
    let x = project(skeleton, p)?;
    let k = skeleton.num_bases();
    let n = skeleton.num_keypoints();
    let y = skeleton.shape(p.alpha.as_slice())?;
    let r = p.rotation();
    let dr = rotation_derivatives(&p.angles);
    let q = transform(&y, p);
    let g = p.inv_focal;
    let mut jac = DMatrix::zeros(2 * n, num_angle_params(k));
    for i in 0..n {
        let qi = q.column(i);
        let d = depth_factor(qi.z, g);
        let (u, v) = (x[(0, i)], x[(1, i)]);
        // Chain through ∂x/∂q for a column dq of ∂q/∂param.
        let mut put = |col: usize, dq: Vector3<f64>| {
            jac[(2 * i, col)] = (dq.x - u * g * dq.z) / d;
            jac[(2 * i + 1, col)] = (dq.y - v * g * dq.z) / d;
        };
        for (kk, b) in skeleton.base_shapes.iter().enumerate() {
            put(kk, r * b.column(i));
        }
        let yi: Vector3<f64> = y.column(i).into();
        for (j, drj) in dr.iter().enumerate() {
            put(k + j, drj * yi);
        }
        for j in 0..3 {
            put(k + 3 + j, Vector3::ith(j, 1.0));
        }
        jac[(2 * i, k + 6)] = -u * qi.z / d;
        jac[(2 * i + 1, k + 6)] = -v * qi.z / d;
    }
    Ok((x, jac))
}

/// The projection and its Jacobian with respect to the flat sin/cos parameter vector
/// ([`SkeletonParams::to_vector`]), what the end-to-end stage back-propagates through.
/// For `θ = atan2(s, c)`: `∂θ/∂s = c/(s²+c²)`, `∂θ/∂c = −s/(s²+c²)`.
pub fn projection_jacobian(skeleton: &Skeleton, params: &[f64]) -> Result<(Matrix2xX<f64>, DMatrix<f64>)> {
    let k = skeleton.num_bases();
    let p = SkeletonParams::from_vector(k, params)?;
    let (x, ja) = projection_jacobian_angles(skeleton, &p)?;
    let sincos = &params[k..k + ROTATION_PARAMS];
    let mut jac = DMatrix::zeros(ja.nrows(), num_params(k));
    jac.columns_mut(0, k).copy_from(&ja.columns(0, k));
    for a in 0..3 {
        let (s, c) = (sincos[2 * a], sincos[2 * a + 1]);
        let r2 = s * s + c * c;
        let dtheta = ja.column(k + a);
        jac.column_mut(k + 2 * a).copy_from(&(dtheta * (c / r2)));
        jac.column_mut(k + 2 * a + 1).copy_from(&(dtheta * (-s / r2)));
    }
    jac.columns_mut(k + 6, 4).copy_from(&ja.columns(k + 3, 4));
    Ok((x, jac))
}

/// `points` (2×N, input pixels) about the principal point `centre`, as [`project_shape`] gives
/// them before it adds `centre` (what the refinement fits).
pub fn about_centre(points: &Matrix2xX<f64>, centre: [f64; 2]) -> Matrix2xX<f64> {
    let mut about = points.clone();
    for mut c in about.column_iter_mut() {
        c[0] -= centre[0];
        c[1] -= centre[1];
    }
    about
}

/// Projects object-frame points `y` with `params` into input pixels with the principal point at `centre`.
pub fn project_shape(y: &Matrix3xX<f64>, params: &SkeletonParams, centre: [f64; 2]) -> Result<Matrix2xX<f64>> {
    let q = transform(y, params);
    let mut x = Matrix2xX::zeros(q.ncols());
    for (i, c) in q.column_iter().enumerate() {
        if depth_factor(c.z, params.inv_focal) <= 0.0 {
            return Err(ModelError::InvalidConfig(format!("keypoint {i} is behind the camera")));
        }
        let [u, v] = project_point(&c.into(), params.inv_focal);
        x[(0, i)] = u + centre[0];
        x[(1, i)] = v + centre[1];
    }
    Ok(x)
}
