//! The paper's own skeletons (chair, swivel chair, bed, sofa, table) from the original code's
//! `getStickFigure.m` (jiajunwu/3dinn @ 7d09607, numbers only; see `model/assets/ATTRIBUTION.md`).
//!
//! The asset holds the arrays as written in the Matlab file, before the keypoint permutation.
//! The original code (with `indexPermute = true`) then applies `base(:, revertidx, :)` where
//! `revertidx(indices) = 1:N`, and `edges = indices(edges)`. So the keypoint at old position `a`
//! moves to new position `indices[a]`; we do the same, and name keypoints in the new order.

use std::collections::BTreeMap;

use nalgebra::Matrix3xX;
use serde::Deserialize;

use super::{ParamRanges, Range, Skeleton};
use crate::error::{ModelError, Result, malformed};

const ASSET: &str = "3dinn_base_shapes.json";
const NAMES_ASSET: &str = "keypoint_names.json";

#[derive(Deserialize)]
struct PaperFile {
    source: String,
    classes: BTreeMap<String, PaperClass>,
}

#[derive(Deserialize)]
struct PaperClass {
    num_keypoints: usize,
    num_bases: usize,
    edges_1based: Vec<[usize; 2]>,
    #[serde(rename = "base_shapes_3xN")]
    base_shapes: Vec<Vec<Vec<f64>>>,
    alpha_range: Vec<Range>,
    scale_range: Vec<Range>,
    theta_range: Vec<Range>,
    tran_range: Vec<Range>,
    f_range: Vec<Range>,
    indices_1based: Vec<usize>,
    input_h: u32,
    input_w: u32,
}

pub(super) fn load(category: &str) -> Result<Skeleton> {
    let text = include_str!("../../assets/3dinn_base_shapes.json");
    let names = include_str!("../../assets/keypoint_names.json");
    from_json(category, text, names)
}

fn parse<'a, T: Deserialize<'a>>(asset: &str, text: &'a str) -> Result<T> {
    serde_json::from_str(text).map_err(|source| ModelError::AssetJson { asset: asset.to_string(), source })
}

/// Builds `category` from the paper's asset text and the keypoint-name asset text.
pub(super) fn from_json(category: &str, paper_json: &str, names_json: &str) -> Result<Skeleton> {
    let file: PaperFile = parse(ASSET, paper_json)?;
    let names: BTreeMap<String, serde_json::Value> = parse(NAMES_ASSET, names_json)?;
    let class = file.classes.get(category).ok_or_else(|| malformed(ASSET, format!("no class {category:?}")))?;
    let asset = format!("{ASSET} [{category}]");
    let n = class.num_keypoints;

    let keypoint_names: Vec<String> = names
        .get(category)
        .and_then(|v| serde_json::from_value(v.clone()).ok())
        .ok_or_else(|| malformed(NAMES_ASSET, format!("no name list for {category:?}")))?;
    if keypoint_names.len() != n {
        return Err(malformed(NAMES_ASSET, format!("{} names for {n} keypoints of {category}", keypoint_names.len())));
    }

    let new_position = permutation(&asset, &class.indices_1based, n)?;
    if class.base_shapes.len() != class.num_bases {
        return Err(malformed(
            &asset,
            format!("{} base shapes, header says {}", class.base_shapes.len(), class.num_bases),
        ));
    }
    let base_shapes = class
        .base_shapes
        .iter()
        .enumerate()
        .map(|(k, rows)| permuted_base(&asset, k, rows, &new_position))
        .collect::<Result<Vec<_>>>()?;
    let edges = class
        .edges_1based
        .iter()
        .map(|&[a, b]| {
            if a == 0 || b == 0 || a > n || b > n {
                Err(malformed(&asset, format!("edge [{a}, {b}] outside 1..={n}")))
            } else {
                Ok([new_position[a - 1], new_position[b - 1]])
            }
        })
        .collect::<Result<Vec<_>>>()?;

    let one = |what: &str, v: &[Range]| -> Result<Range> {
        v.first().copied().ok_or_else(|| malformed(&asset, format!("empty {what}")))
    };
    if class.theta_range.len() != 3 || class.tran_range.len() != 2 {
        return Err(malformed(&asset, "theta_range needs 3 rows and tran_range 2"));
    }
    let ranges = ParamRanges {
        scale: one("scale_range", &class.scale_range)?,
        shape: class.alpha_range.clone(),
        elevation: class.theta_range[0],
        azimuth: class.theta_range[1],
        roll: class.theta_range[2],
        // The original generator fixes the z translation at 0 (alpha2x_proj.m).
        translation: [class.tran_range[0], class.tran_range[1], [0.0, 0.0]],
        focal: one("f_range", &class.f_range)?,
    };
    let mut base_names = vec!["mean".to_string()];
    base_names.extend((1..class.num_bases).map(|k| format!("deformation_{k}")));
    Skeleton {
        category: category.to_string(),
        keypoint_names,
        edges,
        base_shapes,
        base_names,
        ranges,
        image_size: [class.input_w, class.input_h],
        attribution: format!("{}; keypoint names: inn3d (model/assets/keypoint_names.json)", file.source),
    }
    .validated(&asset)
}

/// `new_position[a]` = where the keypoint at (0-based) old position `a` goes: `indices[a] - 1`.
fn permutation(asset: &str, indices_1based: &[usize], n: usize) -> Result<Vec<usize>> {
    if indices_1based.len() != n {
        return Err(malformed(asset, format!("{} indices for {n} keypoints", indices_1based.len())));
    }
    let mut seen = vec![false; n];
    let mut out = Vec::with_capacity(n);
    for &i in indices_1based {
        if i == 0 || i > n || seen[i - 1] {
            return Err(malformed(asset, format!("indices {indices_1based:?} are not a permutation of 1..={n}")));
        }
        seen[i - 1] = true;
        out.push(i - 1);
    }
    Ok(out)
}

fn permuted_base(asset: &str, k: usize, rows: &[Vec<f64>], new_position: &[usize]) -> Result<Matrix3xX<f64>> {
    let n = new_position.len();
    if rows.len() != 3 || rows.iter().any(|r| r.len() != n) {
        return Err(malformed(asset, format!("base shape {k} is not 3x{n}")));
    }
    let mut b = Matrix3xX::zeros(n);
    for (old, &new) in new_position.iter().enumerate() {
        for r in 0..3 {
            b[(r, new)] = rows[r][old];
        }
    }
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bed_permutation_moves_old_point_to_indices_position() {
        let bed = load("bed").unwrap();
        // Old point 1 (1-based) of the bed is (-1, -1, 2) in the Matlab file; indices(1) = 2.
        let p = bed.base_shapes[0].column(1);
        assert_eq!((p[0], p[1], p[2]), (-1.0, -1.0, 2.0));
        // Old edge [1, 5] becomes [indices(1), indices(5)] = [2, 4] (1-based) = [1, 3].
        assert_eq!(bed.edges[0], [1, 3]);
    }

    #[test]
    fn malformed_asset_is_a_typed_error_naming_the_problem() {
        let names = include_str!("../../assets/keypoint_names.json");
        let err = from_json("chair", "{ not json", names).unwrap_err();
        assert!(matches!(err, ModelError::AssetJson { .. }), "{err}");
        let mut value: serde_json::Value =
            serde_json::from_str(include_str!("../../assets/3dinn_base_shapes.json")).unwrap();
        value["classes"]["chair"]["indices_1based"][1] = 1.into();
        let text = value.to_string();
        let err = from_json("chair", &text, names).unwrap_err();
        assert!(err.to_string().contains("not a permutation"), "{err}");
    }
}
