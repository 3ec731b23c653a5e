//! Synthetic data: determinism, heatmaps that decode back to their keypoints, noise levels, and
//! the safetensors round trip.

use inn3d_model::camera;
use inn3d_model::heatmap::{self, HeatmapGeometry};
use inn3d_model::skeleton::{BUILTIN, Skeleton};
use inn3d_model::synth::{Generator, SynthConfig, SynthTensors, read_safetensors, write_safetensors};
use nalgebra::Matrix2xX;
use proptest::prelude::*;

fn generator(cat: &str, config: SynthConfig, seed: u64) -> Generator {
    Generator::new(Skeleton::builtin(cat).unwrap(), config, seed).unwrap()
}

#[test]
fn samples_are_a_pure_function_of_seed_and_index() {
    let g = generator("chair", SynthConfig { salt_pepper: 0.1, ..Default::default() }, 42);
    let streamed: Vec<_> = g.iter_from(0).take(5).map(Result::unwrap).collect();
    let direct = g.sample(3).unwrap();
    assert_eq!(streamed[3].heatmaps, direct.heatmaps);
    assert_eq!(streamed[3].params, direct.params);
    assert_ne!(streamed[2].params, streamed[3].params);
    let other_seed = generator("chair", SynthConfig::default(), 43).sample(3).unwrap();
    assert_ne!(other_seed.params, direct.params);
    // Noise draws come after the object, so noise levels compare on the same objects.
    assert_eq!(generator("chair", SynthConfig::default(), 42).sample(3).unwrap().params, direct.params);
}

#[test]
fn ground_truth_is_consistent_with_the_projection_layer() {
    for cat in BUILTIN {
        let g = generator(cat, SynthConfig { perturbation: 0.0, ..Default::default() }, 7);
        let s = g.sample(11).unwrap();
        let skeleton = &g.skeleton;
        let [w, h] = skeleton.image_size;
        let x = camera::project(skeleton, &s.params).unwrap();
        let y = skeleton.shape(s.params.alpha.as_slice()).unwrap();
        assert!((&y - &s.keypoints_3d).abs().max() < 1e-9, "{cat}");
        for i in 0..skeleton.num_keypoints() {
            assert!((x[(0, i)] + w as f64 / 2.0 - s.keypoints_2d[(0, i)]).abs() < 1e-9, "{cat}");
            assert!((x[(1, i)] + h as f64 / 2.0 - s.keypoints_2d[(1, i)]).abs() < 1e-9, "{cat}");
        }
        // Structural parameters are scale times the shape coefficients.
        for (k, a) in s.shape_coefficients.iter().enumerate() {
            assert!((s.params.alpha[k + 1] - s.params.alpha[0] * a).abs() < 1e-9);
            let [lo, hi] = skeleton.ranges.shape[k];
            assert!((lo..=hi).contains(a));
        }
    }
}

#[test]
fn every_keypoint_lies_inside_the_frame() {
    for cat in BUILTIN {
        let g = generator(cat, SynthConfig::default(), 1);
        let [w, h] = g.skeleton.image_size;
        for i in 0..200 {
            let s = g.sample(i).unwrap();
            assert!(
                s.keypoints_2d.column_iter().all(|p| p[0] >= 0.0 && p[0] < w as f64 && p[1] >= 0.0 && p[1] < h as f64),
                "{cat} sample {i}"
            );
        }
    }
}

#[test]
fn perturbation_has_the_configured_deviation() {
    let g = generator("sofa", SynthConfig::default(), 5);
    let (mut sum2, mut count) = (0.0, 0usize);
    for i in 0..400 {
        let s = g.sample(i).unwrap();
        let clean = g.skeleton.shape(s.params.alpha.as_slice()).unwrap();
        let d = Skeleton::diagonal(&clean);
        for (a, b) in s.keypoints_3d.iter().zip(clean.iter()) {
            sum2 += ((a - b) / d).powi(2);
            count += 1;
        }
    }
    let sd = (sum2 / count as f64).sqrt();
    assert!((sd - 0.01).abs() < 0.0005, "relative deviation {sd}");
}

