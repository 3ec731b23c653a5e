//! `inn3d predict`, `inn3d lift` and `inn3d retrieve` on fixtures made here from seeded renders
//! and synthetic objects with known truth, run as a user runs them (the built binary, the
//! shipped chair model).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use inn3d_model::contract::model_json::KeypointNaming;
use inn3d_model::image_objects::RgbImage;
use inn3d_model::metrics;
use inn3d_model::render::{RenderConfig, RenderedSample, Renderer};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::{Generator, SynthConfig};
use nalgebra::{Matrix2xX, Matrix3xX};
use serde_json::{Value, json};

fn chair_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair")
}

fn inn3d(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_inn3d")).args(args).output().expect("inn3d runs");
    eprintln!(
        "inn3d {}\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Held-out renders: a seed no training run uses.
fn renders(count: u64) -> Vec<RenderedSample> {
    let r = Renderer::new(Skeleton::builtin("chair").unwrap(), SynthConfig::default(), RenderConfig::default(), 90_210)
        .unwrap();
    (0..count).map(|i| r.render(i).unwrap()).collect()
}

fn write_png(sample: &RenderedSample, path: &Path) {
    RgbImage { width: sample.width, height: sample.height, rgb: sample.rgb.clone() }.write_png(path).unwrap();
}

fn points_2d(value: &Value) -> Matrix2xX<f64> {
    let points = value.as_array().unwrap();
    Matrix2xX::from_fn(points.len(), |r, c| points[c][if r == 0 { "x" } else { "y" }].as_f64().unwrap())
}

fn points_3d(value: &Value) -> Matrix3xX<f64> {
    let points = value.as_array().unwrap();
    Matrix3xX::from_fn(points.len(), |r, c| points[c][["x", "y", "z"][r]].as_f64().unwrap())
}

#[test]
fn predict_writes_overlay_views_and_json_and_a_box_crops_the_same_object() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let samples = renders(6);
    for (i, s) in samples.iter().enumerate() {
        write_png(s, &dir.path().join(format!("chair{i}.png")));
    }
    // One image, whole-image crop: the three files, 10 named keypoints, finite 3D.
    let png = dir.path().join("chair0.png");
    let out = inn3d(&["predict", "--model", model, png.to_str().unwrap(), "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success());
    let overlay = RgbImage::read(&dir.path().join("chair0_overlay.png")).unwrap();
    assert_eq!((overlay.width, overlay.height), (240, 320));
    assert_ne!(overlay.rgb, samples[0].rgb, "the overlay draws on the image");
    let views = RgbImage::read(&dir.path().join("chair0_3d.png")).unwrap();
    assert_eq!((views.width, views.height), (440, 220));
    let whole = read_json(&dir.path().join("chair0.json"));
    let object = &whole["objects"][0];
    assert_eq!(object["keypoints_2d"].as_array().unwrap().len(), 10);
    assert_eq!(object["keypoints_2d"][8]["name"], "top_right");
    let shape = points_3d(&object["keypoints_3d"]);
    assert!(shape.iter().all(|v| v.is_finite()));
    assert_eq!(object["alpha"].as_array().unwrap().len(), 5);
    assert!(object["inv_focal"].as_f64().unwrap().is_finite());
    assert!(object.get("view_margin").is_none(), "no view hypotheses unless asked");
    // With view hypotheses: the kept view's margin over the runner-up.
    let args = ["predict", "--model", model, png.to_str().unwrap(), "--view-hypotheses", "--out"];
    assert!(inn3d(&[&args[..], &[dir.path().to_str().unwrap()]].concat()).status.success());
    let margin = read_json(&dir.path().join("chair0.json"))["objects"][0]["view_margin"].as_f64().unwrap();
    assert!(margin >= 0.0, "view margin {margin}");

    // Every render: PCK@0.1 of the estimator's keypoints against the renderer's labels.
    let mut pck = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let png = dir.path().join(format!("chair{i}.png"));
        let args = ["predict", "--model", model, png.to_str().unwrap(), "--out"];
        assert!(inn3d(&[&args[..], &[dir.path().to_str().unwrap()]].concat()).status.success());
        let j = read_json(&dir.path().join(format!("chair{i}.json")));
        let x = points_2d(&j["objects"][0]["keypoints_2d"]);
        pck.push(metrics::pck(&x, &s.sample.keypoints_2d, &s.visible, [240.0, 320.0], 0.1));
    }
    let mean = pck.iter().sum::<f64>() / pck.len() as f64;
    eprintln!("predict PCK@0.1 per render {pck:?}, mean {mean:.3}");
    assert!(mean >= 0.3, "mean PCK@0.1 {mean:.3} of the shipped chair model on held-out renders");

    // The same render pasted into a larger image at (100, 60), with its plane as the box and
    // margin 1: the crop is the render, so the answer is the whole-image one shifted.
    let (w, h) = (520, 420);
    let mut canvas = vec![40u8; w * h * 3];
    for row in 0..320 {
        let dst = 3 * ((60 + row) * w + 100);
        canvas[dst..dst + 240 * 3].copy_from_slice(&samples[0].rgb[row * 240 * 3..(row + 1) * 240 * 3]);
    }
    let scene = dir.path().join("scene.jpg.png");
    RgbImage { width: w, height: h, rgb: canvas }.write_png(&scene).unwrap();
    let out = inn3d(&[
        "predict",
        "--model",
        model,
        scene.to_str().unwrap(),
        "--bbox",
        "100,60,240,320",
        "--margin",
        "1",
        "--bbox",
        "2000,2000,10,10",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "one box outside the image skips that object only");
    let boxed = read_json(&dir.path().join("scene.jpg.json"));
    let a = points_2d(&object["keypoints_2d"]);
    let b = points_2d(&boxed["objects"][0]["keypoints_2d"]);
    for c in 0..a.ncols() {
        assert!((b[(0, c)] - a[(0, c)] - 100.0).abs() < 1e-6 && (b[(1, c)] - a[(1, c)] - 60.0).abs() < 1e-6);
    }
    assert_eq!(boxed["objects"][0]["bbox"], json!([100.0, 60.0, 240.0, 320.0]));
    assert!(boxed["objects"][1]["error"].as_str().unwrap().contains("outside"), "{}", boxed["objects"][1]);
}

#[test]
fn predict_names_a_broken_image_and_a_model_without_an_estimator() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let s = &renders(1)[0];
    let png = dir.path().join("chair.png");
    write_png(s, &png);
    let bytes = std::fs::read(&png).unwrap();
    let truncated = dir.path().join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let out = inn3d(&["predict", "--model", model, truncated.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("truncated.png") && err.contains("not a readable image"), "{err}");

    // The chair's interpreter alone: a model directory without an estimator.
    let lifter = dir.path().join("lifter");
    std::fs::create_dir(&lifter).unwrap();
    std::fs::copy(chair_model().join("interpreter.onnx"), lifter.join("interpreter.onnx")).unwrap();
    let mut json: Value = serde_json::from_slice(&std::fs::read(chair_model().join("model.json")).unwrap()).unwrap();
    json["graphs"].as_object_mut().unwrap().remove("keypoints");
    std::fs::write(lifter.join("model.json"), json.to_string()).unwrap();
    let out = inn3d(&["predict", "--model", lifter.to_str().unwrap(), png.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no keypoint estimator"));
}

/// A COCO keypoint file of synthetic chairs placed in 640×480 images, with their truth.
fn coco_fixture(count: u64) -> (Value, Vec<Matrix3xX<f64>>) {
    let chair = Skeleton::builtin("chair").unwrap();
    let generator = Generator::new(chair.clone(), SynthConfig::default(), 4_242).unwrap();
    let (mut annotations, mut truth) = (Vec::new(), Vec::new());
    // The model's COCO names (Keypoint-5's, sides mirrored) in reverse order: matching is by
    // name, not position.
    let names: Vec<String> = KeypointNaming::for_skeleton(&chair).coco_names.into_iter().rev().collect();
    for i in 0..count {
        let s = generator.sample(i).unwrap();
        let (ox, oy) = (50.0 + 30.0 * (i % 7) as f64, 20.0 + 10.0 * (i % 5) as f64);
        let mut keypoints = Vec::new();
        for k in (0..10).rev() {
            // Every fifth annotation has its top_left unlabelled (v = 0, zeros, as COCO writes it).
            let missing = i % 5 == 0 && chair.keypoint_names[k] == "top_left";
            if missing {
                keypoints.extend([0.0, 0.0, 0.0]);
            } else {
                keypoints.extend([s.keypoints_2d[(0, k)] + ox, s.keypoints_2d[(1, k)] + oy, 2.0]);
            }
        }
        let (lo, hi) = s.keypoints_2d.column_iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), c| {
            ([lo[0].min(c[0]), lo[1].min(c[1])], [hi[0].max(c[0]), hi[1].max(c[1])])
        });
        annotations.push(json!({
            "id": 100 + i, "image_id": i, "category_id": 62, "num_keypoints": 10,
            "keypoints": keypoints, "bbox": [lo[0] + ox, lo[1] + oy, hi[0] - lo[0], hi[1] - lo[1]],
        }));
        truth.push(s.keypoints_3d.clone());
    }
    annotations
        .push(json!({ "id": 999, "image_id": 0, "category_id": 62, "keypoints": [1.0, 2.0], "bbox": [0, 0, 10, 10] }));
    annotations.push(
        json!({ "id": 998, "image_id": 0, "category_id": 1, "keypoints": [1.0, 2.0, 2.0], "bbox": [0, 0, 10, 10] }),
    );
    let coco = json!({
        "images": [], "annotations": annotations,
        "categories": [
            { "id": 62, "name": "chair", "keypoints": names, "skeleton": [] },
            { "id": 1, "name": "person", "keypoints": ["nose"], "skeleton": [] },
        ],
    });
    (coco, truth)
}

#[test]
fn lift_turns_coco_keypoints_into_3d_skeletons() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (coco, truth) = coco_fixture(40);
    let file = dir.path().join("chairs.json");
    std::fs::write(&file, coco.to_string()).unwrap();
    let out_json = dir.path().join("lifted.json");
    let out =
        inn3d(&["lift", "--model", model, "--coco", file.to_str().unwrap(), "--json", out_json.to_str().unwrap()]);
    assert!(out.status.success());
    let report = read_json(&out_json);
    let summary = &report["summary"];
    assert_eq!(summary["annotations"], 42);
    assert_eq!(summary["lifted"], 40);
    assert_eq!(summary["skipped"], 2);
    assert_eq!(summary["keypoints_given"], 40 * 10 - 8);
    let skipped = report["skipped"].as_array().unwrap();
    assert!(skipped.iter().any(|s| s["id"] == 999 && s["reason"].as_str().unwrap().contains("2 keypoint values")));
    assert!(skipped.iter().any(|s| s["id"] == 998 && s["reason"].as_str().unwrap().contains("not lifted")));
    assert_eq!(report["categories"].as_array().unwrap().len(), 1, "the person category matches nothing");
    let pck = summary["pck@0.1"].as_f64().unwrap();
    // 3D against the truth (similarity-aligned RMSE, in units of the truth's diagonal).
    let errors: Vec<f64> = report["annotations"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&truth)
        .map(|(a, t)| metrics::keypoint_rmse_aligned(&points_3d(&a["keypoints_3d"]), t))
        .collect();
    let median = metrics::median(&errors);
    eprintln!("lift: PCK@0.1 {pck:.3}, median aligned 3D RMSE {median:.4}");
    // Measured with the shipped (fine-tuned, stage 3) chair interpreter: 0.740 and 0.042; with
    // the stage-2 one it was 0.888 and 0.035 (the interpreter alone; its 2D fit is not refined).
    assert!(pck >= 0.65, "reprojection PCK@0.1 {pck:.3} on exact labels");
    assert!(median < 0.06, "median 3D error {median:.4}");
    let first = &report["annotations"][0];
    assert_eq!(first["keypoints_given"], 9, "top_left of annotation 100 was v = 0");
    assert_eq!(first["keypoints_3d"][9]["name"], "top_left", "3D keypoints in model order, all of them");

    // Names the model does not use: nothing matches until renamed.
    let renamed = coco.to_string().replace("\"seat_front_left\"", "\"front_left_seat\"");
    std::fs::write(&file, &renamed).unwrap();
    let args = ["lift", "--model", model, "--coco", file.to_str().unwrap(), "--json"];
    let out = inn3d(&[&args[..], &[out_json.to_str().unwrap(), "--category-id", "62"]].concat());
    assert!(out.status.success());
    assert_eq!(read_json(&out_json)["summary"]["keypoints_given"], 40 * 9 - 8);
    let out =
        inn3d(&[&args[..], &[out_json.to_str().unwrap(), "--rename", "front_left_seat=seat_front_left"]].concat());
    assert!(out.status.success());
    assert_eq!(read_json(&out_json)["summary"]["keypoints_given"], 40 * 10 - 8);
}

#[test]
fn retrieve_ranks_a_copy_of_the_query_first_in_both_spaces() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("gallery");
    std::fs::create_dir(&folder).unwrap();
    let samples = renders(8);
    for (i, s) in samples.iter().enumerate() {
        write_png(s, &folder.join(format!("{i:02}.png")));
    }
    std::fs::write(folder.join("notes.txt"), "not an image").unwrap();
    let query = dir.path().join("query.png");
    std::fs::copy(folder.join("05.png"), &query).unwrap();
    for by in ["viewpoint", "structure"] {
        let sheet = dir.path().join(format!("{by}.png"));
        let ranking = dir.path().join(format!("{by}.json"));
        let out = inn3d(&[
            "retrieve",
            "--model",
            model,
            "--by",
            by,
            "--query",
            query.to_str().unwrap(),
            folder.to_str().unwrap(),
            "--top",
            "5",
            "--sheet",
            sheet.to_str().unwrap(),
            "--json",
            ranking.to_str().unwrap(),
        ]);
        assert!(out.status.success());
        let rows = read_json(&ranking)["ranking"].as_array().unwrap().clone();
        assert_eq!(rows.len(), 8);
        assert!(rows[0]["file"].as_str().unwrap().ends_with("05.png"), "{by}: {}", rows[0]);
        assert_eq!(rows[0]["distance"], 0.0);
        let d: Vec<f64> = rows.iter().map(|r| r["distance"].as_f64().unwrap()).collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]), "{by}: sorted nearest first: {d:?}");
        assert!(d[1] > 0.0);
        let png = RgbImage::read(&sheet).unwrap();
        assert_eq!((png.width, png.height), (6 * 160, 168), "query + 5 results in one row of six tiles");
    }
}

