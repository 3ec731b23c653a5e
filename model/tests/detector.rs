//! The committed COCO detector (`models/detector`, from `scripts/import-detector`): its graph
//! against the outputs recorded at conversion, through both backends; the whole detector on a
//! photo (scikit-image's CC0 coffee: a cup on a table).

use std::path::{Path, PathBuf};

use inn3d_model::crop::Interleaved8;
use inn3d_model::detect::{DETECTOR_JSON, DetectOptions, Detector, DetectorSpec};
use inn3d_model::infer::{self, Backend};
use serde_json::Value;

fn detector_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/detector")
}

fn fixture_png() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/backbone/coffee_224.png")
}

/// record.py's fixture input: the PNG at the top-left of a zero canvas, BGR, (v - mean) / std.
fn fixture_input(spec: &DetectorSpec) -> Vec<f32> {
    let rgb = image::open(fixture_png()).unwrap().to_rgb8();
    let [w, h] = spec.input.size;
    let mut planes = vec![0.0f32; 3 * w * h];
    for c in 0..3 {
        let source = if spec.input.channels == "BGR" { 2 - c } else { c };
        for y in 0..h {
            for x in 0..w {
                let v = if x < rgb.width() as usize && y < rgb.height() as usize {
                    rgb.get_pixel(x as u32, y as u32)[source] as f32
                } else {
                    0.0
                };
                planes[(c * h + y) * w + x] = (v - spec.input.mean[c]) / spec.input.std[c];
            }
        }
    }
    planes
}

#[test]
fn the_graph_gives_the_outputs_recorded_at_conversion_in_both_backends() {
    let dir = detector_dir();
    let spec = DetectorSpec::read(&dir.join(DETECTOR_JSON)).unwrap();
    let recorded: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/detector/coffee_outputs.json"))
            .unwrap(),
    )
    .unwrap();
    let input = fixture_input(&spec);
    for backend in [Backend::Ort, Backend::Tract] {
        let mut graph = infer::load(&dir.join(&spec.file), backend, 1).unwrap();
        let mut outputs = vec![Vec::new(); graph.output_names().len()];
        graph.run(&input, 1, &mut outputs).unwrap();
        for (name, values) in graph.output_names().iter().zip(&outputs) {
            let want = &recorded["outputs"][name];
            let sum: f64 = values.iter().map(|&v| v as f64).sum();
            let want_sum = want["sum"].as_f64().unwrap();
            assert!(
                (sum - want_sum).abs() <= 1e-3 * want_sum.abs().max(1.0),
                "{backend:?} {name}: sum {sum} against {want_sum}"
            );
            for top in want["top"].as_array().unwrap() {
                let (i, v) = (top[0].as_u64().unwrap() as usize, top[1].as_f64().unwrap());
                assert!((values[i] as f64 - v).abs() < 1e-3, "{backend:?} {name}[{i}]: {} against {v}", values[i]);
            }
        }
    }
}

#[test]
fn the_detector_finds_the_cup_in_the_coffee_photo() {
    let rgb = image::open(fixture_png()).unwrap().to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let image = Interleaved8::packed_rgb(rgb.as_raw(), w, h).unwrap();
    let mut detector = Detector::open(&detector_dir(), Backend::Tract, 1).unwrap();
    // The 224-pixel fixture is scaled up 1.43x into the 320 input, where the cup scores 0.35 and a
    // "toilet" over the whole cut 0.36 (on the 600x400 photo it was cut from: the cup 0.61); so a
    // threshold under the default.
    let options = DetectOptions { score_threshold: 0.3, ..DetectOptions::default() };
    let all = detector.detect(&image, &options).unwrap();
    let cup = all.iter().find(|d| d.class == "cup").unwrap_or_else(|| panic!("no cup in {all:?}"));
    assert!(cup.score > 0.33, "{cup:?}");
    // The cup fills the middle of the photo.
    let b = cup.bbox;
    assert!(b.width > 0.3 * w as f64 && b.height > 0.3 * h as f64, "{cup:?}");
    assert!((b.cx - w as f64 / 2.0).abs() < 0.25 * w as f64, "{cup:?}");
    assert!(all.windows(2).all(|p| p[0].score >= p[1].score), "best first");

    let only_chairs = DetectOptions { classes: vec!["chair".into()], ..options.clone() };
    assert!(detector.detect(&image, &only_chairs).unwrap().iter().all(|d| d.class == "chair"));
    let unknown = DetectOptions { classes: vec!["sofa".into()], ..DetectOptions::default() };
    let error = detector.detect(&image, &unknown).unwrap_err().to_string();
    assert!(error.contains("\"sofa\"") && error.contains("couch"), "{error}");
}