#[test]
fn parallel_projection_and_the_heatmap_size_are_parameters() {
    let g =
        generator("table", SynthConfig { perspective: false, heatmap_size: Some([40, 30]), ..Default::default() }, 2);
    let s = g.sample(0).unwrap();
    assert_eq!(s.params.inv_focal, 0.0);
    assert_eq!(s.heatmaps.len(), 8 * 40 * 30);
    let paper = generator("table", SynthConfig::default(), 2);
    assert_eq!([paper.geometry().width, paper.geometry().height], [30, 40], "default is the 240x320 input / 8");
}

#[test]
fn salt_and_pepper_touches_the_requested_fraction_of_cells() {
    let clean = generator("bed", SynthConfig::default(), 9).sample(0).unwrap().heatmaps;
    let noisy = generator("bed", SynthConfig { salt_pepper: 0.2, ..Default::default() }, 9).sample(0).unwrap().heatmaps;
    let touched = noisy.iter().filter(|&&v| v == 0.0 || v == 1.0).count() as f64 / noisy.len() as f64;
    let already = clean.iter().filter(|&&v| v == 0.0 || v == 1.0).count() as f64 / clean.len() as f64;
    assert!((touched - already - 0.2 * (1.0 - already)).abs() < 0.02, "touched {touched}, already {already}");
}

#[test]
fn invalid_configurations_are_rejected() {
    let s = Skeleton::builtin("chair").unwrap();
    for bad in [
        SynthConfig { heatmap_sigma: 0.0, ..Default::default() },
        SynthConfig { salt_pepper: 1.5, ..Default::default() },
        SynthConfig { perturbation: f64::NAN, ..Default::default() },
        SynthConfig { heatmap_size: Some([0, 30]), ..Default::default() },
    ] {
        assert!(Generator::new(s.clone(), bad, 0).is_err());
    }
}

