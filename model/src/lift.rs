//! Lifting 2D keypoint labels in COCO keypoint format to 3D (`inn3d lift`): how a user brings
//! annotations of their own data set to the 3D interpreter. Per annotation the labelled points
//! are placed in the crop the model expects, drawn as the heatmaps the interpreter was trained on
//! (paper, Training Strategy: stage 2 trains on rendered heatmaps), and lifted to
//! `S = {alpha, R, T, 1/f}`; the skeleton's reprojection is scored against the labels.
//!
//! COCO keypoint format: a category lists its `keypoints` names; an annotation holds
//! `keypoints` as `x, y, v` triples in that order (v = 0: not labelled, 1: labelled but hidden,
//! 2: visible) and `bbox` as `[x, y, w, h]`. Names are matched to the model's by
//! `model.json`'s `keypoint_naming.coco_names`, after the caller's renames.

use std::collections::BTreeMap;

use nalgebra::Matrix2xX;
use serde::Serialize;

use crate::coco::{CocoAnnotation, CocoCategory, CocoFile};
use crate::crop::CropWindow;
use crate::error::{ModelError, Result};
use crate::image_objects::{SkeletonReport, box_from_corner, box_to_corner, keypoint_box, mean_distance};
use crate::metrics;
use crate::predict::Interpreter;

/// How lifting is set up.
#[derive(Debug, Clone)]
pub struct LiftOptions {
    /// Box margin (the box is grown by it before the window takes the plane's aspect). `None`:
    /// the margin that makes a box tight around the keypoints cover the plane like the training
    /// objects (`image_objects::tight_box_margin`).
    pub margin: Option<f64>,
    /// COCO name → model name, applied before matching.
    pub renames: BTreeMap<String, String>,
    /// Lift only this COCO category (default: every category whose names match the model's).
    pub category_id: Option<i64>,
    /// Fewest labelled keypoints the model knows for an annotation to be lifted.
    pub min_keypoints: usize,
    /// Annotations per interpreter run.
    pub batch: usize,
}

impl Default for LiftOptions {
    fn default() -> Self {
        LiftOptions { margin: None, renames: BTreeMap::new(), category_id: None, min_keypoints: 3, batch: 64 }
    }
}

/// How one COCO category's keypoints map to the model's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategoryMatch {
    pub id: i64,
    pub name: String,
    /// Per model keypoint, the index of its COCO keypoint.
    #[serde(skip)]
    pub coco_index: Vec<Option<usize>>,
    /// Model keypoint name → COCO keypoint name, for those matched.
    pub matched: BTreeMap<String, String>,
    /// COCO keypoints the model has no counterpart for (ignored).
    pub unmatched: Vec<String>,
}

/// Matches `category`'s keypoint names (renamed by `renames`) to the model's `coco_names`.
pub fn match_category(
    category: &CocoCategory,
    model_names: &[String],
    coco_names: &[String],
    renames: &BTreeMap<String, String>,
) -> CategoryMatch {
    let renamed: Vec<&str> =
        category.keypoints.iter().map(|n| renames.get(n).map(String::as_str).unwrap_or(n.as_str())).collect();
    let coco_index: Vec<Option<usize>> =
        coco_names.iter().map(|want| renamed.iter().position(|n| *n == want.as_str())).collect();
    let matched = model_names
        .iter()
        .zip(&coco_index)
        .filter_map(|(m, j)| j.map(|j| (m.clone(), category.keypoints[j].clone())))
        .collect();
    let unmatched =
        (0..renamed.len()).filter(|j| !coco_index.contains(&Some(*j))).map(|j| category.keypoints[j].clone()).collect();
    CategoryMatch { id: category.id, name: category.name.clone(), coco_index, matched, unmatched }
}

/// One lifted annotation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiftedAnnotation {
    pub id: i64,
    pub image_id: i64,
    pub category_id: i64,
    /// The box PCK is measured against, `[x, y, w, h]` (the annotation's, or the labels' extent).
    pub bbox: [f64; 4],
    pub crop_window: [f64; 4],
    /// Labelled keypoints the model knows.
    pub keypoints_given: usize,
    /// Mean image distance between the labels and the reprojected skeleton (pixels).
    pub reprojection_error_px: f64,
    /// Fraction of the labels within 0.1 · max(bbox w, h) of the reprojection.
    pub pck: f64,
    #[serde(flatten)]
    pub skeleton: SkeletonReport,
}

/// An annotation that was not lifted, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    pub id: i64,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiftSummary {
    pub annotations: usize,
    pub lifted: usize,
    pub skipped: usize,
    pub keypoints_given: usize,
    /// Pooled over every label of every lifted annotation.
    #[serde(rename = "pck@0.1")]
    pub pck: f64,
    pub mean_reprojection_error_px: f64,
    pub margin: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiftReport {
    pub model_category: String,
    pub categories: Vec<CategoryMatch>,
    pub summary: LiftSummary,
    pub annotations: Vec<LiftedAnnotation>,
    pub skipped: Vec<Skipped>,
}

/// An annotation ready for the interpreter.
struct Prepared {
    annotation: usize,
    bbox: [f64; 4],
    window: CropWindow,
    labels: Matrix2xX<f64>,
    present: Vec<bool>,
}

