//! Evaluation runs shared by the CLI, the benchmarks and the tests.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::baseline::{self, BaselineConfig};
use crate::error::Result;
use crate::heatmap::HeatmapGeometry;
use crate::metrics;
use crate::skeleton::Skeleton;
use crate::synth::{Generator, Sample, SynthConfig};

pub mod azimuth_confusion;
pub mod depth_placement;
pub mod process_load;
pub mod rendered;
pub mod steadiness;
pub mod synthetic;

/// One row of `inn3d eval baseline`: Zhou-perp on `samples` synthetic heatmaps at one noise level.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BaselineRow {
    pub noise: f64,
    pub samples: usize,
    /// Samples the baseline could not fit (counted, left out of the averages).
    pub failures: usize,
    /// 3D keypoint RMSE in units of the ground-truth diagonal, mean and median.
    pub rmse_3d_mean: f64,
    pub rmse_3d_median: f64,
    /// The same after similarity alignment.
    pub rmse_3d_aligned_mean: f64,
    /// Average recall (%) over RMSE thresholds 0–0.5.
    pub rmse_3d_average_recall: f64,
    pub azimuth_error_mean_deg: f64,
    pub azimuth_error_median_deg: f64,
    /// Percentage of samples with azimuth error ≤ 30°.
    pub azimuth_accuracy_30: f64,
    /// Mean single-thread wall time of one fit, milliseconds.
    pub ms_per_sample: f64,
}

/// One sample's errors.
#[derive(Debug, Clone, Copy)]
pub struct SampleError {
    pub rmse: f64,
    pub rmse_aligned: f64,
    pub azimuth_deg: f64,
    pub ms: f64,
}

impl SampleError {
    /// Errors of a prediction (3D keypoints in the object frame, azimuth) against a sample.
    pub fn of(pred_3d: &nalgebra::Matrix3xX<f64>, azimuth: f64, sample: &Sample, ms: f64) -> SampleError {
        SampleError {
            rmse: metrics::keypoint_rmse(pred_3d, &sample.keypoints_3d),
            rmse_aligned: metrics::keypoint_rmse_aligned(pred_3d, &sample.keypoints_3d),
            azimuth_deg: metrics::azimuth_error_deg(azimuth, sample.params.angles.azimuth),
            ms,
        }
    }
}

/// Summarises `count` attempts of which `ok` succeeded.
pub fn summarise(noise: f64, count: usize, ok: &[SampleError]) -> BaselineRow {
    let col = |f: fn(&SampleError) -> f64| ok.iter().map(f).collect::<Vec<f64>>();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let (rmse, aligned, az, ms) = (col(|o| o.rmse), col(|o| o.rmse_aligned), col(|o| o.azimuth_deg), col(|o| o.ms));
    BaselineRow {
        noise,
        samples: count,
        failures: count - ok.len(),
        rmse_3d_mean: mean(&rmse),
        rmse_3d_median: metrics::median(&rmse),
        rmse_3d_aligned_mean: mean(&aligned),
        rmse_3d_average_recall: metrics::average_recall(&rmse, &metrics::rmse_thresholds()),
        azimuth_error_mean_deg: mean(&az),
        azimuth_error_median_deg: metrics::median(&az),
        azimuth_accuracy_30: 100.0 * az.iter().filter(|&&a| a <= 30.0).count() as f64 / az.len().max(1) as f64,
        ms_per_sample: mean(&ms),
    }
}

/// The Zhou-perp baseline with its settings, for one skeleton.
pub struct Baseline<'a> {
    pub skeleton: &'a Skeleton,
    pub config: &'a BaselineConfig,
}

impl Baseline<'_> {
    /// Runs the baseline on the same `count` samples (seed `seed`) at every salt-and-pepper level.
    /// `progress` is called once per finished sample.
    pub fn table(
        &self,
        synth: &SynthConfig,
        seed: u64,
        count: usize,
        noise_levels: &[f64],
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<BaselineRow>> {
        noise_levels
            .iter()
            .map(|&noise| {
                let cfg = SynthConfig { salt_pepper: noise, ..synth.clone() };
                let generator = Generator::new(self.skeleton.clone(), cfg, seed)?;
                // A sample that cannot be generated counts as a failure of this row.
                let samples: Vec<Sample> = (0..count as u64)
                    .into_par_iter()
                    .filter_map(|i| {
                        let s = generator.sample(i).ok();
                        if s.is_none() {
                            progress();
                        }
                        s
                    })
                    .collect();
                Ok(self.row(&generator.geometry(), &samples, noise, count, progress))
            })
            .collect()
    }

    /// The baseline on given `samples` of one noise level, out of `count` attempted; `progress`
    /// is called once per sample.
    pub fn row(
        &self,
        geometry: &HeatmapGeometry,
        samples: &[Sample],
        noise: f64,
        count: usize,
        progress: &(dyn Fn() + Sync),
    ) -> BaselineRow {
        let ok: Vec<SampleError> = samples
            .par_iter()
            .filter_map(|s| {
                let t = Instant::now();
                let fit = baseline::fit_heatmaps(self.skeleton, &s.heatmaps, geometry, self.config).ok();
                let ms = t.elapsed().as_secs_f64() * 1e3;
                progress();
                fit.map(|fit| SampleError::of(&fit.keypoints_3d, fit.params.angles.azimuth, s, ms))
            })
            .collect();
        summarise(noise, count, &ok)
    }
}

/// The table as fixed-width text (what the CLI prints and the README shows).
pub fn format_baseline_table(category: &str, rows: &[BaselineRow]) -> String {
    let mut s = format!(
        "Zhou-perp baseline on synthetic heatmaps, category {category}\n\
         | noise | samples | failed | 3D RMSE mean | 3D RMSE median | 3D RMSE aligned | 3D avg recall % | azimuth err mean ° | azimuth err median ° | azimuth acc@30° % | ms/sample |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        s += &format!(
            "| {:.2} | {} | {} | {} | {:.2} |\n",
            r.noise,
            r.samples,
            r.failures,
            error_cells(r),
            r.ms_per_sample
        );
    }
    s
}

/// The seven error columns of a row (3D RMSE mean, median, aligned, average recall; azimuth
/// error mean, median, accuracy at 30°), as table cells.
pub fn error_cells(r: &BaselineRow) -> String {
    format!(
        "{:.4} | {:.4} | {:.4} | {:.1} | {:.1} | {:.1} | {:.1}",
        r.rmse_3d_mean,
        r.rmse_3d_median,
        r.rmse_3d_aligned_mean,
        r.rmse_3d_average_recall,
        r.azimuth_error_mean_deg,
        r.azimuth_error_median_deg,
        r.azimuth_accuracy_30
    )
}
