//! COCO keypoint annotations placed in a model's input plane for lifting: each matching
//! annotation's labels in model keypoint order, its box by the box rule and its crop window, or
//! the reason it is skipped.

use nalgebra::Matrix2xX;

use super::{BoxRule, CategoryMatch, LOOSE_BOX_MARGIN, LiftOptions, Skipped, match_category};
use crate::coco::{CocoAnnotation, CocoCategory, CocoFile};
use crate::contract::ModelJson;
use crate::crop::CropWindow;
use crate::error::{ModelError, Result};
use crate::image_objects::{box_from_corner, box_to_corner, keypoint_box};
use crate::metrics;
use crate::skeleton::Skeleton;

/// An annotation placed in the model's input plane, ready for the interpreter.
pub struct Prepared {
    /// Its index in the file's annotations.
    pub annotation: usize,
    /// The box PCK refers to (`[x, y, w, h]`): the annotation's, else the labels' extent.
    pub bbox: [f64; 4],
    pub window: CropWindow,
    /// The labels in model keypoint order, image pixels (zero where not `present`).
    pub labels: Matrix2xX<f64>,
    pub present: Vec<bool>,
}

/// The annotations of a COCO file placed in a model's input plane.
pub struct Placement {
    pub categories: Vec<CategoryMatch>,
    /// The margin the boxes were grown by.
    pub margin: f64,
    pub placed: Vec<Prepared>,
    pub skipped: Vec<Skipped>,
}

/// Matches `coco`'s categories to the model's keypoints and places every annotation of a
/// matching category in the model's input plane by `options`' box rule.
pub fn place(model: &ModelJson, skeleton: &Skeleton, coco: &CocoFile, options: &LiftOptions) -> Result<Placement> {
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
    let margin = match (options.margin, options.box_rule) {
        (Some(m), _) => m,
        (None, BoxRule::Loose) => LOOSE_BOX_MARGIN,
        (None, BoxRule::Tight | BoxRule::Keypoints) => crate::image_objects::tight_box_margin(skeleton, 400)?,
    };
    let plane = model.plane_size();
    let (mut placed, mut skipped) = (Vec::new(), Vec::new());
    for (a, annotation) in coco.annotations.iter().enumerate() {
        let Some(category) = categories.iter().find(|c| c.id == annotation.category_id) else {
            let reason = Unliftable::Category(annotation.category_id).to_string();
            skipped.push(Skipped { id: annotation.id, reason });
            continue;
        };
        let coco_category = coco.categories.iter().find(|c| c.id == category.id).expect("matched from the list");
        let rules = Rules { margin, plane, options };
        match prepare(a, annotation, coco_category, category, &rules) {
            Ok(p) => placed.push(p),
            Err(reason) => skipped.push(Skipped { id: annotation.id, reason: reason.to_string() }),
        }
    }
    Ok(Placement { categories, margin, placed, skipped })
}

impl Prepared {
    /// How many of the model's keypoints are labelled.
    pub fn given(&self) -> usize {
        self.present.iter().filter(|v| **v).count()
    }

    /// The labels in input-plane pixels.
    pub fn plane_labels(&self) -> Matrix2xX<f64> {
        self.window.image_to_plane(&self.labels)
    }

    /// PCK@0.1 of `reprojected` (image pixels) against the labels, 0.1 × the box's larger side.
    pub fn pck(&self, reprojected: &Matrix2xX<f64>) -> f64 {
        metrics::pck(reprojected, &self.labels, &self.present, [self.bbox[2], self.bbox[3]], 0.1)
    }
}

/// Why an annotation is not lifted (its `Skipped::reason` in the report).
#[derive(Debug, thiserror::Error)]
pub enum Unliftable {
    #[error("category {0} not lifted")]
    Category(i64),
    #[error("{values} keypoint values, expected 3 x {keypoints} for category {category}")]
    KeypointValues { values: usize, keypoints: usize, category: i64 },
    #[error("keypoint {keypoint} at ({x:e}, {y:e}) px, beyond ±{MAX_PIXEL:e}")]
    BeyondPixels { keypoint: String, x: f64, y: f64 },
    #[error("{given} labelled keypoints the model knows, fewer than {min_keypoints}")]
    TooFewKeypoints { given: usize, min_keypoints: usize },
    #[error("{0}")]
    Window(ModelError),
}

/// Label and box coordinates beyond this many pixels come from no camera image; an annotation
/// holding one is skipped (their squares overflow the fits' arithmetic).
pub const MAX_PIXEL: f64 = 1e6;

/// How every annotation of a file is placed: the margin its box grows by, the model's input
/// plane and the lift's options.
struct Rules<'a> {
    margin: f64,
    plane: [usize; 2],
    options: &'a LiftOptions,
}

/// Reads one annotation's labels in model order and its crop window; why it cannot be lifted.
fn prepare(
    index: usize,
    annotation: &CocoAnnotation,
    coco_category: &CocoCategory,
    category: &CategoryMatch,
    rules: &Rules,
) -> std::result::Result<Prepared, Unliftable> {
    let Rules { margin, plane, options } = *rules;
    let min_keypoints = options.min_keypoints;
    let triples = &annotation.keypoints;
    if triples.len() != 3 * coco_category.keypoints.len() {
        return Err(Unliftable::KeypointValues {
            values: triples.len(),
            keypoints: coco_category.keypoints.len(),
            category: category.id,
        });
    }
    let k = category.coco_index.len();
    let mut labels = Matrix2xX::zeros(k);
    let mut present = vec![false; k];
    for (i, j) in category.coco_index.iter().enumerate() {
        if let Some(j) = *j {
            let (x, y, v) = (triples[3 * j], triples[3 * j + 1], triples[3 * j + 2]);
            if v > 0.0 && (x.abs() > MAX_PIXEL || y.abs() > MAX_PIXEL) {
                return Err(Unliftable::BeyondPixels { keypoint: coco_category.keypoints[j].clone(), x, y });
            }
            if v > 0.0 && x.is_finite() && y.is_finite() {
                labels[(0, i)] = x;
                labels[(1, i)] = y;
                present[i] = true;
            }
        }
    }
    let given = present.iter().filter(|v| **v).count();
    if given < min_keypoints {
        return Err(Unliftable::TooFewKeypoints { given, min_keypoints });
    }
    let labels_box = keypoint_box(&labels, &present).expect("at least min_keypoints labels");
    let given_box = match annotation.bbox {
        Some(b) if b.iter().all(|v| v.abs() <= MAX_PIXEL) && b[2] > 0.0 && b[3] > 0.0 => Some(box_from_corner(b)),
        _ => None,
    };
    let crop_box = match options.box_rule {
        BoxRule::Keypoints => labels_box,
        BoxRule::Tight | BoxRule::Loose => given_box.unwrap_or(labels_box),
    };
    // Lifting needs no image: the window only has to lie in a plane as large as the box.
    let extent =
        [(crop_box.cx + crop_box.width).max(1.0) as usize + 1, (crop_box.cy + crop_box.height).max(1.0) as usize + 1];
    let window = CropWindow::new(crop_box, margin, plane, extent).map_err(Unliftable::Window)?;
    let bbox = box_to_corner(&given_box.unwrap_or(labels_box));
    Ok(Prepared { annotation: index, bbox, window, labels, present })
}
