//! Objects in a whole image (what `inn3d predict` and `inn3d retrieve` see): image file → boxes →
//! crops → predictions, mapped back to image pixels, and the JSON form of one object's result.

use std::path::Path;

use nalgebra::Matrix2xX;
use serde::Serialize;

use crate::crop::{BoxXywh, Interleaved8};
use crate::error::{ModelError, Result, io_error};
use crate::lifter::{BoxInput, LiftSettings, LiftedObject, Lifter, Skipped};
use crate::predict::Prediction;
use crate::skeleton::Skeleton;
use crate::synth::Generator;

/// A decoded image: packed RGB8 rows.
#[derive(Debug, Clone)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl RgbImage {
    /// Reads a PNG or JPEG file (any colour type; converted to RGB8).
    pub fn read(path: &Path) -> Result<RgbImage> {
        let decoded = image::ImageReader::open(path)
            .map_err(io_error(path))?
            .with_guessed_format()
            .map_err(io_error(path))?
            .decode()
            .map_err(|e| ModelError::InvalidInput(format!("{}: not a readable image: {e}", path.display())))?;
        let rgb = decoded.into_rgb8();
        let (width, height) = (rgb.width() as usize, rgb.height() as usize);
        Ok(RgbImage { width, height, rgb: rgb.into_raw() })
    }

    /// Writes the image as PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        image::save_buffer(path, &self.rgb, self.width as u32, self.height as u32, image::ColorType::Rgb8)
            .map_err(|e| ModelError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })
    }

    /// The pixels as a borrowed view for cropping.
    pub fn view(&self) -> Result<Interleaved8<'_>> {
        Interleaved8::packed_rgb(&self.rgb, self.width, self.height)
    }

    /// The whole image as a box.
    pub fn full_box(&self) -> BoxXywh {
        BoxXywh {
            cx: self.width as f64 / 2.0,
            cy: self.height as f64 / 2.0,
            width: self.width as f64,
            height: self.height as f64,
        }
    }
}

/// The PNG and JPEG files of a folder (by extension, any case), sorted by name; empty when it
/// has none (the caller says what that means for it).
pub fn image_files(dir: &Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut files: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or_default().to_ascii_lowercase();
            matches!(ext.as_str(), "png" | "jpg" | "jpeg")
        })
        .collect();
    files.sort();
    Ok(files)
}

/// A box from the COCO / command-line convention: top-left corner, width, height.
pub fn box_from_corner([x, y, w, h]: [f64; 4]) -> BoxXywh {
    BoxXywh { cx: x + w / 2.0, cy: y + h / 2.0, width: w, height: h }
}

/// The COCO form of a box: `[x, y, w, h]`, top-left corner.
pub fn box_to_corner(b: &BoxXywh) -> [f64; 4] {
    [b.cx - b.width / 2.0, b.cy - b.height / 2.0, b.width, b.height]
}

/// The margin that makes a box tight around an object's keypoints cover the input plane the way
/// training objects do: the median, over `count` synthetic objects of the skeleton's stream, of
/// `min(plane_w / box_w, plane_h / box_h)` (the window grows to the plane's aspect, so the
/// tighter side decides). A detector's box around the whole object is a little larger than the
/// keypoints' box, so this is an upper bound for such boxes.
pub fn tight_box_margin(skeleton: &Skeleton, count: u64) -> Result<f64> {
    let generator = Generator::new(skeleton.clone(), Default::default(), 0x7167)?;
    let [pw, ph] = skeleton.image_size.map(|v| v as f64);
    let mut ratios = Vec::with_capacity(count as usize);
    for i in 0..count {
        let b = keypoint_box(&generator.sample(i)?.keypoints_2d, &vec![true; skeleton.num_keypoints()])
            .ok_or_else(|| ModelError::InvalidConfig("synthetic object without keypoints".into()))?;
        ratios.push((pw / b.width.max(1.0)).min(ph / b.height.max(1.0)));
    }
    Ok(crate::metrics::median(&ratios))
}

