use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

fn measurement(stamp: f64, azimuth: f64, position: Vector3<f64>) -> PoseMeasurement {
    PoseMeasurement {
        stamp,
        orientation: UnitQuaternion::from_euler_angles(0.3, azimuth, 0.0),
        position,
        position_variance: Vector3::new(0.01, 0.01, 0.04),
        rotation_variance: 0.01,
        alpha: DVector::from_vec(vec![1.0, 0.2]),
        inv_focal: 0.001,
    }
}

fn steps(filter: &mut PoseFilter, frames: &[PoseMeasurement]) -> Vec<(FilterStep, FilteredPose)> {
    frames.iter().map(|m| filter.update(m)).map(|p| (p.step, p)).collect()
}

#[test]
fn a_single_flipped_view_is_held_and_a_lasting_one_is_taken() {
    let at = Vector3::new(0.1, 0.0, 2.0);
    let settings = FilterSettings { hold_frames: 3, ..FilterSettings::default() };
    let mut filter = PoseFilter::start(settings, &measurement(0.0, 0.5, at));
    for k in 1..10 {
        filter.update(&measurement(k as f64 * 0.1, 0.5, at));
    }
    let steady = UnitQuaternion::from_euler_angles(0.3, 0.5, 0.0);
    // One frame read from behind (the interpreter's side-to-back flip): the track does not move.
    let flipped = filter.update(&measurement(1.0, 0.5 + PI, at));
    assert_eq!(flipped.step, FilterStep::HeldView);
    assert!(flipped.orientation.angle_to(&steady) < 0.05, "{}", flipped.orientation.angle_to(&steady));
    let back = filter.update(&measurement(1.1, 0.5, at));
    assert_eq!(back.step, FilterStep::Followed);
    // A view that lasts (the object was turned): held for two frames, taken on the third.
    let turned: Vec<_> = (0..4).map(|k| measurement(1.2 + k as f64 * 0.1, 0.5 + PI / 2.0, at)).collect();
    let got: Vec<FilterStep> = steps(&mut filter, &turned).into_iter().map(|(s, _)| s).collect();
    assert_eq!(got, [FilterStep::HeldView, FilterStep::HeldView, FilterStep::SwitchedView, FilterStep::Followed]);
    let now = filter.update(&measurement(1.6, 0.5 + PI / 2.0, at));
    let target = UnitQuaternion::from_euler_angles(0.3, 0.5 + PI / 2.0, 0.0);
    assert!(now.orientation.angle_to(&target) < 0.05);
}

#[test]
fn two_different_flips_in_a_row_do_not_add_up_to_a_switch() {
    let at = Vector3::new(0.0, 0.0, 2.0);
    let settings = FilterSettings { hold_frames: 2, ..FilterSettings::default() };
    let mut filter = PoseFilter::start(settings, &measurement(0.0, 0.0, at));
    filter.update(&measurement(0.1, 0.0, at));
    assert_eq!(filter.update(&measurement(0.2, PI, at)).step, FilterStep::HeldView);
    assert_eq!(filter.update(&measurement(0.3, PI / 2.0, at)).step, FilterStep::HeldView);
    assert_eq!(filter.update(&measurement(0.4, PI / 2.0, at)).step, FilterStep::SwitchedView);
}

#[test]
fn a_track_no_frame_agrees_with_is_restarted_after_twice_the_hold() {
    let at = Vector3::new(0.0, 0.0, 2.0);
    let settings = FilterSettings { hold_frames: 2, ..FilterSettings::default() };
    let mut filter = PoseFilter::start(settings, &measurement(0.0, 0.0, at));
    filter.update(&measurement(0.1, 0.0, at));
    // Views far from the track and from each other: held, until four in a row.
    let views = [PI, PI / 2.0, -PI / 2.0, PI];
    let got: Vec<FilterStep> =
        views.iter().enumerate().map(|(k, &a)| filter.update(&measurement(0.2 + 0.1 * k as f64, a, at)).step).collect();
    assert_eq!(got, [FilterStep::HeldView, FilterStep::HeldView, FilterStep::HeldView, FilterStep::SwitchedView]);
}

