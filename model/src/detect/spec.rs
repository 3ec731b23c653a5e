//! `detector.json`: what the detector graph takes and gives, written by
//! `scripts/import-detector` beside the graph with its provenance.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result, io_error};
use crate::infer::GraphSignature;

pub const DETECTOR_JSON: &str = "detector.json";
pub const FORMAT: &str = "inn3d-detector";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorSpec {
    pub format: String,
    pub format_version: u32,
    pub network: String,
    /// The ONNX graph beside this file.
    pub file: String,
    pub input: InputSpec,
    /// One per output stride, finest first.
    pub levels: Vec<Level>,
    /// Bins per box side: distances 0..box_bins-1 in strides.
    pub box_bins: usize,
    /// Cell centres lie at (i + centre_offset) · stride.
    pub centre_offset: f64,
    pub classes: Vec<String>,
    #[serde(default)]
    pub provenance: serde_json::Value,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSpec {
    pub name: String,
    /// Width, height.
    pub size: [usize; 2],
    /// "BGR" or "RGB".
    pub channels: String,
    /// Per channel in `channels` order, on 0..255 values: (v - mean) / std.
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Level {
    pub stride: usize,
    /// Output names: per cell, a score per class; per cell, 4 × box_bins logits.
    pub scores: String,
    pub boxes: String,
}

impl DetectorSpec {
    pub fn read(path: &Path) -> Result<DetectorSpec> {
        let text = std::fs::read_to_string(path).map_err(io_error(path))?;
        let asset = || path.display().to_string();
        let spec: DetectorSpec =
            serde_json::from_str(&text).map_err(|source| ModelError::AssetJson { asset: asset(), source })?;
        spec.validate(&asset())?;
        Ok(spec)
    }

    fn validate(&self, asset: &str) -> Result<()> {
        let bad = |reason: String| Err(ModelError::MalformedAsset { asset: asset.into(), reason });
        if self.format != FORMAT {
            return bad(format!("format {:?}, expected {FORMAT:?}", self.format));
        }
        let [w, h] = self.input.size;
        if !(1..=4096).contains(&w) || !(1..=4096).contains(&h) {
            return bad(format!("input.size {:?} out of 1..=4096", self.input.size));
        }
        if !["BGR", "RGB"].contains(&self.input.channels.as_str()) {
            return bad(format!("input.channels {:?}: expected BGR or RGB", self.input.channels));
        }
        if self.input.std.iter().any(|s| !(s.is_finite() && *s > 0.0)) || self.input.mean.iter().any(|m| !m.is_finite())
        {
            return bad("input.mean and input.std must be finite, std positive".into());
        }
        if self.levels.is_empty() || self.levels.iter().any(|l| l.stride == 0 || w % l.stride != 0 || h % l.stride != 0)
        {
            return bad(format!("levels: strides must divide the input size {w}x{h}"));
        }
        if !(2..=64).contains(&self.box_bins) {
            return bad(format!("box_bins {} out of 2..=64", self.box_bins));
        }
        if !(0.0..=1.0).contains(&self.centre_offset) {
            return bad(format!("centre_offset {} out of 0..=1", self.centre_offset));
        }
        if self.classes.is_empty() {
            return bad("no classes".into());
        }
        Ok(())
    }

    /// Cells of a level: (columns, rows).
    pub fn grid(&self, level: &Level) -> (usize, usize) {
        (self.input.size[0] / level.stride, self.input.size[1] / level.stride)
    }

    /// Each level's (scores, boxes) output indices, after checking names and sizes against the
    /// graph's signature.
    pub fn check_graph(&self, signature: &GraphSignature) -> Result<Vec<(usize, usize)>> {
        let bad = |reason: String| ModelError::Onnx { what: "detector graph".into(), reason };
        let [w, h] = self.input.size;
        if signature.input_dims != [3, h, w] {
            return Err(bad(format!("input dims {:?}, detector.json says [3, {h}, {w}]", signature.input_dims)));
        }
        let index = |name: &str, values: usize| -> Result<usize> {
            let i = signature
                .output_names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| bad(format!("no output {name:?} (it has {:?})", signature.output_names)))?;
            match signature.output_values[i] == values {
                true => Ok(i),
                false => {
                    Err(bad(format!("output {name:?} has {} values, expected {values}", signature.output_values[i])))
                }
            }
        };
        self.levels
            .iter()
            .map(|level| {
                let (cols, rows) = self.grid(level);
                let cells = cols * rows;
                Ok((index(&level.scores, cells * self.classes.len())?, index(&level.boxes, cells * 4 * self.box_bins)?))
            })
            .collect()
    }
}
