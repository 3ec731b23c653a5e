//! Arguments shared by several commands (render, synthetic-data and refinement settings), their value parsers, and the progress bar.

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use inn3d_model::infer::int8::Int8Mode;
use inn3d_model::meshes::MeshSplit;
use inn3d_model::refine::Refinement;
use inn3d_model::render::{self, RenderConfig};
use inn3d_model::synth::SynthConfig;
use std::path::PathBuf;

/// Which keypoint-estimator graph runs (`predict`, `eval rendered`, the apps).
#[derive(Args, Clone, Copy)]
pub struct EstimatorArgs {
    /// When the estimator runs its int8 graph: auto (where it is safe, no less accurate and faster
    /// on this CPU; the choice is logged), true or false.
    #[arg(long, default_value = "auto")]
    pub int8_estimator: Int8Mode,
    /// The float graph even where the model has an int8 one (`--int8-estimator false`).
    #[arg(long, conflicts_with = "int8_estimator")]
    pub float_estimator: bool,
}

impl EstimatorArgs {
    pub fn mode(&self) -> Int8Mode {
        if self.float_estimator { Int8Mode::Off } else { self.int8_estimator }
    }
}

/// Settings of the refinement after the interpreter (default: `Refinement::default()`).
#[derive(Args, Clone)]
pub struct RefineArgs {
    /// Levenberg–Marquardt steps at most.
    #[arg(long)]
    pub refine_iterations: Option<usize>,
    /// Weight of the prior towards the interpreter's answer (px² per squared deviation).
    #[arg(long)]
    pub refine_prior_weight: Option<f64>,
    /// Let the parameters leave the category's ranges.
    #[arg(long)]
    pub refine_unbounded: bool,
}

impl RefineArgs {
    pub fn refinement(&self) -> Refinement {
        let d = Refinement::default();
        Refinement {
            iterations: self.refine_iterations.unwrap_or(d.iterations),
            prior_weight: self.refine_prior_weight.unwrap_or(d.prior_weight),
            bounded: !self.refine_unbounded,
            ..d
        }
    }
}

/// How renders are drawn (`render`, `train` stages 1 and 3, `eval rendered`): changes to the
/// default renders (stick figures, exact crops: what every estimator but the mesh-trained ones
/// saw), or for `train --preset full` to the category config's `[renders]`.
#[derive(Args, Clone)]
pub struct RenderArgs {
    /// Probability of solid panels (seat, back, table top, car body) between the keypoints.
    #[arg(long)]
    pub panels: Option<f64>,
    /// Probability that a four-legged chair is drawn as a cantilever armchair (bent side frames
    /// and a thick cushion, as IKEA's POANG) instead of its stick figure.
    #[arg(long)]
    pub cantilever: Option<f64>,
    /// Probability of a table standing in front of the object.
    #[arg(long)]
    pub table_occluders: Option<f64>,
    /// Crops like a detector's boxes: objects shifted, scaled, some cut at the frame
    /// (`--detector-boxes false` turns off what a category config's `[renders]` turned on).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    pub detector_boxes: Option<bool>,
    /// A mesh library (`inn3d meshes import`): real furniture meshes in place of the stick figure.
    #[arg(long)]
    pub meshes: Option<PathBuf>,
    /// Which of the library's meshes: train (default), or the held-out test meshes.
    #[arg(long)]
    pub mesh_split: Option<MeshSplit>,
    /// Probability that a render is one of the meshes (default 1 with --meshes; 0: none).
    #[arg(long)]
    pub mesh_probability: Option<f64>,
    /// A folder of real photos (PNG/JPEG) drawn behind the objects (`scripts/fetch-backgrounds`);
    /// a folder that is missing or holds none falls back to procedural backgrounds, with a warning.
    #[arg(long)]
    pub background_photos: Option<PathBuf>,
    /// Probability that a render's background is one of the photos (default 0.5; 0: none).
    #[arg(long)]
    pub background_photo_probability: Option<f64>,
}

impl RenderArgs {
    pub fn changes(&self) -> render::RenderChanges {
        render::RenderChanges {
            panel_probability: self.panels,
            cantilever_probability: self.cantilever,
            table_occluder_probability: self.table_occluders,
            detector_boxes: self.detector_boxes,
            meshes: self.meshes.clone(),
            mesh_split: self.mesh_split,
            mesh_probability: self.mesh_probability,
            background_photos: self.background_photos.clone(),
            background_photo_probability: self.background_photo_probability,
        }
    }

    /// The default render config with these changes.
    pub fn config(&self) -> Result<RenderConfig> {
        Ok(self.changes().apply(RenderConfig::default())?)
    }
}

#[derive(Args, Clone)]
pub struct SynthArgs {
    /// Parallel projection (1/f = 0) instead of the category's focal range.
    #[arg(long)]
    pub weak: bool,
    /// Heatmap size WxH in cells (default: input size / 8).
    #[arg(long, value_parser = parse_size)]
    pub heatmap: Option<[usize; 2]>,
    /// Standard deviation of the 3D perturbation as a fraction of the diagonal.
    #[arg(long, default_value_t = 0.01)]
    pub perturbation: f64,
    /// Elevation range in degrees, LO,HI (default: the category's).
    #[arg(long, value_parser = parse_range_deg)]
    pub elevation: Option<[f64; 2]>,
    /// In-plane rotation range in degrees, LO,HI (default: the category's).
    #[arg(long, value_parser = parse_range_deg)]
    pub roll: Option<[f64; 2]>,
}

impl SynthArgs {
    pub fn config(&self, noise: f64) -> SynthConfig {
        SynthConfig {
            heatmap_size: self.heatmap,
            perturbation: self.perturbation,
            salt_pepper: noise,
            perspective: !self.weak,
            elevation: self.elevation,
            roll: self.roll,
            ..SynthConfig::default()
        }
    }
}

pub fn parse_size(s: &str) -> std::result::Result<[usize; 2], String> {
    let (w, h) = s.split_once('x').ok_or("expected WxH, e.g. 40x30")?;
    Ok([w.parse().map_err(|e| format!("{e}"))?, h.parse().map_err(|e| format!("{e}"))?])
}

pub fn parse_box(s: &str) -> std::result::Result<[f64; 4], String> {
    let v: Vec<f64> =
        s.split(',').map(|t| t.trim().parse::<f64>().map_err(|e| format!("{t:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, w, h] if w > 0.0 && h > 0.0 => Ok([x, y, w, h]),
        [_, _, _, _] => Err("width and height must be positive".into()),
        _ => Err("expected X,Y,W,H (top-left corner, pixels)".into()),
    }
}

pub fn parse_rename(s: &str) -> std::result::Result<(String, String), String> {
    let (from, to) = s.split_once('=').ok_or("expected NAME=VALUE")?;
    Ok((from.trim().to_string(), to.trim().to_string()))
}

pub fn parse_range_deg(s: &str) -> std::result::Result<[f64; 2], String> {
    let (a, b) = s.split_once(',').ok_or("expected LO,HI in degrees")?;
    let p = |v: &str| v.trim().parse::<f64>().map(f64::to_radians).map_err(|e| format!("{v:?}: {e}"));
    Ok([p(a)?, p(b)?])
}

pub fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({per_sec}, ETA {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// The command as typed, with the program named `inn3d` wherever its binary lives.
pub fn command_line() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "inn3d".into();
    }
    args.join(" ")
}
