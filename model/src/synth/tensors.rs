//! Synthetic samples as safetensors (a standard tensor file burn, PyTorch and numpy all read).
//!
//! Tensors (f32, row-major): `heatmaps [count, N, H, W]`, `keypoints_2d [count, N, 2]` (input
//! pixels), `keypoints_3d [count, N, 3]` (object frame), `alpha [count, K]`,
//! `angles [count, 3]` (elevation, azimuth, roll in radians), `translation [count, 3]`,
//! `inv_focal [count]`. Metadata: `category`, `seed`, `first_index`, `config` (JSON).

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use super::{Sample, SynthConfig};
use crate::error::{ModelError, Result};

/// A batch of samples in flat arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthTensors {
    pub category: String,
    pub seed: u64,
    pub first_index: u64,
    pub config: SynthConfig,
    pub count: usize,
    pub num_keypoints: usize,
    pub num_bases: usize,
    /// (width, height) of each heatmap.
    pub heatmap_size: [usize; 2],
    pub heatmaps: Vec<f32>,
    pub keypoints_2d: Vec<f32>,
    pub keypoints_3d: Vec<f32>,
    pub alpha: Vec<f32>,
    pub angles: Vec<f32>,
    pub translation: Vec<f32>,
    pub inv_focal: Vec<f32>,
}

impl SynthTensors {
    pub fn from_samples(
        category: &str,
        seed: u64,
        config: &SynthConfig,
        heatmap_size: [usize; 2],
        samples: &[Sample],
    ) -> SynthTensors {
        let f = |v: f64| v as f32;
        SynthTensors {
            category: category.to_string(),
            seed,
            first_index: samples.first().map_or(0, |s| s.index),
            config: config.clone(),
            count: samples.len(),
            num_keypoints: samples.first().map_or(0, |s| s.keypoints_2d.ncols()),
            num_bases: samples.first().map_or(0, |s| s.params.alpha.len()),
            heatmap_size,
            heatmaps: samples.iter().flat_map(|s| s.heatmaps.iter().copied()).collect(),
            keypoints_2d: samples.iter().flat_map(|s| s.keypoints_2d.iter().map(|&v| f(v))).collect(),
            keypoints_3d: samples.iter().flat_map(|s| s.keypoints_3d.iter().map(|&v| f(v))).collect(),
            alpha: samples.iter().flat_map(|s| s.params.alpha.iter().map(|&v| f(v))).collect(),
            angles: samples
                .iter()
                .flat_map(|s| {
                    let a = s.params.angles;
                    [a.elevation, a.azimuth, a.roll].map(f)
                })
                .collect(),
            translation: samples.iter().flat_map(|s| s.params.translation.iter().map(|&v| f(v))).collect(),
            inv_focal: samples.iter().map(|s| f(s.params.inv_focal)).collect(),
        }
    }

    fn shapes(&self) -> Vec<(&'static str, Vec<usize>, &[f32])> {
        let (c, n, k) = (self.count, self.num_keypoints, self.num_bases);
        let [w, h] = self.heatmap_size;
        vec![
            ("heatmaps", vec![c, n, h, w], &self.heatmaps),
            ("keypoints_2d", vec![c, n, 2], &self.keypoints_2d),
            ("keypoints_3d", vec![c, n, 3], &self.keypoints_3d),
            ("alpha", vec![c, k], &self.alpha),
            ("angles", vec![c, 3], &self.angles),
            ("translation", vec![c, 3], &self.translation),
            ("inv_focal", vec![c], &self.inv_focal),
        ]
    }
}

fn tensor_err(path: &Path, reason: impl ToString) -> ModelError {
    ModelError::Tensor { path: path.to_path_buf(), reason: reason.to_string() }
}

pub fn write_safetensors(t: &SynthTensors, path: &Path) -> Result<()> {
    let shapes = t.shapes();
    let bytes: Vec<Vec<u8>> = shapes.iter().map(|(_, _, d)| d.iter().flat_map(|v| v.to_le_bytes()).collect()).collect();
    let views = shapes
        .iter()
        .zip(&bytes)
        .map(|((name, shape, _), b)| TensorView::new(Dtype::F32, shape.clone(), b).map(|v| (*name, v)))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| tensor_err(path, e))?;
    let meta = HashMap::from([
        ("category".to_string(), t.category.clone()),
        ("seed".to_string(), t.seed.to_string()),
        ("first_index".to_string(), t.first_index.to_string()),
        ("config".to_string(), serde_json::to_string(&t.config).expect("config serialises")),
    ]);
    safetensors::serialize_to_file(views, Some(meta), path).map_err(|e| tensor_err(path, e))
}

pub fn read_safetensors(path: &Path) -> Result<SynthTensors> {
    let buf = std::fs::read(path).map_err(|source| ModelError::Io { path: path.to_path_buf(), source })?;
    let st = SafeTensors::deserialize(&buf).map_err(|e| tensor_err(path, e))?;
    let (_, header) = SafeTensors::read_metadata(&buf).map_err(|e| tensor_err(path, e))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let get = |k: &str| meta.get(k).cloned().ok_or_else(|| tensor_err(path, format!("metadata has no {k:?}")));
    let read = |name: &str| -> Result<(Vec<usize>, Vec<f32>)> {
        let v = st.tensor(name).map_err(|e| tensor_err(path, format!("{name}: {e}")))?;
        if v.dtype() != Dtype::F32 {
            return Err(tensor_err(path, format!("{name} is {:?}, expected F32", v.dtype())));
        }
        let data = v.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        Ok((v.shape().to_vec(), data))
    };
    let (hs, heatmaps) = read("heatmaps")?;
    let (as_, alpha) = read("alpha")?;
    if hs.len() != 4 || as_.len() != 2 {
        return Err(tensor_err(path, format!("heatmaps {hs:?} / alpha {as_:?} have the wrong rank")));
    }
    let parse_u64 = |k: &str| -> Result<u64> { get(k)?.parse().map_err(|e| tensor_err(path, format!("{k}: {e}"))) };
    let t = SynthTensors {
        category: get("category")?,
        seed: parse_u64("seed")?,
        first_index: parse_u64("first_index")?,
        config: serde_json::from_str(&get("config")?).map_err(|e| tensor_err(path, format!("config: {e}")))?,
        count: hs[0],
        num_keypoints: hs[1],
        num_bases: as_[1],
        heatmap_size: [hs[3], hs[2]],
        heatmaps,
        keypoints_2d: read("keypoints_2d")?.1,
        keypoints_3d: read("keypoints_3d")?.1,
        alpha,
        angles: read("angles")?.1,
        translation: read("translation")?.1,
        inv_focal: read("inv_focal")?.1,
    };
    for (name, shape, data) in t.shapes() {
        if shape.iter().product::<usize>() != data.len() {
            return Err(tensor_err(path, format!("{name} holds {} values, expected shape {shape:?}", data.len())));
        }
    }
    Ok(t)
}
