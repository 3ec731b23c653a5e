//! The Zhou-perp baseline recovers the generating parameters from clean keypoints, and rejects
//! bad input with typed errors.

use inn3d_model::ModelError;
use inn3d_model::baseline::{self, BaselineConfig};
use inn3d_model::metrics;
use inn3d_model::skeleton::{BUILTIN, Skeleton};
use inn3d_model::synth::{Generator, SynthConfig};
use nalgebra::Matrix2xX;
use rayon::prelude::*;

/// 2D keypoints about the principal point, as `fit_keypoints` takes them.
fn centred(s: &Skeleton, x: &Matrix2xX<f64>) -> Matrix2xX<f64> {
    let [w, h] = s.image_size;
    let mut c = x.clone();
    for mut col in c.column_iter_mut() {
        col[0] -= w as f64 / 2.0;
        col[1] -= h as f64 / 2.0;
    }
    c
}

/// Fraction of `count` samples whose fitted 3D keypoints are within `tol` (diagonal units).
fn recovery_rate(cat: &str, config: SynthConfig, count: u64, tol: f64) -> f64 {
    let s = Skeleton::builtin(cat).unwrap();
    let g = Generator::new(s.clone(), config, 2024).unwrap();
    let ok = (0..count)
        .into_par_iter()
        .filter(|&i| {
            let smp = g.sample(i).unwrap();
            let fit = baseline::fit_keypoints(&s, &centred(&s, &smp.keypoints_2d), &BaselineConfig::default()).unwrap();
            metrics::keypoint_rmse(&fit.keypoints_3d, &smp.keypoints_3d) < tol
        })
        .count();
    ok as f64 / count as f64
}

#[test]
fn recovers_generating_parameters_from_clean_weak_perspective_keypoints() {
    let clean = SynthConfig { perspective: false, perturbation: 0.0, ..Default::default() };
    let mut rates = Vec::new();
    for cat in BUILTIN {
        let rate = recovery_rate(cat, clean.clone(), 1000, 1e-3);
        rates.push(format!("{cat} {:.1}%", 100.0 * rate));
        assert!(rate >= 0.95, "{cat}: {:.1}% of 1000 samples within 1e-3 of the diagonal ({rates:?})", 100.0 * rate);
    }
    eprintln!("weak-perspective recovery: {}", rates.join(", "));
}

#[test]
fn refines_under_perspective_from_clean_keypoints() {
    // The perspective model is what the refinement adds: on clean perspective keypoints the
    // weak-perspective start alone is off, the refined fit is not.
    let clean = SynthConfig { perturbation: 0.0, ..Default::default() };
    let rate = recovery_rate("chair", clean, 300, 1e-3);
    assert!(rate >= 0.9, "{:.1}% of perspective chairs recovered", 100.0 * rate);
}

#[test]
fn fits_clean_heatmaps_to_within_the_argmax_quantisation() {
    let s = Skeleton::builtin("chair").unwrap();
    let g = Generator::new(s.clone(), SynthConfig::default(), 8).unwrap();
    let geo = g.geometry();
    let errs: Vec<f64> = (0..100)
        .into_par_iter()
        .map(|i| {
            let smp = g.sample(i).unwrap();
            let fit = baseline::fit_heatmaps(&s, &smp.heatmaps, &geo, &BaselineConfig::for_heatmaps()).unwrap();
            metrics::keypoint_rmse(&fit.keypoints_3d, &smp.keypoints_3d)
        })
        .collect();
    let median = metrics::median(&errs);
    assert!(median < 0.05, "median 3D RMSE {median}");
}

#[test]
fn bad_keypoints_are_typed_errors_naming_the_keypoint() {
    let s = Skeleton::builtin("chair").unwrap();
    let mut x = Matrix2xX::from_element(10, 3.0);
    x[(1, 4)] = f64::NAN;
    let err = baseline::fit_keypoints(&s, &x, &BaselineConfig::default()).unwrap_err();
    assert!(matches!(&err, ModelError::NonFinite { name, .. } if name.contains("seat_front_right")), "{err}");
    let err = baseline::fit_keypoints(&s, &Matrix2xX::zeros(4), &BaselineConfig::default()).unwrap_err();
    assert!(matches!(err, ModelError::ShapeMismatch { expected: 10, got: 4, .. }));
    let g = Generator::new(s.clone(), SynthConfig::default(), 0).unwrap();
    let err = baseline::fit_heatmaps(&s, &[0.0; 7], &g.geometry(), &BaselineConfig::default()).unwrap_err();
    assert!(matches!(err, ModelError::ShapeMismatch { .. }));
}