/// The tight box around the `present` points (None when no point is present and finite).
pub fn keypoint_box(points: &Matrix2xX<f64>, present: &[bool]) -> Option<BoxXywh> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for (i, c) in points.column_iter().enumerate() {
        if present.get(i).copied().unwrap_or(false) && c[0].is_finite() && c[1].is_finite() {
            for d in 0..2 {
                lo[d] = lo[d].min(c[d]);
                hi[d] = hi[d].max(c[d]);
            }
        }
    }
    lo[0].is_finite().then(|| BoxXywh {
        cx: (lo[0] + hi[0]) / 2.0,
        cy: (lo[1] + hi[1]) / 2.0,
        width: (hi[0] - lo[0]).max(1.0),
        height: (hi[1] - lo[1]).max(1.0),
    })
}

/// Crops every box (grown by `margin`) out of `image` and lifts them in one batch
/// ([`Lifter`]). A box that cannot be cropped (empty, outside the image) or an object whose
/// output is not usable is an error for that object only; a failed batch is the error.
pub fn predict_boxes(
    lifter: &mut Lifter,
    image: &Interleaved8<'_>,
    boxes: &[BoxXywh],
    margin: f64,
) -> Result<Vec<std::result::Result<LiftedObject, Skipped>>> {
    let class_id = lifter.predictor().model().category.clone();
    let inputs: Vec<BoxInput> = boxes
        .iter()
        .enumerate()
        .map(|(i, b)| BoxInput { id: i.to_string(), class_id: class_id.clone(), score: 1.0, bbox: *b })
        .collect();
    let lifted = lifter.lift(image, &inputs, &LiftSettings::every_box(margin), None, None);
    match lifted.inference_error {
        Some(e) => Err(e),
        None => Ok(lifted.objects),
    }
}

/// A named 2D point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point2 {
    pub name: String,
    pub x: f64,
    pub y: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<f32>,
}

/// A named 3D point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point3 {
    pub name: String,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// The viewpoint the interpreter predicted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseReport {
    pub elevation_deg: f64,
    /// The camera's height angle: `elevation − 180°` wrapped to (−180°, 180°], positive when
    /// the camera looks down on the object (the rotation convention has a level camera at 180°).
    pub above_horizon_deg: f64,
    pub azimuth_deg: f64,
    pub roll_deg: f64,
    /// `R = Rz(roll)·Rx(elevation)·Ry(azimuth)`, rows.
    pub rotation: [[f64; 3]; 3],
    /// `T` in input-plane pixels (model.json `crop.plane_size`).
    pub translation: [f64; 3],
}

/// The 3D half of a result: skeleton, structure and camera (paper: `S = {alpha, R, T, 1/f}`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkeletonReport {
    /// `Y = Σ alpha_k B_k` in the object frame (y up, z to the front, x to the object's left).
    pub keypoints_3d: Vec<Point3>,
    pub alpha: Vec<f64>,
    pub pose: PoseReport,
    /// `1/f` in 1/input-plane-pixels (0: parallel projection).
    pub inv_focal: f64,
    /// The skeleton projected into the image (pixels).
    pub reprojected_2d: Vec<Point2>,
}

impl SkeletonReport {
    pub fn new(skeleton: &Skeleton, prediction: &Prediction, reprojected: &Matrix2xX<f64>) -> SkeletonReport {
        let names = &skeleton.keypoint_names;
        let p = &prediction.params;
        let r = p.rotation();
        SkeletonReport {
            keypoints_3d: names
                .iter()
                .zip(prediction.shape.column_iter())
                .map(|(n, c)| Point3 { name: n.clone(), x: c[0], y: c[1], z: c[2] })
                .collect(),
            alpha: p.alpha.iter().copied().collect(),
            pose: PoseReport {
                elevation_deg: p.angles.elevation.to_degrees(),
                above_horizon_deg: crate::camera::above_horizon(p.angles.elevation).to_degrees(),
                azimuth_deg: p.angles.azimuth.to_degrees(),
                roll_deg: p.angles.roll.to_degrees(),
                rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
                translation: [p.translation.x, p.translation.y, p.translation.z],
            },
            inv_focal: p.inv_focal,
            reprojected_2d: named_points(names, reprojected, None),
        }
    }
}

