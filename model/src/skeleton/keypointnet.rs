//! A second chair basis, learned by PCA from the four-legged KeypointNet chairs and mapped onto the
//! paper's 10-keypoint chair skeleton, so that hand-designed and learned bases can be compared.
//!
//! KeypointNet (qq456cvb/KeypointNet @ d8c97eb, MIT) annotates ShapeNet chairs with semantic ids:
//! 0–1 back top, 2–5 seat corners, 17–20 leg ends. The ids do not say which corner is which, so each
//! chair's points are named by geometry: ShapeNet chairs face −z with y up, which we turn by 180°
//! about y into our object frame (front +z, left +x); then the back corners are the seat corners
//! nearer the back top, and left/right is the sign of x about the centroid.

use nalgebra::{Matrix3xX, Vector3};
use serde::Deserialize;

use crate::error::{ModelError, Result};

/// The reduced KeypointNet annotations shipped in `model/assets/keypointnet/` (same schema as the
/// original `annotations/chair.json`, only the 920 chairs with all ten points, xyz and semantic id).
pub const CHAIRS_JSON: &str = include_str!("../../assets/keypointnet/chair_10kp.json");
/// KeypointNet's own train/val/test split of those chairs (model ids).
pub const SPLITS_JSON: &str = include_str!("../../assets/keypointnet/chair_splits.json");

const BACK_TOP: [usize; 2] = [0, 1];
const SEAT: [usize; 4] = [2, 3, 4, 5];
const LEGS: [usize; 4] = [17, 18, 19, 20];

#[derive(Deserialize)]
struct Annotation {
    model_id: String,
    keypoints: Vec<Keypoint>,
}

#[derive(Deserialize)]
struct Keypoint {
    semantic_id: usize,
    xyz: [f64; 3],
}

/// One annotated chair in the paper's chair keypoint order, in our object frame.
#[derive(Debug, Clone)]
pub struct AnnotatedChair {
    pub model_id: String,
    pub keypoints: Matrix3xX<f64>,
}

#[derive(Deserialize)]
pub struct Splits {
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub test: Vec<String>,
}

pub fn splits() -> Result<Splits> {
    serde_json::from_str(SPLITS_JSON)
        .map_err(|source| ModelError::AssetJson { asset: "keypointnet/chair_splits.json".into(), source })
}

/// Reads KeypointNet chair annotations (original or reduced file) and names the points of every
/// chair that has the full four-legged set. Chairs whose geometry does not give a unique naming
/// (e.g. two seat corners on the same side) are left out; their ids are returned second.
pub fn read_chairs(json: &str) -> Result<(Vec<AnnotatedChair>, Vec<String>)> {
    let anns: Vec<Annotation> = serde_json::from_str(json)
        .map_err(|source| ModelError::AssetJson { asset: "KeypointNet chair annotations".into(), source })?;
    let mut chairs = Vec::new();
    let mut rejected = Vec::new();
    for a in anns {
        let point = |id: usize| {
            a.keypoints
                .iter()
                .find(|k| k.semantic_id == id)
                // 180° about y: ShapeNet's front (−z) becomes our +z, and x flips with it.
                .map(|k| Vector3::new(-k.xyz[0], k.xyz[1], -k.xyz[2]))
        };
        let all: Option<Vec<Vector3<f64>>> = BACK_TOP.iter().chain(&SEAT).chain(&LEGS).map(|&id| point(id)).collect();
        let Some(all) = all else { continue };
        match name_points(&all[0..2], &all[2..6], &all[6..10]) {
            Some(keypoints) => chairs.push(AnnotatedChair { model_id: a.model_id, keypoints }),
            None => rejected.push(a.model_id),
        }
    }
    Ok((chairs, rejected))
}

/// Orders the points as the paper's chair: legs FR, FL, BL, BR; seat FR, FL, BL, BR; top R, L.
fn name_points(top: &[Vector3<f64>], seat: &[Vector3<f64>], legs: &[Vector3<f64>]) -> Option<Matrix3xX<f64>> {
    let top_z = (top[0].z + top[1].z) / 2.0;
    let seat_c: Vector3<f64> = seat.iter().sum::<Vector3<f64>>() / 4.0;
    // The back top must be behind the seat centre, or the chair's frame is not the one we assume.
    if top_z >= seat_c.z {
        return None;
    }
    let quadrants = |pts: &[Vector3<f64>]| -> Option<[Vector3<f64>; 4]> {
        let c: Vector3<f64> = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        // Order: front-right, front-left, back-left, back-right (front = +z, left = +x).
        let mut out: [Option<Vector3<f64>>; 4] = [None; 4];
        for p in pts {
            let slot = match (p.z > c.z, p.x > c.x) {
                (true, false) => 0,
                (true, true) => 1,
                (false, true) => 2,
                (false, false) => 3,
            };
            if out[slot].replace(*p).is_some() {
                return None;
            }
        }
        Some([out[0]?, out[1]?, out[2]?, out[3]?])
    };
    let legs = quadrants(legs)?;
    let seat = quadrants(seat)?;
    let (right, left) = if top[0].x < top[1].x { (top[0], top[1]) } else { (top[1], top[0]) };
    let cols: Vec<Vector3<f64>> = legs.into_iter().chain(seat).chain([right, left]).collect();
    Some(Matrix3xX::from_columns(&cols))
}

/// The chair basis learned from `chairs` (see [`super::pca::pca_skeleton`]).
pub fn pca_chair(
    chairs: &[AnnotatedChair],
    deformations: usize,
    paper_chair: &super::Skeleton,
) -> Result<super::Skeleton> {
    let shapes: Vec<Matrix3xX<f64>> = chairs.iter().map(|c| c.keypoints.clone()).collect();
    let attribution = format!(
        "PCA of {} four-legged chairs of KeypointNet (qq456cvb/KeypointNet @ d8c97eb8, MIT, Copyright (c) 2021 Yang You), \
         named onto the 3D-INN chair skeleton by inn3d; viewpoint ranges from the 3D-INN chair",
        shapes.len()
    );
    super::pca::pca_skeleton(paper_chair, "chair_keypointnet", &shapes, deformations, attribution)
}
