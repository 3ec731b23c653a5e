//! Weak-perspective initialisation: `X ≈ Π·R·Σ alpha_k B_k + t` with `Π` the first two rows,
//! solved by alternating orthogonal Procrustes (R) and linear least squares (alpha), after
//! Pavlakos et al. 2017 (`PoseFromKpts_WP`). Scale lives in `alpha`, so R stays a rotation.

use nalgebra::{DMatrix, DVector, Matrix2xX, Matrix3, Matrix3xX, Vector2, Vector3};

use super::BaselineConfig;
use crate::camera::{Angles, SkeletonParams, angles_from_rotation, rotation};
use crate::error::Result;
use crate::skeleton::Skeleton;

/// The ridge prior on the shape coefficients (see `BaselineConfig::shape_prior`).
pub(super) struct ShapePrior {
    pub weight: f64,
    /// Centre `m_k` of each deformation coefficient's range.
    pub centre: Vec<f64>,
}

impl ShapePrior {
    pub fn new(skeleton: &Skeleton, weight: f64) -> ShapePrior {
        ShapePrior { weight, centre: skeleton.ranges.shape.iter().map(|r| (r[0] + r[1]) / 2.0).collect() }
    }
}

struct Solution {
    rotation: Matrix3<f64>,
    alpha: DVector<f64>,
    residual: f64,
}

fn centred(m: &Matrix3xX<f64>) -> Matrix3xX<f64> {
    let c = m.column_mean();
    let mut z = m.clone();
    for mut col in z.column_iter_mut() {
        col -= &c;
    }
    z
}

/// Least squares for alpha given R: the columns are `vec(Π R B̄_k)`, plus the ridge prior rows
/// `√λ·(alpha_k − alpha_0·m_k)` (k ≥ 1).
fn solve_alpha(bases: &[Matrix3xX<f64>], r: &Matrix3<f64>, xc: &Matrix2xX<f64>, prior: &ShapePrior) -> DVector<f64> {
    let n = xc.ncols();
    let k_all = bases.len();
    let mut a = DMatrix::zeros(2 * n + k_all - 1, k_all);
    for (k, b) in bases.iter().enumerate() {
        let p = r.fixed_rows::<2>(0) * b;
        a.view_mut((0, k), (2 * n, 1)).copy_from_slice(p.as_slice());
    }
    let w = prior.weight.sqrt();
    for k in 1..k_all {
        a[(2 * n + k - 1, k)] = w;
        a[(2 * n + k - 1, 0)] = -w * prior.centre[k - 1];
    }
    let mut target = DVector::zeros(2 * n + k_all - 1);
    target.rows_mut(0, 2 * n).copy_from_slice(xc.as_slice());
    a.svd(true, true).solve(&target, 1e-12).expect("SVD with U and V always solves")
}

/// The rotation whose first two rows best map `y` onto `xc` (2×3 Procrustes), completed by the
/// cross product so that det R = +1.
fn solve_rotation(xc: &Matrix2xX<f64>, y: &Matrix3xX<f64>) -> Matrix3<f64> {
    let m = DMatrix::from_column_slice(2, 3, (xc * y.transpose()).as_slice());
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let r2 = u * v_t;
    let r1 = Vector3::new(r2[(0, 0)], r2[(0, 1)], r2[(0, 2)]);
    let r2v = Vector3::new(r2[(1, 0)], r2[(1, 1)], r2[(1, 2)]);
    let r3 = r1.cross(&r2v);
    Matrix3::from_rows(&[r1.transpose(), r2v.transpose(), r3.transpose()])
}

fn residual(bases: &[Matrix3xX<f64>], sol_r: &Matrix3<f64>, alpha: &DVector<f64>, xc: &Matrix2xX<f64>) -> f64 {
    let mut y = Matrix3xX::zeros(xc.ncols());
    for (b, &a) in bases.iter().zip(alpha.iter()) {
        y += b * a;
    }
    (sol_r.fixed_rows::<2>(0) * y - xc).norm_squared()
}

/// Weak-perspective candidates from every start (the start itself and, with alternations, where
/// the alternation ends), best first, with near-duplicate rotations (within 10°) removed and
/// solutions with a negative scale `alpha_0` after the others.
pub(super) fn solve(
    skeleton: &Skeleton,
    x: &Matrix2xX<f64>,
    config: &BaselineConfig,
    elevation_hint: f64,
) -> Result<Vec<SkeletonParams>> {
    let mean_x: Vector2<f64> = x.column_mean();
    let mut xc = x.clone();
    for mut c in xc.column_iter_mut() {
        c -= &mean_x;
    }
    let bases: Vec<Matrix3xX<f64>> = skeleton.base_shapes.iter().map(centred).collect();
    let prior = ShapePrior::new(skeleton, config.shape_prior);
    let mut solutions: Vec<Solution> = Vec::new();
    let [el_lo, el_hi] = skeleton.ranges.elevation;
    let elevations: Vec<f64> = match config.elevation_starts {
        0 | 1 => vec![elevation_hint],
        m => (0..m).map(|i| el_lo + (el_hi - el_lo) * (i as f64 + 0.5) / m as f64).collect(),
    };
    let starts = elevations.iter().flat_map(|&el| {
        (0..config.restarts).map(move |s| (el, std::f64::consts::TAU * s as f64 / config.restarts as f64))
    });
    for (elevation, azimuth) in starts {
        let mut r = rotation(&Angles { elevation, azimuth, roll: 0.0 });
        let mut alpha = solve_alpha(&bases, &r, &xc, &prior);
        // Both the start itself (alpha fitted to the start rotation) and, if asked, where the
        // alternation converges from it are candidates: the alternation can settle in a
        // weak-perspective branch that the perspective refinement cannot leave.
        solutions.push(Solution { residual: residual(&bases, &r, &alpha, &xc), rotation: r, alpha: alpha.clone() });
        if config.alternations > 0 {
            for _ in 0..config.alternations {
                let mut y = Matrix3xX::zeros(xc.ncols());
                for (b, &a) in bases.iter().zip(alpha.iter()) {
                    y += b * a;
                }
                r = solve_rotation(&xc, &y);
                alpha = solve_alpha(&bases, &r, &xc, &prior);
            }
            solutions.push(Solution { residual: residual(&bases, &r, &alpha, &xc), rotation: r, alpha });
        }
    }
    solutions.sort_by(|a, b| {
        (a.alpha[0] <= 0.0, a.residual)
            .partial_cmp(&(b.alpha[0] <= 0.0, b.residual))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut distinct: Vec<Solution> = Vec::new();
    for s in solutions {
        let close = distinct.iter().any(|d| {
            let c = ((d.rotation.transpose() * s.rotation).trace() - 1.0) / 2.0;
            c.clamp(-1.0, 1.0).acos() < 10f64.to_radians()
        });
        if !close {
            distinct.push(s);
        }
    }
    Ok(distinct
        .into_iter()
        .map(|s| {
            let y = skeleton.shape(s.alpha.as_slice()).expect("alpha has K entries");
            let offset = mean_x - (s.rotation * y.column_mean()).fixed_rows::<2>(0);
            SkeletonParams {
                angles: angles_from_rotation(&s.rotation, elevation_hint),
                alpha: s.alpha,
                translation: Vector3::new(offset.x, offset.y, 0.0),
                inv_focal: 0.0,
            }
        })
        .collect())
}