/// Points (2×N) with their names and, when given, scores.
pub fn named_points(names: &[String], points: &Matrix2xX<f64>, scores: Option<&[f32]>) -> Vec<Point2> {
    names
        .iter()
        .zip(points.column_iter())
        .enumerate()
        .map(|(i, (n, c))| Point2 { name: n.clone(), x: c[0], y: c[1], score: scores.map(|s| s[i]) })
        .collect()
}

/// `inn3d predict`'s JSON for one object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectReport {
    /// The box as given, `[x, y, w, h]` (top-left corner), image pixels.
    pub bbox: [f64; 4],
    /// The image region the network saw (the box grown by the margin to the plane's aspect).
    pub crop_window: [f64; 4],
    /// Mean heatmap peak, in [0, 1].
    pub confidence: f32,
    /// Heatmap maxima, image pixels, with peak values.
    pub keypoints_2d: Vec<Point2>,
    /// Mean image distance between `keypoints_2d` and `reprojected_2d` (pixels).
    pub reprojection_error_px: f64,
    /// With view hypotheses (`--view-hypotheses`): the kept view's heatmap support minus the
    /// runner-up's ([`crate::hypotheses`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub view_margin: Option<f64>,
    #[serde(flatten)]
    pub skeleton: SkeletonReport,
}

impl ObjectReport {
    pub fn new(skeleton: &Skeleton, object: &LiftedObject) -> ObjectReport {
        let p = &object.prediction;
        ObjectReport {
            bbox: box_to_corner(&object.detection),
            crop_window: box_to_corner(&object.window.region),
            confidence: p.confidence,
            keypoints_2d: named_points(&skeleton.keypoint_names, &object.keypoints, Some(&p.scores)),
            reprojection_error_px: mean_distance(&object.keypoints, &object.reprojected, None),
            view_margin: p.view_margin,
            skeleton: SkeletonReport::new(skeleton, p, &object.reprojected),
        }
    }
}

/// Mean distance between corresponding columns, over the `present` ones (all when None).
pub fn mean_distance(a: &Matrix2xX<f64>, b: &Matrix2xX<f64>, present: Option<&[bool]>) -> f64 {
    let d: Vec<f64> =
        (0..a.ncols()).filter(|&i| present.is_none_or(|p| p[i])).map(|i| (a.column(i) - b.column(i)).norm()).collect();
    d.iter().sum::<f64>() / d.len().max(1) as f64
}

/// An image, the margin its boxes were grown by, and one result per box.
pub type PictureObjects = (RgbImage, f64, Vec<std::result::Result<LiftedObject, Skipped>>);

/// The objects of one image file: `boxes` (the whole image when empty), each grown by `margin`
/// (default: 1 for the whole image, [`tight_box_margin`] for given boxes, which are taken to be
/// a detector's tight boxes). Returns the image, the margin used and one result per box.
pub fn predict_file(
    lifter: &mut Lifter,
    path: &Path,
    boxes: &[BoxXywh],
    margin: Option<f64>,
) -> Result<PictureObjects> {
    predict_picture(lifter, RgbImage::read(path)?, boxes, margin)
}

/// As [`predict_file`], on an image already read.
pub fn predict_picture(
    lifter: &mut Lifter,
    image: RgbImage,
    boxes: &[BoxXywh],
    margin: Option<f64>,
) -> Result<PictureObjects> {
    let margin = match margin {
        Some(m) => m,
        None if boxes.is_empty() => 1.0,
        None => tight_box_margin(lifter.predictor().skeleton(), 400)?,
    };
    let boxes = if boxes.is_empty() { vec![image.full_box()] } else { boxes.to_vec() };
    let objects = predict_boxes(lifter, &image.view()?, &boxes, margin)?;
    Ok((image, margin, objects))
}
