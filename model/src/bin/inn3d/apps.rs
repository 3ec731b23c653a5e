//! The image applications: `predict` (one image), `detect` and `lift` (2D labels to 3D); `retrieve` is in `retrieve.rs`.

use anyhow::{Context, Result, bail};
use clap::Args;
use inn3d_model::coco::CocoFile;
use inn3d_model::detect::{self, DetectOptions, Detector};
use inn3d_model::draw;
use inn3d_model::hypotheses::Hypotheses;
use inn3d_model::image_objects::{self, ObjectReport, RgbImage};
use inn3d_model::infer::Backend;
use inn3d_model::lift::{self, BoxRule, LiftOptions};
use inn3d_model::lifter::Lifter;
use inn3d_model::predict::{Inference, Interpreter, Predictor};
use inn3d_model::refine::Refinement;
use std::path::{Path, PathBuf};

use super::args::{EstimatorArgs, RefineArgs, command_line, parse_box, parse_rename, progress};

#[derive(Args)]
pub struct PredictCommand {
    /// Model directory (models/<category>) with a keypoint estimator.
    #[arg(long)]
    model: PathBuf,
    /// PNG or JPEG.
    image: PathBuf,
    /// Object box X,Y,W,H in image pixels (top-left corner); repeat for several objects
    /// (default: the whole image is one object's crop).
    #[arg(long, value_parser = parse_box)]
    bbox: Vec<[f64; 4]>,
    /// Grow each box by this factor (default: 1 for the whole image; for given boxes, the margin
    /// that makes a box tight around the object frame it like the training crops).
    #[arg(long)]
    margin: Option<f64>,
    /// Output directory.
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Inference backend: ort, tract or auto.
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// Average the estimator's heatmaps with those of the mirrored crop (twice its time).
    #[arg(long)]
    mirror_averaging: bool,
    #[command(flatten)]
    estimator: EstimatorArgs,
    /// Refine each object's parameters after the interpreter: a few Levenberg–Marquardt steps
    /// fitting its projection to the decoded keypoints, weighted by their scores.
    #[arg(long)]
    refine: bool,
    /// Several view hypotheses per object (the azimuth turned by 90°, 180°, 270° and mirrored),
    /// each fitted to the heatmaps; the best supported is kept (`inn3d_model::hypotheses`).
    #[arg(long)]
    view_hypotheses: bool,
    /// Find the objects with the COCO detector first (instead of --bbox): every detection of the
    /// model's category (chair; couch for the sofa, dining table for the table) is lifted.
    #[arg(long, conflicts_with = "bbox")]
    detect: bool,
    /// The detector's model directory (`scripts/import-detector`).
    #[arg(long, default_value = "models/detector")]
    detector: PathBuf,
    /// Detections scoring below this are ignored.
    #[arg(long, default_value_t = DetectOptions::default().score_threshold)]
    detect_score: f64,
}

impl PredictCommand {
    pub fn run(self) -> Result<()> {
        let PredictCommand {
            model,
            image,
            bbox,
            margin,
            out,
            backend,
            mirror_averaging,
            estimator,
            refine,
            view_hypotheses,
            detect,
            detector,
            detect_score,
        } = self;
        let refinement = refine.then(Refinement::default);
        let boxes = match detect {
            true => Boxes::Detected { detector, score_threshold: detect_score },
            false => Boxes::Given(bbox),
        };
        let view_hypotheses = view_hypotheses.then(Hypotheses::default);
        let inference =
            Inference { backend, int8_estimator: estimator.mode(), mirror_averaging, refinement, view_hypotheses };
        predict_image(&model, &image, boxes, margin, &out, inference)
    }
}

