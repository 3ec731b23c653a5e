//! One node serving several categories against one node per category, at the same load (the
//! node's `benches/categories.rs`): each process's memory, latency and CPU, and the table the
//! bench prints and `inn3d report` regenerates from its JSON.

use serde::{Deserialize, Serialize};

/// One measured process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessLoad {
    /// The model directories it serves (bundled names).
    pub models: Vec<String>,
    pub objects_per_frame: f64,
    /// Peak resident memory (`VmHWM`), MB.
    pub peak_rss_mb: f64,
    /// A frame's time in the node's core (crops, inference, tracks, messages), ms.
    pub p50_ms: f64,
    pub p90_ms: f64,
    pub cpu_ms_per_frame: f64,
    /// Every frame's time, in order (ms).
    #[serde(default)]
    pub frame_ms: Vec<f64>,
}

/// The whole run: the single-category processes ran at once, then the several-category one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CategoriesLoad {
    pub rate_hz: f64,
    pub frames: usize,
    /// ONNX Runtime's intra-op threads in every process.
    pub threads: usize,
    pub cpu: String,
    pub single: Vec<ProcessLoad>,
    pub multi: ProcessLoad,
}

impl CategoriesLoad {
    /// The p50 over frames of the time until every single-category process had answered the
    /// frame (they start each frame at the same instant).
    pub fn all_single_answers_p50_ms(&self) -> f64 {
        let mut last: Vec<f64> = (0..self.frames)
            .map(|k| self.single.iter().filter_map(|p| p.frame_ms.get(k).copied()).fold(f64::NAN, f64::max))
            .filter(|ms| ms.is_finite())
            .collect();
        last.sort_by(f64::total_cmp);
        last.get(last.len().saturating_sub(1) / 2).copied().unwrap_or(f64::NAN)
    }

    /// The title line, the per-process table and the comparison line.
    pub fn format_table(&self) -> String {
        let mut out = format!(
            "One node for {n} categories against {n} nodes, {} frames at {} Hz, {} inference threads each, {}\n",
            self.frames,
            self.rate_hz,
            self.threads,
            self.cpu,
            n = self.single.len()
        );
        out += "| process | models | objects per frame | peak RSS (MB) | p50 (ms) | p90 (ms) | CPU per frame (ms) |\n";
        out += "|---|---|---|---|---|---|---|\n";
        let row = |what: &str, p: &ProcessLoad| {
            format!(
                "| {what} | {} | {:.1} | {:.0} | {:.1} | {:.1} | {:.1} |\n",
                p.models.join(", "),
                p.objects_per_frame,
                p.peak_rss_mb,
                p.p50_ms,
                p.p90_ms,
                p.cpu_ms_per_frame
            )
        };
        for p in &self.single {
            out += &row("single-category node (all at once)", p);
        }
        out += &row("several-category node", &self.multi);
        let sum = |f: fn(&ProcessLoad) -> f64| self.single.iter().map(f).sum::<f64>();
        let slowest = self.single.iter().map(|p| p.p50_ms).fold(f64::NAN, f64::max);
        out += &format!(
            "\nMemory: {:.0} MB in one node against {:.0} MB in all ({:.2}×). p50: {:.1} ms against the slowest single node's {:.1} ms ({:.2}×) and {:.1} ms until every single node has answered a frame. CPU per frame: {:.1} ms against {:.1} ms in all.\n",
            self.multi.peak_rss_mb,
            sum(|p| p.peak_rss_mb),
            self.multi.peak_rss_mb / sum(|p| p.peak_rss_mb),
            self.multi.p50_ms,
            slowest,
            self.multi.p50_ms / slowest,
            self.all_single_answers_p50_ms(),
            self.multi.cpu_ms_per_frame,
            sum(|p| p.cpu_ms_per_frame),
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn process(models: &[&str], p50: f64, frame_ms: Vec<f64>) -> ProcessLoad {
        ProcessLoad {
            models: models.iter().map(|m| m.to_string()).collect(),
            objects_per_frame: 1.0,
            peak_rss_mb: 100.0,
            p50_ms: p50,
            p90_ms: p50,
            cpu_ms_per_frame: 10.0,
            frame_ms,
        }
    }

    #[test]
    fn a_frame_is_answered_when_the_last_single_node_is_done() {
        let run = CategoriesLoad {
            rate_hz: 10.0,
            frames: 3,
            threads: 2,
            cpu: "cpu".into(),
            single: vec![process(&["a"], 2.0, vec![1.0, 5.0, 2.0]), process(&["b"], 3.0, vec![4.0, 1.0, 3.0])],
            multi: ProcessLoad { peak_rss_mb: 150.0, ..process(&["a", "b"], 6.0, vec![]) },
        };
        // Per frame the later of the two: 4, 5, 3; their median is 4.
        assert_eq!(run.all_single_answers_p50_ms(), 4.0);
        let table = run.format_table();
        assert!(table.contains("| several-category node | a, b |"), "{table}");
        assert!(table.contains("150 MB in one node against 200 MB in all (0.75×)"), "{table}");
        assert!(table.contains("slowest single node's 3.0 ms (2.00×) and 4.0 ms"), "{table}");
    }
}
