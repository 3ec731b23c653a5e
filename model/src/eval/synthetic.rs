//! The paper's experiment "Comparing with an optimization-based method": the 3D interpreter and
//! Zhou-perp on the same synthetic test heatmaps (salt-and-pepper noise, perspective), 3D
//! keypoint error, azimuth error and time per sample.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{BaselineRow, SampleError, error_cells, summarise};
use crate::camera::SkeletonParams;
use crate::error::Result;
use crate::infer::Graph;
use crate::plot::{LinePlot, Series};
use crate::skeleton::Skeleton;
use crate::synth::{Generator, Sample, SynthConfig};

/// The comparison at every noise level.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Comparison {
    pub category: String,
    pub test_seed: u64,
    pub interpreter_backend: String,
    pub interpreter_batch: usize,
    pub interpreter: Vec<BaselineRow>,
    pub baseline: Vec<BaselineRow>,
}

/// The test samples of one noise level.
pub fn test_samples(
    skeleton: &Skeleton,
    synth: &SynthConfig,
    seed: u64,
    count: usize,
    noise: f64,
) -> Result<Vec<Sample>> {
    let generator = Generator::new(skeleton.clone(), SynthConfig { salt_pepper: noise, ..synth.clone() }, seed)?;
    (0..count as u64).into_par_iter().map(|i| generator.sample(i)).collect()
}

/// The interpreter graph (`params` output first) on `samples`, `batch` at a time. Time per
/// sample is the graph's run time divided by the batch; a non-finite output counts as a failure.
pub fn interpreter_row(
    skeleton: &Skeleton,
    graph: &mut dyn Graph,
    samples: &[Sample],
    noise: f64,
    batch: usize,
) -> Result<BaselineRow> {
    let k = skeleton.num_bases();
    let mut outputs = vec![Vec::new(); graph.output_names().len()];
    let mut input = Vec::with_capacity(batch * graph.input_values());
    let mut ok = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(batch.max(1)) {
        input.clear();
        for s in chunk {
            input.extend_from_slice(&s.heatmaps);
        }
        let t = Instant::now();
        graph.run(&input, chunk.len(), &mut outputs)?;
        let ms = t.elapsed().as_secs_f64() * 1e3 / chunk.len() as f64;
        let p = graph.output_values()[0];
        for (s, params) in chunk.iter().zip(outputs[0].chunks(p)) {
            let v: Vec<f64> = params.iter().map(|&x| x as f64).collect();
            let Ok(params) = SkeletonParams::from_vector(k, &v) else { continue };
            let Ok(y) = skeleton.shape(params.alpha.as_slice()) else { continue };
            ok.push(SampleError::of(&y, params.angles.azimuth, s, ms));
        }
    }
    Ok(summarise(noise, samples.len(), &ok))
}

/// Both methods side by side (what `inn3d eval synthetic` prints and the README shows).
pub fn format_comparison(c: &Comparison) -> String {
    let mut s = format!(
        "3D interpreter vs Zhou-perp on synthetic heatmaps, category {} ({} test samples per level, seed {})\n\
         | noise | method | 3D RMSE mean | 3D RMSE median | 3D RMSE aligned | 3D avg recall % | azimuth err mean ° | azimuth err median ° | azimuth acc@30° % | failed | ms/sample |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        c.category,
        c.interpreter.first().map_or(0, |r| r.samples),
        c.test_seed
    );
    for (i, b) in c.interpreter.iter().zip(&c.baseline) {
        for (name, r) in [("3D-INN interpreter", i), ("Zhou-perp", b)] {
            s += &format!(
                "| {:.2} | {name} | {} | {} | {:.4} |\n",
                r.noise,
                error_cells(r),
                r.failures,
                r.ms_per_sample
            );
        }
    }
    s
}

/// A metric of a row, for plotting.
type Metric = fn(&BaselineRow) -> f64;

/// The paper's figure: 3D error and azimuth error against the noise level, both methods.
pub fn write_comparison_plots(c: &Comparison, rmse_png: &Path, azimuth_png: &Path) -> Result<()> {
    let figures: [(&Path, &str, &str, Metric); 2] = [
        (rmse_png, "3D keypoint error", "mean 3D RMSE / diagonal", |r| r.rmse_3d_mean),
        (azimuth_png, "azimuth error", "median azimuth error (deg)", |r| r.azimuth_error_median_deg),
    ];
    for (path, what, y_label, metric) in figures {
        let line = |name: &str, rows: &[BaselineRow]| Series {
            name: name.into(),
            points: rows.iter().map(|r| (r.noise, metric(r))).collect(),
        };
        let series = [line("3D-INN interpreter", &c.interpreter), line("Zhou-perp", &c.baseline)];
        let title = format!("{}: {what} vs heatmap noise", c.category);
        LinePlot { title: &title, x_label: "salt-and-pepper level", y_label, log_y: false, series: &series }
            .write_png(path)?;
    }
    Ok(())
}