#[derive(Args)]
pub struct LiftCommand {
    /// Model directory (models/<category>); only its interpreter for labels is used.
    #[arg(long)]
    model: PathBuf,
    /// COCO keypoint annotations (categories with `keypoints` names, annotations with x,y,v triples and bbox).
    #[arg(long)]
    coco: PathBuf,
    /// Output JSON: per annotation 3D keypoints, parameters, reprojection error; a summary.
    #[arg(long)]
    json: PathBuf,
    /// Map a COCO keypoint name to a model name, COCO=MODEL (repeatable).
    #[arg(long, value_parser = parse_rename)]
    rename: Vec<(String, String)>,
    /// Lift only this COCO category id.
    #[arg(long)]
    category_id: Option<i64>,
    /// What the annotations' boxes are: `tight` (a detector's box around the object, COCO's
    /// convention: grown by the tight-box margin), `loose` (hand-drawn with room around the
    /// object, as Keypoint-5's), `keypoints` (ignore the box: the labels' own tight box).
    #[arg(long = "box", default_value = "tight")]
    box_rule: BoxRule,
    /// Grow each box by this factor instead of the box rule's margin.
    #[arg(long)]
    margin: Option<f64>,
    /// Report the interpreter's skeletons as they are, without the refinement after it (the
    /// summary's rows give both either way).
    #[arg(long)]
    no_refine: bool,
    #[command(flatten)]
    refinement: RefineArgs,
    /// Also write a figure of the first --sheet-count lifted annotations: labels and
    /// reprojection, then the 3D skeleton from two other viewpoints (depth flips show there).
    #[arg(long)]
    sheet: Option<PathBuf>,
    #[arg(long, default_value_t = 12)]
    sheet_count: usize,
    #[arg(long, default_value = "auto")]
    backend: Backend,
}

impl LiftCommand {
    pub fn run(self) -> Result<()> {
        let LiftCommand {
            model,
            coco,
            json,
            rename,
            category_id,
            box_rule,
            margin,
            no_refine,
            refinement,
            sheet,
            sheet_count,
            backend,
        } = self;
        let mut interpreter = Interpreter::load_for_labels(&model, backend, 0)?;
        let text = std::fs::read_to_string(&coco).with_context(|| format!("reading {}", coco.display()))?;
        let file = CocoFile::parse(&text, &coco.display().to_string())?;
        let options = LiftOptions {
            box_rule,
            margin,
            refinement: (!no_refine).then(|| refinement.refinement()),
            renames: rename.into_iter().collect(),
            category_id,
            ..LiftOptions::default()
        };
        let placement = lift::place(&interpreter.model, &interpreter.skeleton, &file, &options)?;
        let report = lift::lift_placed(&mut interpreter, &file, &placement, &options)?;
        for c in &report.categories {
            println!(
                "category {} {:?}: {} of {} keypoints matched{}",
                c.id,
                c.name,
                c.matched.len(),
                interpreter.skeleton.num_keypoints(),
                if c.unmatched.is_empty() { String::new() } else { format!(", ignored {:?}", c.unmatched) }
            );
        }
        let s = &report.summary;
        println!(
            "lifted {} of {} annotations ({} skipped), {} labelled keypoints: PCK@0.1 of the reprojected skeleton {:.1} %, mean reprojection error {:.2} px (box {}, margin {:.3}{})",
            s.lifted,
            s.annotations,
            s.skipped,
            s.keypoints_given,
            100.0 * s.pck,
            s.mean_reprojection_error_px,
            s.box_rule.as_str(),
            s.margin,
            if s.refined { ", refined" } else { "" }
        );
        println!(
            "| method | answered | reprojected PCK@0.1 % | mean reprojection error px | azimuth within 30° of the interpreter's % | median azimuth difference ° | seen from above % |\n|---|---|---|---|---|---|---|"
        );
        for m in &s.methods {
            println!(
                "| {} | {} | {:.1} | {:.2} | {:.1} | {:.1} | {:.1} |",
                m.method,
                m.answered,
                100.0 * m.pck,
                m.mean_reprojection_error_px,
                100.0 * m.azimuth_within_30_of_interpreter,
                m.azimuth_vs_interpreter_median_deg,
                100.0 * m.from_above
            );
        }
        for k in report.skipped.iter().take(5) {
            println!("  skipped annotation {}: {}", k.id, k.reason);
        }
        if let Some(path) = &sheet {
            let figure = lift::sheet(&report, &placement, &interpreter.skeleton, &file, sheet_count)?;
            inn3d_model::draw::save_png(&figure, path)?;
        }
        let mut value = serde_json::to_value(&report)?;
        value["command"] = serde_json::Value::String(command_line());
        std::fs::write(&json, serde_json::to_string_pretty(&value)?)
            .with_context(|| format!("writing {}", json.display()))?;
        Ok(())
    }
}

