//! The car skeleton: hand-designed for inn3d in the style of the paper's car base-shape figure
//! (12 PASCAL 3D+ keypoints; mean shape plus length, width, height, hood and trunk bases).
//! The asset states each deformation as a rule so the numbers stay readable.

use nalgebra::Matrix3xX;
use serde::Deserialize;

use super::{ParamRanges, Range, Skeleton};
use crate::error::{ModelError, Result, malformed};

const ASSET: &str = "car_bases.json";

#[derive(Deserialize)]
struct CarFile {
    source: String,
    license: String,
    keypoint_names: Vec<String>,
    edges: Vec<[usize; 2]>,
    mean_shape: Vec<[f64; 3]>,
    deformations: Vec<Deformation>,
    alpha_range: Vec<Range>,
    scale_range: Range,
    elevation_range: Range,
    azimuth_range: Range,
    roll_range: Range,
    translation_range: [Range; 3],
    focal_range: Range,
    image_size: [u32; 2],
}

#[derive(Deserialize)]
struct Deformation {
    name: String,
    rule: Rule,
    #[serde(default)]
    points: Vec<usize>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum Rule {
    /// Every point's x coordinate: stretches the shape sideways.
    ScaleX,
    /// Unit motion of the listed points along z, away from the centre (front +z, back −z).
    MoveZOutward,
    /// Unit motion of the listed points up (+y).
    MoveY,
    /// Unit motion of the listed points forward (+z).
    MoveZ,
}

pub(super) fn load() -> Result<Skeleton> {
    from_json(include_str!("../../assets/car_bases.json"))
}

fn from_json(text: &str) -> Result<Skeleton> {
    let file: CarFile =
        serde_json::from_str(text).map_err(|source| ModelError::AssetJson { asset: ASSET.to_string(), source })?;
    let n = file.keypoint_names.len();
    if file.mean_shape.len() != n {
        return Err(malformed(ASSET, format!("mean shape has {} points for {n} names", file.mean_shape.len())));
    }
    let mean = Matrix3xX::from_iterator(n, file.mean_shape.iter().flatten().copied());
    let mut base_shapes = vec![mean.clone()];
    let mut base_names = vec!["mean".to_string()];
    for d in &file.deformations {
        let mut b = Matrix3xX::zeros(n);
        for &i in &d.points {
            if i >= n {
                return Err(malformed(ASSET, format!("deformation {} moves point {i} of {n}", d.name)));
            }
        }
        match d.rule {
            Rule::ScaleX => b.row_mut(0).copy_from(&mean.row(0)),
            Rule::MoveZOutward => d.points.iter().for_each(|&i| b[(2, i)] = mean[(2, i)].signum()),
            Rule::MoveY => d.points.iter().for_each(|&i| b[(1, i)] = 1.0),
            Rule::MoveZ => d.points.iter().for_each(|&i| b[(2, i)] = 1.0),
        }
        base_shapes.push(b);
        base_names.push(d.name.clone());
    }
    Skeleton {
        category: "car".to_string(),
        keypoint_names: file.keypoint_names,
        edges: file.edges,
        base_shapes,
        base_names,
        ranges: ParamRanges {
            scale: file.scale_range,
            shape: file.alpha_range,
            elevation: file.elevation_range,
            azimuth: file.azimuth_range,
            roll: file.roll_range,
            translation: file.translation_range,
            focal: file.focal_range,
        },
        image_size: file.image_size,
        attribution: format!("{} License: {}", file.source, file.license),
    }
    .validated(ASSET)
}
