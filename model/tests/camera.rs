//! The camera model and projection layer: analytic Jacobians against central finite differences,
//! parallel projection at 1/f = 0, Euler decomposition, and bad parameters.

use inn3d_model::ModelError;
use inn3d_model::camera::{self, Angles, SkeletonParams};
use inn3d_model::skeleton::{BUILTIN, Skeleton};
use inn3d_model::synth::{Generator, SynthConfig};
use nalgebra::{DMatrix, Vector3};
use proptest::prelude::*;

/// Valid parameters for `category`: a synthetic sample's, with roll and 1/f overridden.
fn params(category: &str, seed: u64, roll: f64, inv_focal: f64) -> (Skeleton, SkeletonParams) {
    let s = Skeleton::builtin(category).unwrap();
    let g = Generator::new(s.clone(), SynthConfig::default(), seed).unwrap();
    let mut p = g.sample(0).unwrap().params;
    p.angles.roll = roll;
    p.inv_focal = inv_focal;
    p.translation.z = roll * 10.0;
    (s, p)
}

fn finite_difference(f: impl Fn(&[f64]) -> Vec<f64>, x: &[f64]) -> DMatrix<f64> {
    let f0 = f(x);
    let mut j = DMatrix::zeros(f0.len(), x.len());
    for c in 0..x.len() {
        let h = 1e-6 * x[c].abs().max(1.0);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[c] += h;
        xm[c] -= h;
        let (fp, fm) = (f(&xp), f(&xm));
        for r in 0..f0.len() {
            j[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}

fn assert_close(analytic: &DMatrix<f64>, numeric: &DMatrix<f64>, what: &str) {
    assert_eq!(analytic.shape(), numeric.shape());
    for r in 0..analytic.nrows() {
        for c in 0..analytic.ncols() {
            let (a, n) = (analytic[(r, c)], numeric[(r, c)]);
            assert!((a - n).abs() <= 1e-5 * a.abs().max(1.0), "{what}: d x[{r}] / d p[{c}] analytic {a} numeric {n}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn jacobian_wrt_angles_matches_central_differences(cat in 0usize..BUILTIN.len(), seed in 0u64..10_000, roll in -0.5f64..0.5, inv_f in 0.0f64..(1.0 / 150.0)) {
        let (s, p) = params(BUILTIN[cat], seed, roll, inv_f);
        // The overrides can put a keypoint at or behind the camera, where the projection is
        // refused (not the Jacobian's concern): keep a margin of depth.
        prop_assume!(camera::project(&s, &SkeletonParams { inv_focal: 1.1 * p.inv_focal, ..p.clone() }).is_ok());
        let (_, analytic) = camera::projection_jacobian_angles(&s, &p).unwrap();
        let k = s.num_bases();
        let numeric = finite_difference(
            |v| camera::project(&s, &SkeletonParams::from_angle_vector(k, v)).unwrap().as_slice().to_vec(),
            p.to_angle_vector().as_slice(),
        );
        assert_close(&analytic, &numeric, BUILTIN[cat]);
    }

    #[test]
    fn jacobian_wrt_sin_cos_outputs_matches_central_differences(cat in 0usize..BUILTIN.len(), seed in 0u64..10_000, roll in -0.5f64..0.5, inv_f in 0.0f64..(1.0 / 150.0), gain in 0.3f64..3.0) {
        let (s, p) = params(BUILTIN[cat], seed, roll, inv_f);
        // The overrides can put a keypoint at or behind the camera, where the projection is
        // refused (not the Jacobian's concern): keep a margin of depth.
        prop_assume!(camera::project(&s, &SkeletonParams { inv_focal: 1.1 * p.inv_focal, ..p.clone() }).is_ok());
        // The network's (sin, cos) pairs need not have unit norm: scale one to check the atan2 chain.
        let mut v = p.to_vector();
        let k = s.num_bases();
        v[k + 2] *= gain;
        v[k + 3] *= gain;
        let (_, analytic) = camera::projection_jacobian(&s, v.as_slice()).unwrap();
        let numeric = finite_difference(
            |x| camera::project(&s, &SkeletonParams::from_vector(k, x).unwrap()).unwrap().as_slice().to_vec(),
            v.as_slice(),
        );
        assert_close(&analytic, &numeric, BUILTIN[cat]);
    }

    #[test]
    fn euler_decomposition_round_trips_in_the_elevation_range(el in 3.15f64..4.1, az in -3.1f64..3.1, roll in -0.6f64..0.6) {
        let a = Angles { elevation: el, azimuth: az, roll };
        let back = camera::angles_from_rotation(&camera::rotation(&a), std::f64::consts::PI + 0.4);
        prop_assert!((camera::rotation(&back) - camera::rotation(&a)).abs().max() < 1e-9);
        prop_assert!(camera::angle_distance(back.azimuth, az) < 1e-9 && camera::angle_distance(back.elevation, el) < 1e-9);
    }
}

#[test]
fn inverse_focal_zero_is_exactly_parallel_projection() {
    for cat in BUILTIN {
        let (s, p) = params(cat, 3, 0.2, 0.0);
        let x = camera::project(&s, &p).unwrap();
        let q = p.rotation() * s.shape(p.alpha.as_slice()).unwrap();
        for i in 0..s.num_keypoints() {
            assert_eq!(x[(0, i)], q[(0, i)] + p.translation.x, "{cat}");
            assert_eq!(x[(1, i)], q[(1, i)] + p.translation.y, "{cat}");
        }
    }
}

#[test]
fn perspective_matches_a_pinhole_camera_at_distance_f() {
    // Eq. 3: the paper's camera at distance f is a pinhole camera with focal length f.
    let (s, mut p) = params("chair", 5, 0.0, 1.0 / 300.0);
    p.translation = Vector3::new(7.0, -3.0, 12.0);
    let x = camera::project(&s, &p).unwrap();
    let q = camera::transform(&s.shape(p.alpha.as_slice()).unwrap(), &p);
    for i in 0..s.num_keypoints() {
        let depth = q[(2, i)] + 300.0;
        assert!((x[(0, i)] - 300.0 * q[(0, i)] / depth).abs() < 1e-9);
        assert!((x[(1, i)] - 300.0 * q[(1, i)] / depth).abs() < 1e-9);
    }
}

#[test]
fn parameter_vector_round_trips_and_rejects_nan_by_name() {
    let (s, p) = params("sofa", 9, 0.1, 1.0 / 250.0);
    let v = p.to_vector();
    let back = SkeletonParams::from_vector(s.num_bases(), v.as_slice()).unwrap();
    // Angles come back wrapped to (-π, π]: compare the rotation, and everything else directly.
    assert!((back.rotation() - p.rotation()).abs().max() < 1e-12);
    assert_eq!((&back.alpha, back.translation, back.inv_focal), (&p.alpha, p.translation, p.inv_focal));

    let mut bad = v.clone();
    bad[s.num_bases() + 3] = f64::NAN;
    let err = SkeletonParams::from_vector(s.num_bases(), bad.as_slice()).unwrap_err();
    assert!(matches!(&err, ModelError::NonFinite { name, .. } if name == "cos_azimuth"), "{err}");

    let mut nan_f = p.clone();
    nan_f.inv_focal = f64::INFINITY;
    let err = camera::project(&s, &nan_f).unwrap_err();
    assert!(matches!(&err, ModelError::NonFinite { name, .. } if name == "inv_focal"), "{err}");
    assert!(matches!(SkeletonParams::from_vector(s.num_bases(), &[0.0; 3]), Err(ModelError::ShapeMismatch { .. })));
}

#[test]
fn a_point_behind_the_camera_is_an_error_not_a_flipped_projection() {
    let (s, mut p) = params("table", 2, 0.0, 1.0 / 120.0);
    p.translation.z = -500.0;
    assert!(camera::project(&s, &p).unwrap_err().to_string().contains("behind the camera"));
}

#[test]
fn an_angle_wraps_into_minus_pi_to_pi_on_the_same_point_of_the_circle() {
    use std::f64::consts::PI;
    for a in [-7.0 * PI, -PI, -0.3, 0.0, 0.3, PI, 3.0 * PI / 2.0, 9.5] {
        let w = camera::wrap_angle(a);
        assert!(w > -PI && w <= PI + 1e-12, "{a} -> {w}");
        assert!(camera::angle_distance(w, a) < 1e-9, "{a} -> {w}");
    }
    assert!((camera::wrap_angle(-PI) - PI).abs() < 1e-12, "−π is π");
}