/// `inn3d predict`: one image, its boxes, three files out.
#[derive(Args)]
pub struct DetectCommand {
    /// PNG or JPEG images, or folders of them.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// The detector's model directory (`scripts/import-detector`).
    #[arg(long, default_value = "models/detector")]
    detector: PathBuf,
    /// Only these COCO classes (repeatable; default: the five our models lift: chair, couch,
    /// bed, dining table, car).
    #[arg(long = "class")]
    classes: Vec<String>,
    #[arg(long, default_value_t = DetectOptions::default().score_threshold)]
    score: f64,
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// The detections of every image, as JSON (boxes X,Y,W,H from the top-left corner, pixels).
    #[arg(long)]
    json: PathBuf,
}

impl DetectCommand {
    pub fn run(self) -> Result<()> {
        let DetectCommand { images, detector, classes, score, backend, json } = self;
        let classes = match classes.is_empty() {
            true => detect::LIFTED_CLASSES.map(String::from).to_vec(),
            false => classes,
        };
        let mut detector = Detector::open(&detector, backend, 0)?;
        let options = DetectOptions { score_threshold: score, classes, ..DetectOptions::default() };
        let files = image_files(&images)?;
        let bar = progress(files.len() as u64, "detect");
        let mut reports = Vec::new();
        for file in &files {
            let picture = RgbImage::read(file)?;
            let found = detector.detect(&picture.view()?, &options)?;
            bar.inc(1);
            reports.push(serde_json::json!({
                "image": file, "width": picture.width, "height": picture.height,
                "detections": found.iter().map(detection_json).collect::<Vec<_>>(),
            }));
        }
        bar.finish_and_clear();
        let found: usize = reports.iter().map(|r| r["detections"].as_array().map_or(0, Vec::len)).sum();
        println!("{found} detections in {} images -> {}", files.len(), json.display());
        let report = serde_json::json!({
            "command": command_line(), "backend": detector.backend(), "network": detector.spec().network,
            "options": { "score_threshold": options.score_threshold, "iou_threshold": options.iou_threshold, "classes": options.classes },
            "images": reports,
        });
        std::fs::write(&json, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", json.display()))?;
        Ok(())
    }
}

/// The images named, and those in the folders named (PNG and JPEG, in name order).
fn image_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for path in paths {
        match path.is_dir() {
            true => files.extend(image_objects::image_files(path)?),
            false => files.push(path.clone()),
        }
    }
    Ok(files)
}

fn detection_json(d: &detect::Detection) -> serde_json::Value {
    let b = d.bbox;
    serde_json::json!({
        "class": d.class, "score": d.score,
        "box_xywh": [b.cx - b.width / 2.0, b.cy - b.height / 2.0, b.width, b.height],
    })
}

/// Where `predict`'s objects are.
enum Boxes {
    /// X,Y,W,H boxes from the command line (none: the whole image).
    Given(Vec<[f64; 4]>),
    /// The COCO detector's boxes of the model's category.
    Detected { detector: PathBuf, score_threshold: f64 },
}

