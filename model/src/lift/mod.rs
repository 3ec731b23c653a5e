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

use crate::baseline::{self, BaselineConfig};
use crate::camera::{Angles, above_horizon, angle_distance};
use crate::coco::{CocoCategory, CocoFile};
use crate::error::{ModelError, Result};
use crate::image_objects::{SkeletonReport, box_to_corner, mean_distance};
use crate::metrics;
use crate::predict::Interpreter;
use crate::refine::Refinement;
use crate::skeleton::Skeleton;

mod placement;

pub use placement::{MAX_PIXEL, Placement, Prepared, Unliftable, place};

/// What a given box is, and so how the crop window is made from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoxRule {
    /// A detector's box, tight around the object: grown by the tight-box margin
    /// (`image_objects::tight_box_margin`) so the object covers the crop like a training one.
    Tight,
    /// A hand-drawn object box with room around the object (Keypoint-5's: the keypoints' box
    /// spans a median 85 % of it along the side that decides the crop): grown by
    /// [`LOOSE_BOX_MARGIN`].
    Loose,
    /// Ignore the given box: the labels' own tight box, grown by the tight-box margin (the
    /// crop a perfect detector would give; uses the labels, so it is an upper bound).
    Keypoints,
}

/// Margin for [`BoxRule::Loose`]: the chair's tight-box margin (1.48) times the median, over the
/// Keypoint-5 chair train labels, of how much of the hand-drawn box the keypoints' box spans
/// along the side that decides the crop (0.851; 0.849 on val): the crop that the tight rule
/// makes from the keypoints, made from the hand-drawn box.
pub const LOOSE_BOX_MARGIN: f64 = 1.26;

impl BoxRule {
    pub fn as_str(self) -> &'static str {
        match self {
            BoxRule::Tight => "tight",
            BoxRule::Loose => "loose",
            BoxRule::Keypoints => "keypoints",
        }
    }
}

impl std::str::FromStr for BoxRule {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<BoxRule> {
        [BoxRule::Tight, BoxRule::Loose, BoxRule::Keypoints]
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| ModelError::InvalidInput(format!("box rule {s:?}: expected tight, loose or keypoints")))
    }
}

/// How lifting is set up.
#[derive(Debug, Clone)]
pub struct LiftOptions {
    /// What the annotations' boxes are (how the crop window is made).
    pub box_rule: BoxRule,
    /// Box margin (the box is grown by it before the window takes the plane's aspect), in place
    /// of the box rule's.
    pub margin: Option<f64>,
    /// The refinement after the interpreter (`None`: the interpreter's answer as it is). The
    /// report's rows give both either way.
    pub refinement: Option<Refinement>,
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
        LiftOptions {
            box_rule: BoxRule::Tight,
            margin: None,
            refinement: Some(Refinement::default()),
            renames: BTreeMap::new(),
            category_id: None,
            min_keypoints: 3,
            batch: 64,
        }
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
    pub box_rule: BoxRule,
    pub margin: f64,
    /// Whether the annotations' skeletons are refined after the interpreter.
    pub refined: bool,
    /// Every method on the same annotations: the interpreter, the interpreter + refinement,
    /// Zhou-perp (optimisation alone).
    pub methods: Vec<MethodRow>,
}

/// One lifting method over every lifted annotation (pooled over their labels).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodRow {
    pub method: String,
    /// Annotations it gave an answer for.
    pub answered: usize,
    #[serde(rename = "pck@0.1")]
    pub pck: f64,
    pub mean_reprojection_error_px: f64,
    /// Fraction of its answers within 30° of the interpreter's azimuth, and the median
    /// difference: whether it keeps the viewpoint the network chose.
    pub azimuth_within_30_of_interpreter: f64,
    pub azimuth_vs_interpreter_median_deg: f64,
    /// Fraction of its answers that see the object from above the horizon (as people
    /// photograph furniture; a depth flip of a view from above is a view from below).
    pub from_above: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiftReport {
    pub model_category: String,
    pub categories: Vec<CategoryMatch>,
    pub summary: LiftSummary,
    pub annotations: Vec<LiftedAnnotation>,
    pub skipped: Vec<Skipped>,
}

