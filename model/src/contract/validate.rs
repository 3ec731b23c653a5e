//! The model.json contract checked before anything is built from it: array shapes against the
//! keypoint count K and the number of bases, finite and bounded numbers, ordered ranges.

use super::model_json::ModelJson;
use crate::skeleton::ParamRanges;

impl ModelJson {
    /// The whole contract checked before anything is built from it: array shapes against the
    /// keypoint count K and the number of bases, finite and bounded numbers, ordered ranges. The
    /// error names the field.
    pub fn validate(&self) -> std::result::Result<(), ContractViolation> {
        let k = self.keypoint_names.len();
        check(k > 0 && k <= MAX_KEYPOINTS, "keypoint_names", format!("{k} names, expected 1 to {MAX_KEYPOINTS}"))?;
        for (e, edge) in self.edges.iter().enumerate() {
            check(edge.iter().all(|&i| i < k), &format!("edges[{e}]"), format!("{edge:?} names a keypoint ≥ {k}"))?;
        }
        let bases = self.base_shapes.len();
        check(bases > 0 && bases <= MAX_BASES, "base_shapes", format!("{bases} bases, expected 1 to {MAX_BASES}"))?;
        for (b, base) in self.base_shapes.iter().enumerate() {
            for (r, row) in base.iter().enumerate() {
                let field = format!("base_shapes[{b}][{r}]");
                check(row.len() == k, &field, format!("{} values, expected {k} (one per keypoint)", row.len()))?;
                check(row.iter().all(|v| v.is_finite()), &field, "holds a value that is not finite".into())?;
            }
        }
        check(
            self.base_names.is_empty() || self.base_names.len() == bases,
            "base_names",
            format!("{} names for {bases} bases", self.base_names.len()),
        )?;
        check_ranges(&self.parameters.ranges, bases, "parameters.ranges")?;
        if let Some(r) = &self.parameters.refinement_ranges {
            check_ranges(r, bases, "parameters.refinement_ranges")?;
        }
        let p = crate::camera::num_params(bases);
        check(
            self.parameters.layout.len() == p,
            "parameters.layout",
            format!("{} entries, expected {p}", self.parameters.layout.len()),
        )?;
        let codec = &self.parameters.normalization;
        check(
            codec.num_bases == bases,
            "parameters.normalization.num_bases",
            format!("{}, expected {bases}", codec.num_bases),
        )?;
        for (name, values) in [("offset", &codec.offset), ("scale", &codec.scale), ("loss_weight", &codec.loss_weight)]
        {
            let field = format!("parameters.normalization.{name}");
            check(
                values.len() == codec.names.len(),
                &field,
                format!("{} entries for {} names", values.len(), codec.names.len()),
            )?;
            check(values.iter().all(|v| v.is_finite()), &field, "holds a value that is not finite".into())?;
        }
        check(codec.scale.iter().all(|v| *v != 0.0), "parameters.normalization.scale", "holds a zero".into())?;
        let side = |v: usize| v > 0 && v <= MAX_SIDE;
        check(
            side(self.input.width) && side(self.input.height),
            "input",
            format!("{}×{} pixels", self.input.width, self.input.height),
        )?;
        let [pw, ph] = self.plane_size();
        check(side(pw) && side(ph), "crop.plane_size", format!("{pw}×{ph} pixels"))?;
        let h = &self.heatmap;
        check(side(h.width) && side(h.height), "heatmap", format!("{}×{} cells", h.width, h.height))?;
        // The matched filter's kernel is a few sigmas of cells wide: bound it by the map.
        let sigma_ok = h.sigma.is_finite() && h.sigma > 0.0 && h.sigma <= h.width.max(h.height) as f64;
        check(
            sigma_ok,
            "heatmap.sigma",
            format!("{} (expected a positive number of cells up to the map's side)", h.sigma),
        )?;
        check(self.crop.principal_point.iter().all(|v| v.is_finite()), "crop.principal_point", "not finite".into())?;
        if let Some(naming) = &self.keypoint_naming {
            let n = naming.coco_names.len();
            check(n == k, "keypoint_naming.coco_names", format!("{n} names for {k} keypoints"))?;
        }
        Ok(())
    }
}

/// Bounds of the contract (far above any real model, far below what would exhaust memory).
const MAX_KEYPOINTS: usize = 1_000;
const MAX_BASES: usize = 1_000;
const MAX_SIDE: usize = 8_192;

/// Ranges with one shape range per deformation basis, each finite and ordered, scale and focal
/// positive.
fn check_ranges(r: &ParamRanges, bases: usize, at: &str) -> std::result::Result<(), ContractViolation> {
    check(r.shape.len() + 1 == bases, &format!("{at}.shape"), format!("{} ranges for {bases} bases", r.shape.len()))?;
    let named: Vec<(String, [f64; 2])> = [("scale", r.scale), ("elevation", r.elevation), ("azimuth", r.azimuth)]
        .into_iter()
        .chain([("roll", r.roll), ("focal", r.focal)])
        .map(|(n, v)| (n.to_string(), v))
        .chain(r.shape.iter().enumerate().map(|(i, v)| (format!("shape[{i}]"), *v)))
        .chain(r.translation.iter().enumerate().map(|(i, v)| (format!("translation[{i}]"), *v)))
        .collect();
    for (name, [lo, hi]) in named {
        let ordered = lo.is_finite() && hi.is_finite() && lo <= hi;
        check(ordered, &format!("{at}.{name}"), format!("[{lo}, {hi}] is not an ordered finite range"))?;
    }
    check(r.scale[0] > 0.0, &format!("{at}.scale"), "must be positive".into())?;
    check(r.focal[0] > 0.0, &format!("{at}.focal"), "must be positive".into())
}

/// A model.json field that breaks the contract, and how.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ContractViolation {
    pub field: String,
    pub reason: String,
}

fn check(ok: bool, field: &str, reason: String) -> std::result::Result<(), ContractViolation> {
    if ok { Ok(()) } else { Err(ContractViolation { field: field.into(), reason }) }
}