#[test]
fn render_images_writes_pngs_with_their_exact_labels_as_coco_which_lift_reads() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("renders");
    let sheet = dir.path().join("sheet.png");
    let args = ["render", "--category", "chair", "--count", "6", "--seed", "90210", "--out"];
    assert!(
        inn3d(&[&args[..], &[sheet.to_str().unwrap(), "--images", images.to_str().unwrap()]].concat()).status.success()
    );
    let coco = read_json(&images.join("annotations.json"));
    assert_eq!(coco["images"].as_array().unwrap().len(), 6);
    // Keypoint-5's names, whose sides are the mirror of ours: our leg_front_right is its leg_front_left.
    assert_eq!(coco["categories"][0]["keypoints"][0], "leg_front_left");
    for (i, s) in renders(6).iter().enumerate() {
        let png = RgbImage::read(&images.join(format!("{i:04}.png"))).unwrap();
        assert_eq!(png.rgb, s.rgb, "image {i} is the render, losslessly");
        let a = &coco["annotations"][i];
        let kp: Vec<f64> = a["keypoints"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        for k in 0..10 {
            assert_eq!([kp[3 * k], kp[3 * k + 1]], [s.sample.keypoints_2d[(0, k)], s.sample.keypoints_2d[(1, k)]]);
            assert_eq!(kp[3 * k + 2], if s.visible[k] { 2.0 } else { 1.0 });
        }
        assert_eq!(points_3d_rows(&a["inn3d_truth"]["keypoints_3d"]), s.sample.keypoints_3d);
    }
    let lifted = dir.path().join("lifted.json");
    let annotations = images.join("annotations.json");
    let args = ["lift", "--model", model, "--coco", annotations.to_str().unwrap()];
    assert!(inn3d(&[&args[..], &["--json", lifted.to_str().unwrap()]].concat()).status.success());
    assert_eq!(read_json(&lifted)["summary"]["lifted"], 6);
}