/// A figure of the first `count` lifted annotations of `report` ([`crate::draw::lift_sheet`]):
/// labels and reprojection, then the 3D skeleton from two other viewpoints. `placement` is the
/// one `report` was lifted from ([`lift_placed`]).
pub fn sheet(
    report: &LiftReport,
    placement: &Placement,
    skeleton: &Skeleton,
    coco: &CocoFile,
    count: usize,
) -> Result<tiny_skia::Pixmap> {
    let mut rows = Vec::new();
    for lifted in report.annotations.iter().take(count) {
        let Some(p) = placement.placed.iter().find(|p| coco.annotations[p.annotation].id == lifted.id) else {
            continue;
        };
        let s = &lifted.skeleton;
        let shape = nalgebra::Matrix3xX::from_fn(s.keypoints_3d.len(), |r, c| {
            let q = &s.keypoints_3d[c];
            [q.x, q.y, q.z][r]
        });
        let reprojected =
            Matrix2xX::from_fn(s.reprojected_2d.len(), |r, c| [s.reprojected_2d[c].x, s.reprojected_2d[c].y][r]);
        let seen = crate::camera::Angles {
            elevation: s.pose.elevation_deg.to_radians(),
            azimuth: s.pose.azimuth_deg.to_radians(),
            roll: s.pose.roll_deg.to_radians(),
        };
        rows.push((p, shape, reprojected, seen));
    }
    let views: Vec<crate::draw::LiftedView<'_>> = rows
        .iter()
        .map(|(p, shape, reprojected, seen)| crate::draw::LiftedView {
            labels: &p.labels,
            present: &p.present,
            reprojected,
            shape,
            seen: *seen,
        })
        .collect();
    crate::draw::lift_sheet(&views, &skeleton.edges, 3)
}

/// Lifts every annotation of `coco` whose category matches the model.
pub fn lift_coco(interpreter: &mut Interpreter, coco: &CocoFile, options: &LiftOptions) -> Result<LiftReport> {
    let placement = place(&interpreter.model, &interpreter.skeleton, coco, options)?;
    lift_placed(interpreter, coco, &placement, options)
}