fn predict_image(
    model: &Path,
    image: &Path,
    boxes: Boxes,
    margin: Option<f64>,
    out: &Path,
    inference: Inference,
) -> Result<()> {
    let backend = inference.backend;
    let predictor = Predictor::open(model, inference, 0)?;
    let picture = RgbImage::read(image)?;
    let (boxes, detections): (Vec<_>, _) = match boxes {
        Boxes::Given(b) => (b.iter().map(|b| image_objects::box_from_corner(*b)).collect(), None),
        Boxes::Detected { detector, score_threshold } => {
            let category = predictor.skeleton().category.clone();
            let classes: Vec<String> = detect::coco_classes(&category).iter().map(|c| c.to_string()).collect();
            if classes.is_empty() {
                bail!("the COCO detector has no class for a {category} model");
            }
            let mut detector = Detector::open(&detector, backend, 0)?;
            let options = DetectOptions { score_threshold, classes: classes.clone(), ..DetectOptions::default() };
            let found = detector.detect(&picture.view()?, &options)?;
            for d in &found {
                let b = d.bbox;
                println!(
                    "detected {} {:.2} at x {:.0}..{:.0}, y {:.0}..{:.0}",
                    d.class,
                    d.score,
                    b.cx - b.width / 2.0,
                    b.cx + b.width / 2.0,
                    b.cy - b.height / 2.0,
                    b.cy + b.height / 2.0
                );
            }
            if found.is_empty() {
                bail!(
                    "the detector found no {} in {} (score ≥ {score_threshold})",
                    classes.join(" or "),
                    image.display()
                );
            }
            (found.iter().map(|d| d.bbox).collect(), Some(found))
        }
    };
    let mut lifter = Lifter::new(predictor);
    let (picture, margin, results) = image_objects::predict_picture(&mut lifter, picture, &boxes, margin)?;
    let predictor = lifter.predictor();
    let skeleton = predictor.skeleton().clone();
    let (mut objects, mut reports) = (Vec::new(), Vec::new());
    for (i, result) in results.into_iter().enumerate() {
        match result {
            Ok(o) => {
                let r = ObjectReport::new(&skeleton, &o);
                println!(
                    "object {i}: confidence {:.2}, azimuth {:.1}°, camera {:.1}° above the horizon, reprojection error {:.1} px",
                    r.confidence,
                    r.skeleton.pose.azimuth_deg,
                    r.skeleton.pose.above_horizon_deg,
                    r.reprojection_error_px
                );
                reports.push(serde_json::to_value(&r)?);
                objects.push(o);
            }
            Err(e) => {
                println!("object {i}: skipped: {e}");
                reports.push(serde_json::json!({ "error": e.to_string() }));
            }
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stem = image.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    let overlay = out.join(format!("{stem}_overlay.png"));
    draw::save_png(&draw::prediction_overlay(&picture, &objects, &skeleton.edges)?, &overlay)?;
    let views: Vec<_> = objects.iter().map(|o| (&o.prediction.shape, o.prediction.params.angles)).collect();
    let view_png = out.join(format!("{stem}_3d.png"));
    draw::save_png(&draw::skeleton_views(&views, &skeleton.edges)?, &view_png)?;
    let json = out.join(format!("{stem}.json"));
    let report = serde_json::json!({
        "command": command_line(), "image": image, "width": picture.width, "height": picture.height,
        "model": model, "category": skeleton.category, "backend": predictor.backend(),
        "estimator_graph": predictor.estimator_graph(),
        "estimator_graph_reason": predictor.estimator_choice().reason.to_string(), "margin": margin,
        "units": "2D: image pixels; 3D: object frame (y up, z front, x the object's left), model units; T and 1/f: input-plane pixels",
        "edges": skeleton.edges, "objects": reports,
        "detections": detections.map(|found| found.iter().map(detection_json).collect::<Vec<_>>()),
    });
    std::fs::write(&json, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("-> {}, {}, {}", overlay.display(), view_png.display(), json.display());
    if objects.is_empty() {
        bail!("no object of {} could be predicted", image.display());
    }
    Ok(())
}