fn points_3d_rows(value: &Value) -> Matrix3xX<f64> {
    let points = value.as_array().unwrap();
    Matrix3xX::from_fn(points.len(), |r, c| points[c][r].as_f64().unwrap())
}

#[test]
fn eval_rendered_compares_lifting_methods_on_the_same_estimated_heatmaps() {
    let model_dir = chair_model();
    let model = model_dir.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let json_path = dir.path().join("rendered.json");
    let also = format!("copy={model}");
    let out = inn3d(&[
        "eval",
        "rendered",
        "--model",
        model,
        "--also",
        &also,
        "--count",
        "24",
        "--json",
        json_path.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("| Zhou-perp | 24 |"));
    let e = &read_json(&json_path)["evaluation"];
    let rows = e["rows"].as_array().unwrap();
    let methods: Vec<&str> = rows.iter().map(|r| r["method"].as_str().unwrap()).collect();
    assert_eq!(
        methods,
        [
            "3D-INN",
            "3D-INN + refinement",
            "3D-INN + view hypotheses",
            "copy",
            "Zhou-perp",
            "interpreter for labels on true keypoints"
        ]
    );
    let same = |k: &str| rows[0][k] == rows[3][k];
    assert!(
        ["pck", "rmse_3d_median", "azimuth_error_median_deg"].iter().all(|k| same(k)),
        "a copy of the model scores the same"
    );
    let pck = e["estimator_pck"].as_f64().unwrap();
    assert!((0.2..=1.0).contains(&pck), "estimator PCK {pck}");
    assert_ne!(rows[0]["pck"], rows[1]["pck"], "the refinement row refines");
    let oracle = &rows[5];
    // Measured on 300 renders: 0.793 (the interpreter for labels of stage 3 on Keypoint-5 labels;
    // the fine-tuned image-path interpreter: 0.681).
    assert!(oracle["pck"].as_f64().unwrap() >= 0.5, "the interpreter on exact keypoints reprojects close: {oracle}");
    assert!(oracle["azimuth_accuracy_30"].as_f64().unwrap() >= 90.0, "{oracle}");
    let confusion = e["azimuth_confusion"].as_array().unwrap();
    let counted: u64 = confusion[0]["counts"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(counted, rows[0]["answered"].as_u64().unwrap(), "every answer of the 3D-INN row is in its confusion");
    for plot in ["rendered_recall.png", "rendered_azimuth.png", "rendered_confusion.png"] {
        assert!(RgbImage::read(&dir.path().join(plot)).unwrap().width > 100, "{plot}");
    }
}

#[test]
fn detect_writes_the_boxes_and_predict_detect_says_when_there_is_no_object_of_its_category() {
    let dir = tempfile::tempdir().unwrap();
    let photo = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/backbone/coffee_224.png");
    let detector = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/detector");
    let json = dir.path().join("detections.json");
    let (photo_s, detector_s, json_s) = (photo.to_str().unwrap(), detector.to_str().unwrap(), json.to_str().unwrap());
    // The 224-pixel fixture's cup scores 0.35 in the detector's 320 input, under the default 0.4.
    let out =
        inn3d(&["detect", photo_s, "--detector", detector_s, "--class", "cup", "--score", "0.3", "--json", json_s]);
    assert!(out.status.success());
    let report = read_json(&json);
    let found = report["images"][0]["detections"].as_array().unwrap();
    assert!(!found.is_empty() && found.iter().all(|d| d["class"] == "cup"), "{report}");
    let [x, y, w, h] = [0, 1, 2, 3].map(|i| found[0]["box_xywh"][i].as_f64().unwrap());
    assert!(x >= -1.0 && y >= -1.0 && x + w <= 225.0 && y + h <= 225.0 && w > 50.0, "{report}");

    // A coffee cup holds no chair: predict --detect fails and says why.
    let model = chair_model();
    let out_dir = dir.path().join("pred");
    let out = inn3d(&[
        "predict",
        "--model",
        model.to_str().unwrap(),
        photo_s,
        "--detect",
        "--detector",
        detector_s,
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("found no chair"), "{stderr}");
}