/// Lifts the annotations of `coco` that [`place`] placed (`placement`).
pub fn lift_placed(
    interpreter: &mut Interpreter,
    coco: &CocoFile,
    placement: &Placement,
    options: &LiftOptions,
) -> Result<LiftReport> {
    let (prepared, margin, mut skipped) = (&placement.placed, placement.margin, placement.skipped.clone());
    let mut lifted = Vec::with_capacity(prepared.len());
    let mut methods = [Method::new("interpreter"), Method::new("interpreter + refinement"), Method::new("Zhou-perp")];
    let refinement = options.refinement.unwrap_or_default();
    let baseline_cfg = BaselineConfig::for_heatmaps();
    for chunk in prepared.chunks(options.batch.max(1)) {
        let plane: Vec<Matrix2xX<f64>> = chunk.iter().map(Prepared::plane_labels).collect();
        let mut heatmaps = Vec::new();
        for (p, labels) in chunk.iter().zip(&plane) {
            heatmaps.extend(interpreter.heatmaps_for(labels, &p.present));
        }
        for ((p, plane_labels), result) in chunk.iter().zip(&plane).zip(interpreter.lift(&heatmaps, chunk.len())?) {
            let annotation = &coco.annotations[p.annotation];
            let network = match result {
                Ok(prediction) => prediction,
                Err(e) => {
                    skipped.push(Skipped { id: annotation.id, reason: e.to_string() });
                    continue;
                }
            };
            let weights: Vec<f32> = p.present.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
            let refined = interpreter.refined(&network, &refinement, plane_labels, &weights).ok();
            let seen = network.params.angles;
            methods[0].add(p, &p.window.plane_to_image(&network.projected), seen, seen);
            if let Some(r) = &refined {
                methods[1].add(p, &p.window.plane_to_image(&r.projected), r.params.angles, seen);
            }
            if let Some((projected, angles)) = zhou_perp(interpreter, plane_labels, &p.present, &baseline_cfg) {
                methods[2].add(p, &p.window.plane_to_image(&projected), angles, seen);
            }
            let prediction = match (&options.refinement, refined) {
                (Some(_), Some(r)) => r,
                _ => network,
            };
            let reprojected = p.window.plane_to_image(&prediction.projected);
            lifted.push(LiftedAnnotation {
                id: annotation.id,
                image_id: annotation.image_id,
                category_id: annotation.category_id,
                bbox: p.bbox,
                crop_window: box_to_corner(&p.window.region),
                keypoints_given: p.given(),
                reprojection_error_px: mean_distance(&p.labels, &reprojected, Some(&p.present)),
                pck: p.pck(&reprojected),
                skeleton: SkeletonReport::new(&interpreter.skeleton, &prediction, &reprojected),
            });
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
        box_rule: options.box_rule,
        margin,
        refined: options.refinement.is_some(),
        methods: methods.into_iter().map(Method::row).collect(),
    };
    Ok(LiftReport {
        model_category: interpreter.model.category.clone(),
        categories: placement.categories.clone(),
        summary,
        annotations: lifted,
        skipped,
    })
}

/// A method's running totals, weighted by labels.
struct Method {
    name: &'static str,
    answered: usize,
    labels: usize,
    pck: f64,
    error: f64,
    /// Per answer, its azimuth's distance to the interpreter's (degrees).
    azimuth_offsets: Vec<f64>,
    from_above: usize,
}

impl Method {
    fn new(name: &'static str) -> Method {
        Method { name, answered: 0, labels: 0, pck: 0.0, error: 0.0, azimuth_offsets: Vec::new(), from_above: 0 }
    }

    /// One answer: its reprojection (image pixels), its viewpoint and the interpreter's.
    fn add(&mut self, p: &Prepared, reprojected: &Matrix2xX<f64>, seen: Angles, interpreter: Angles) {
        let n = p.given();
        self.answered += 1;
        self.labels += n;
        self.pck += p.pck(reprojected) * n as f64;
        self.error += mean_distance(&p.labels, reprojected, Some(&p.present)) * n as f64;
        self.azimuth_offsets.push(angle_distance(seen.azimuth, interpreter.azimuth).to_degrees());
        if above_horizon(seen.elevation) > 0.0 {
            self.from_above += 1;
        }
    }

    fn row(self) -> MethodRow {
        let n = self.labels.max(1) as f64;
        let answered = self.answered.max(1) as f64;
        MethodRow {
            method: self.name.into(),
            answered: self.answered,
            pck: self.pck / n,
            mean_reprojection_error_px: self.error / n,
            azimuth_within_30_of_interpreter: self.azimuth_offsets.iter().filter(|d| **d <= 30.0).count() as f64
                / answered,
            azimuth_vs_interpreter_median_deg: if self.azimuth_offsets.is_empty() {
                f64::NAN
            } else {
                metrics::median(&self.azimuth_offsets)
            },
            from_above: self.from_above as f64 / answered,
        }
    }
}

/// Zhou-perp on the labels (plane pixels) alone: its reprojection in plane pixels and its
/// viewpoint. It fits every keypoint, so an annotation with a label missing gets no answer.
fn zhou_perp(
    interpreter: &Interpreter,
    plane_labels: &Matrix2xX<f64>,
    present: &[bool],
    config: &BaselineConfig,
) -> Option<(Matrix2xX<f64>, Angles)> {
    if present.iter().any(|p| !p) {
        return None;
    }
    let x = interpreter.about_principal_point(plane_labels);
    let fit = baseline::fit_keypoints(&interpreter.skeleton, &x, config).ok()?;
    let centre = interpreter.model.crop.principal_point;
    let projected = crate::camera::project_shape(&fit.keypoints_3d, &fit.params, centre).ok()?;
    Some((projected, fit.params.angles))
}