/// Lifts every annotation of `coco` whose category matches the model.
pub fn lift_coco(interpreter: &mut Interpreter, coco: &CocoFile, options: &LiftOptions) -> Result<LiftReport> {
    let model = &interpreter.model;
    let coco_names = model.coco_names();
    let categories: Vec<CategoryMatch> = coco
        .categories
        .iter()
        .filter(|c| options.category_id.is_none_or(|id| id == c.id))
        .map(|c| match_category(c, &model.keypoint_names, &coco_names, &options.renames))
        .filter(|m| m.matched.len() >= options.min_keypoints)
        .collect();
    if categories.is_empty() {
        return Err(ModelError::InvalidInput(format!(
            "no COCO category names {} or more of the {} model's keypoints {:?} (rename yours with --rename COCO=MODEL)",
            options.min_keypoints, model.category, coco_names
        )));
    }
    let margin = match options.margin {
        Some(m) => m,
        None => crate::image_objects::tight_box_margin(&interpreter.skeleton, 400)?,
    };
    let plane = model.plane_size();
    let (mut prepared, mut skipped) = (Vec::new(), Vec::new());
    for (a, annotation) in coco.annotations.iter().enumerate() {
        let Some(category) = categories.iter().find(|c| c.id == annotation.category_id) else {
            skipped
                .push(Skipped { id: annotation.id, reason: format!("category {} not lifted", annotation.category_id) });
            continue;
        };
        let coco_category = coco.categories.iter().find(|c| c.id == category.id).expect("matched from the list");
        match prepare(a, annotation, coco_category, category, margin, plane, options.min_keypoints) {
            Ok(p) => prepared.push(p),
            Err(reason) => skipped.push(Skipped { id: annotation.id, reason }),
        }
    }
    let mut lifted = Vec::with_capacity(prepared.len());
    for chunk in prepared.chunks(options.batch.max(1)) {
        let mut heatmaps = Vec::new();
        for p in chunk {
            heatmaps.extend(interpreter.heatmaps_for(&p.window.image_to_plane(&p.labels), &p.present));
        }
        for (p, result) in chunk.iter().zip(interpreter.lift(&heatmaps, chunk.len())?) {
            let annotation = &coco.annotations[p.annotation];
            match result {
                Ok(prediction) => {
                    let reprojected = p.window.plane_to_image(&prediction.projected);
                    let size = [p.bbox[2], p.bbox[3]];
                    lifted.push(LiftedAnnotation {
                        id: annotation.id,
                        image_id: annotation.image_id,
                        category_id: annotation.category_id,
                        bbox: p.bbox,
                        crop_window: box_to_corner(&p.window.region),
                        keypoints_given: p.present.iter().filter(|v| **v).count(),
                        reprojection_error_px: mean_distance(&p.labels, &reprojected, Some(&p.present)),
                        pck: metrics::pck(&reprojected, &p.labels, &p.present, size, 0.1),
                        skeleton: SkeletonReport::new(&interpreter.skeleton, &prediction, &reprojected),
                    });
                }
                Err(e) => skipped.push(Skipped { id: annotation.id, reason: e.to_string() }),
            }
        }
    }
    let given: usize = lifted.iter().map(|l| l.keypoints_given).sum();
    let weighted = |f: fn(&LiftedAnnotation) -> f64| {
        lifted.iter().map(|l| f(l) * l.keypoints_given as f64).sum::<f64>() / given.max(1) as f64
    };
    let summary = LiftSummary {
        annotations: coco.annotations.len(),
        lifted: lifted.len(),
        skipped: skipped.len(),
        keypoints_given: given,
        pck: weighted(|l| l.pck),
        mean_reprojection_error_px: weighted(|l| l.reprojection_error_px),
        margin,
    };
    Ok(LiftReport {
        model_category: interpreter.model.category.clone(),
        categories,
        summary,
        annotations: lifted,
        skipped,
    })
}

/// Reads one annotation's labels in model order and its crop window; the reason when it cannot be lifted.
fn prepare(
    index: usize,
    annotation: &CocoAnnotation,
    coco_category: &CocoCategory,
    category: &CategoryMatch,
    margin: f64,
    plane: [usize; 2],
    min_keypoints: usize,
) -> std::result::Result<Prepared, String> {
    let triples = &annotation.keypoints;
    if triples.len() != 3 * coco_category.keypoints.len() {
        return Err(format!(
            "{} keypoint values, expected 3 x {} for category {}",
            triples.len(),
            coco_category.keypoints.len(),
            category.id
        ));
    }
    let k = category.coco_index.len();
    let mut labels = Matrix2xX::zeros(k);
    let mut present = vec![false; k];
    for (i, j) in category.coco_index.iter().enumerate() {
        if let Some(j) = *j {
            let (x, y, v) = (triples[3 * j], triples[3 * j + 1], triples[3 * j + 2]);
            if v > 0.0 && x.is_finite() && y.is_finite() {
                labels[(0, i)] = x;
                labels[(1, i)] = y;
                present[i] = true;
            }
        }
    }
    let given = present.iter().filter(|v| **v).count();
    if given < min_keypoints {
        return Err(format!("{given} labelled keypoints the model knows, fewer than {min_keypoints}"));
    }
    let bbox = match annotation.bbox {
        Some(b) if b.iter().all(|v| v.is_finite()) && b[2] > 0.0 && b[3] > 0.0 => box_from_corner(b),
        _ => keypoint_box(&labels, &present).expect("at least min_keypoints labels"),
    };
    // Lifting needs no image: the window only has to lie in a plane as large as the box.
    let extent = [(bbox.cx + bbox.width).max(1.0) as usize + 1, (bbox.cy + bbox.height).max(1.0) as usize + 1];
    let window = CropWindow::new(bbox, margin, plane, extent).map_err(|e| e.to_string())?;
    Ok(Prepared { annotation: index, bbox: box_to_corner(&bbox), window, labels, present })
}