#[test]
fn safetensors_round_trip_keeps_every_tensor_and_the_metadata() {
    let config = SynthConfig { salt_pepper: 0.05, ..Default::default() };
    let g = generator("swivelchair", config.clone(), 77);
    let samples: Vec<_> = (10..16).map(|i| g.sample(i).unwrap()).collect();
    let geo = g.geometry();
    let t = SynthTensors::from_samples("swivelchair", 77, &config, [geo.width, geo.height], &samples);
    let dir = std::env::temp_dir().join(format!("inn3d-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.safetensors");
    write_safetensors(&t, &path).unwrap();
    let back = read_safetensors(&path).unwrap();
    assert_eq!(back, t);
    assert_eq!((back.count, back.num_keypoints, back.num_bases, back.first_index), (6, 13, 7, 10));
    std::fs::write(&path, b"not a tensor file").unwrap();
    assert!(read_safetensors(&path).unwrap_err().to_string().contains("s.safetensors"));
    std::fs::remove_dir_all(&dir).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn heatmap_argmax_recovers_keypoints_within_half_a_cell(x in 0.0f64..319.99, y in 0.0f64..239.99, sigma in 0.5f64..2.5) {
        let geometry = HeatmapGeometry { width: 40, height: 30, input_size: [320, 240] };
        let kp = Matrix2xX::from_column_slice(&[x, y]);
        let maps = heatmap::render(&kp, &geometry, sigma);
        let (found, score) = heatmap::argmax(&maps, 1, &geometry);
        let [cx, cy] = geometry.cell_size();
        prop_assert!((found[(0, 0)] - x).abs() <= cx / 2.0 + 1e-9 && (found[(1, 0)] - y).abs() <= cy / 2.0 + 1e-9);
        // The nearest cell centre is at most half a cell away on each axis.
        prop_assert!(f64::from(score[0]) >= (-0.5 / (2.0 * sigma * sigma)).exp() - 1e-6 && score[0] <= 1.0);
    }

    #[test]
    fn sub_cell_peaks_recover_a_gaussian_keypoint_exactly(x in 8.0f64..312.0, y in 8.0f64..232.0, sigma in 0.5f64..2.5) {
        let geometry = HeatmapGeometry { width: 40, height: 30, input_size: [320, 240] };
        let kp = Matrix2xX::from_column_slice(&[x, y]);
        let maps = heatmap::render(&kp, &geometry, sigma);
        let (found, score) = heatmap::peaks(&maps, 1, &geometry);
        // A Gaussian's logarithm is a parabola: the vertex is the keypoint (f32 rounding aside).
        prop_assert!((found[(0, 0)] - x).abs() < 0.02 && (found[(1, 0)] - y).abs() < 0.02, "{found} vs ({x}, {y})");
        prop_assert_eq!(score, heatmap::argmax(&maps, 1, &geometry).1);
    }

    #[test]
    fn decoding_finds_a_clean_keypoint_within_a_tenth_of_a_cell(x in 32.0f64..208.0, y in 32.0f64..288.0) {
        let geometry = HeatmapGeometry { width: 30, height: 40, input_size: [240, 320] };
        let kp = Matrix2xX::from_column_slice(&[x, y]);
        let maps = heatmap::render(&kp, &geometry, 1.0);
        let (found, score) = heatmap::decode(&maps, 1, &geometry, 1.0);
        prop_assert!((found[(0, 0)] - x).abs() < 0.8 && (found[(1, 0)] - y).abs() < 0.8, "{found} vs ({x}, {y})");
        // The score is the raw heatmap's (at most 1), not the smoothed one's.
        prop_assert_eq!(score, heatmap::argmax(&maps, 1, &geometry).1);
    }
}

#[test]
fn decoding_skips_non_finite_cells_and_outvotes_isolated_salt() {
    let geometry = HeatmapGeometry { width: 30, height: 40, input_size: [240, 320] };
    let kp = Matrix2xX::from_column_slice(&[100.0, 200.0, 60.0, 50.0]);
    let mut maps = heatmap::render(&kp, &geometry, 1.0);
    let cells = geometry.cells();
    for i in [5usize, 310, 1111] {
        maps[i] = 1.0;
    }
    maps[cells + 7] = f32::NAN;
    maps[cells + 8] = f32::INFINITY;
    let (found, scores) = heatmap::decode(&maps, 2, &geometry, 1.0);
    for (k, [x, y]) in [[100.0, 200.0], [60.0, 50.0]].into_iter().enumerate() {
        assert!((found[(0, k)] - x).abs() < 1.0 && (found[(1, k)] - y).abs() < 1.0, "{k}: {found}");
        assert!(scores[k] > 0.8 && scores[k] <= 1.0, "{scores:?}");
    }
    let (p, s) =
        heatmap::decode(&[f32::NAN; 24], 2, &HeatmapGeometry { width: 4, height: 3, input_size: [32, 24] }, 1.0);
    assert!(p.iter().all(|v| v.is_nan()) && s == [0.0, 0.0]);
}

#[test]
fn argmax_of_every_synthetic_sample_is_within_half_a_cell() {
    for cat in BUILTIN {
        let g = generator(cat, SynthConfig::default(), 3);
        let geo = g.geometry();
        let [cx, cy] = geo.cell_size();
        for i in 0..50 {
            let s = g.sample(i).unwrap();
            let (found, _) = heatmap::argmax(&s.heatmaps, s.keypoints_2d.ncols(), &geo);
            for k in 0..s.keypoints_2d.ncols() {
                assert!((found[(0, k)] - s.keypoints_2d[(0, k)]).abs() <= cx / 2.0 + 1e-9, "{cat} {i} {k}");
                assert!((found[(1, k)] - s.keypoints_2d[(1, k)]).abs() <= cy / 2.0 + 1e-9, "{cat} {i} {k}");
            }
        }
    }
}

#[test]
fn argmax_of_a_nan_heatmap_gives_nan_with_zero_score() {
    let geometry = HeatmapGeometry { width: 4, height: 3, input_size: [32, 24] };
    let (p, s) = heatmap::argmax(&[f32::NAN; 12], 1, &geometry);
    assert!(p[(0, 0)].is_nan() && s[0] == 0.0);
}

#[test]
fn matched_filter_keeps_a_gaussian_peak_and_outvotes_isolated_salt() {
    let geometry = HeatmapGeometry { width: 30, height: 40, input_size: [240, 320] };
    let kp = Matrix2xX::from_column_slice(&[100.0, 200.0]);
    let mut maps = heatmap::render(&kp, &geometry, 1.0);
    // Three isolated salt cells at full value, far from the peak.
    for i in [5usize, 310, 1111] {
        maps[i] = 1.0;
    }
    let (found, _) = heatmap::argmax(&heatmap::smooth(&maps, 1, &geometry, 1.0), 1, &geometry);
    assert!((found[(0, 0)] - 100.0).abs() <= 4.0 && (found[(1, 0)] - 200.0).abs() <= 4.0, "{found}");
    assert_eq!(heatmap::smooth(&maps, 1, &geometry, 0.0), maps);
}
