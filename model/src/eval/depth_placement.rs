//! Metric poses placed by the size prior against poses scaled to aligned depth (the node's
//! `benches/depth.rs`): the translation error against the renders' metric truth, per model,
//! and the table the bench prints and `inn3d report` regenerates from its JSON.

use serde::{Deserialize, Serialize};

/// One model's objects, placed one way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementRow {
    /// The bundled model's name.
    pub model: String,
    /// `size prior`, or `depth <encoding>`.
    pub method: String,
    pub objects: usize,
    /// Objects the depth placed (the others kept the size prior: too few readings).
    pub depth_fitted: usize,
    /// |position − truth| of the skeleton's centroid, metres: median, mean, p90.
    pub translation_median_m: f64,
    pub translation_mean_m: f64,
    pub translation_p90_m: f64,
    /// Median |z − truth z|, metres, and median |placed size / true size − 1|.
    pub depth_median_m: f64,
    pub size_error_median: f64,
    /// Mean time of placing a frame's objects (the lift's pose step), milliseconds.
    pub pose_ms_mean: f64,
}

/// The whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthPlacement {
    pub cpu: String,
    pub frames: usize,
    /// The true sizes' spread about the prior (±), and the depth's noise and gaps.
    pub size_spread: f64,
    pub depth_noise: f64,
    pub depth_dropout: f64,
    pub rows: Vec<PlacementRow>,
}

impl DepthPlacement {
    /// The title line, the table, and per model the size prior's median translation error over
    /// the depth's.
    pub fn format_table(&self) -> String {
        let mut out = format!(
            "Translation error on {} rendered frames per model (true sizes ±{:.0} % about the prior; depth noise {:.0} %, {:.0} % gaps), {}\n",
            self.frames,
            self.size_spread * 100.0,
            self.depth_noise * 100.0,
            self.depth_dropout * 100.0,
            self.cpu
        );
        out += "| model | placed by | objects | depth-fitted | translation median (m) | mean (m) | p90 (m) | depth median (m) | size error median | pose step (ms) |\n";
        out += "|---|---|---|---|---|---|---|---|---|---|\n";
        for r in &self.rows {
            out += &format!(
                "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} % | {:.3} |\n",
                r.model,
                r.method,
                r.objects,
                r.depth_fitted,
                r.translation_median_m,
                r.translation_mean_m,
                r.translation_p90_m,
                r.depth_median_m,
                r.size_error_median * 100.0,
                r.pose_ms_mean
            );
        }
        let ratios: Vec<String> = self
            .rows
            .iter()
            .filter(|r| r.method == "size prior")
            .filter_map(|prior| {
                let depth = self.rows.iter().find(|r| r.model == prior.model && r.method != "size prior")?;
                let ratio = prior.translation_median_m / depth.translation_median_m.max(1e-12);
                Some(format!("{} {ratio:.1}×", prior.model))
            })
            .collect();
        if !ratios.is_empty() {
            out += &format!("\nMedian translation error, size prior over depth: {}.\n", ratios.join(", "));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_compares_each_model_with_and_without_depth_and_reads_back() {
        let row = |method: &str, median: f64| PlacementRow {
            model: "chair_photo".into(),
            method: method.into(),
            objects: 10,
            depth_fitted: if method == "size prior" { 0 } else { 9 },
            translation_median_m: median,
            translation_mean_m: median,
            translation_p90_m: median,
            depth_median_m: median,
            size_error_median: 0.1,
            pose_ms_mean: 0.01,
        };
        let run = DepthPlacement {
            cpu: "a CPU".into(),
            frames: 10,
            size_spread: 0.3,
            depth_noise: 0.01,
            depth_dropout: 0.02,
            rows: vec![row("size prior", 0.4), row("depth 16UC1", 0.1)],
        };
        let again: DepthPlacement = serde_json::from_str(&serde_json::to_string(&run).unwrap()).unwrap();
        assert_eq!(again, run);
        assert!(run.format_table().contains("size prior over depth: chair_photo 4.0×"), "{}", run.format_table());
    }
}