#[test]
fn an_outlier_translation_is_held_and_a_lasting_jump_is_taken() {
    let at = Vector3::new(0.1, 0.0, 2.0);
    let settings = FilterSettings { hold_frames: 3, ..FilterSettings::default() };
    let mut filter = PoseFilter::start(settings, &measurement(0.0, 0.5, at));
    for k in 1..10 {
        filter.update(&measurement(k as f64 * 0.1, 0.5, at));
    }
    let far = Vector3::new(1.5, 0.0, 2.0);
    let held = filter.update(&measurement(1.0, 0.5, far));
    assert_eq!(held.step, FilterStep::HeldTranslation);
    assert!((held.position - at).norm() < 0.05, "{:?}", held.position);
    let frames: Vec<_> = (1..3).map(|k| measurement(1.0 + k as f64 * 0.1, 0.5, far)).collect();
    let got: Vec<FilterStep> = steps(&mut filter, &frames).into_iter().map(|(s, _)| s).collect();
    assert_eq!(got, [FilterStep::HeldTranslation, FilterStep::MovedTranslation]);
    assert!((filter.update(&measurement(1.3, 0.5, far)).position - far).norm() < 0.05);
}

#[test]
fn a_steady_turn_is_followed_without_lag_and_with_less_jitter() {
    let (dt, rate) = (0.1, 0.3);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let at = Vector3::new(0.0, 0.0, 2.0);
    let truth: Vec<f64> = (0..300).map(|k| rate * k as f64 * dt).collect();
    let frames: Vec<_> =
        truth.iter().enumerate().map(|(k, &a)| measurement(k as f64 * dt, a + noise.sample(&mut rng), at)).collect();
    let mut filter = PoseFilter::start(FilterSettings::default(), &frames[0]);
    let filtered: Vec<FilteredPose> = frames[1..].iter().map(|m| filter.update(m)).collect();
    // The angle between consecutive orientations against the truth's, and the error.
    let step_error = |a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>| (a.angle_to(b) - rate * dt).abs();
    let (mut raw_jitter, mut jitter, mut lag) = (0.0, 0.0, 0.0);
    let settled = 30..filtered.len();
    for k in settled.clone() {
        raw_jitter += step_error(&frames[k + 1].orientation, &frames[k].orientation);
        jitter += step_error(&filtered[k].orientation, &filtered[k - 1].orientation);
        let truth_k = UnitQuaternion::from_euler_angles(0.3, truth[k + 1], 0.0);
        lag += (filtered[k].orientation * truth_k.inverse()).scaled_axis().y;
    }
    assert!(raw_jitter / jitter > 3.0, "jitter only {:.2}x lower", raw_jitter / jitter);
    let lag = lag / settled.len() as f64;
    assert!(lag.abs() < 0.2 * rate * dt, "mean error {lag} rad: a lag");
    assert!(filtered.iter().all(|p| p.step == FilterStep::Followed));
}

#[test]
fn time_going_back_or_a_long_gap_starts_the_track_again() {
    let at = Vector3::new(0.0, 0.0, 2.0);
    let mut filter = PoseFilter::start(FilterSettings::default(), &measurement(5.0, 0.0, at));
    assert_eq!(filter.update(&measurement(5.1, 0.0, at)).step, FilterStep::Followed);
    let back = filter.update(&measurement(1.0, PI, at));
    assert_eq!(back.step, FilterStep::Started);
    assert!(back.orientation.angle_to(&measurement(1.0, PI, at).orientation) < 1e-9);
    assert_eq!(filter.update(&measurement(9.0, 0.0, at)).step, FilterStep::Started);
    assert_eq!(filter.update(&measurement(9.0, 0.0, at)).step, FilterStep::Started, "the same stamp again");
}

#[test]
fn the_covariance_shrinks_across_but_keeps_the_size_prior_along_the_ray() {
    let at = Vector3::new(0.0, 0.0, 2.0);
    let mut filter = PoseFilter::start(FilterSettings::default(), &measurement(0.0, 0.0, at));
    let mut last = None;
    for k in 1..30 {
        last = Some(filter.update(&measurement(k as f64 * 0.1, 0.0, at)));
    }
    let c = last.unwrap().covariance;
    assert!(c[0] < 0.01 && c[0] > 0.0, "x variance {}", c[0]);
    assert_eq!(c[2 * 6 + 2], 0.04, "z keeps the prior's variance");
    assert!(c[3 * 6 + 3] < 0.01, "rotation variance {}", c[3 * 6 + 3]);
}
