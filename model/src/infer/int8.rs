//! Which keypoint-estimator graph runs, int8 or float (`int8_estimator: auto|true|false`).
//!
//! `auto` runs the int8 graph only where it is safe on this CPU ([`super::cpu`]: VNNI, or a graph
//! quantized so that it cannot saturate), where the model card's measurements on this kind of CPU
//! show it no less accurate than float, and where a one-off timing at load shows it faster.
//! Otherwise the float graph: never slower, never less accurate.

use std::fmt;
use std::time::Instant;

use super::Graph;
use super::cpu::{CpuInt8, Int8Dot};
use crate::contract::QuantizedGraph;
use crate::error::{ModelError, Result};

/// `int8_estimator`: how the int8 graph is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Int8Mode {
    /// Where it is safe, as accurate and faster on this CPU (the default).
    #[default]
    Auto,
    /// Wherever a usable int8 graph exists and ONNX Runtime runs it.
    On,
    /// Always the float graph.
    Off,
}

impl std::str::FromStr for Int8Mode {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Int8Mode> {
        match s {
            "auto" => Ok(Int8Mode::Auto),
            "true" | "on" => Ok(Int8Mode::On),
            "false" | "off" => Ok(Int8Mode::Off),
            other => Err(ModelError::InvalidConfig(format!("int8_estimator {other:?}: expected auto, true or false"))),
        }
    }
}

/// Why the estimator runs the graph it runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Int8Reason {
    /// `int8_estimator: true`.
    Forced,
    /// `int8_estimator: false`.
    Disabled,
    /// The model directory has no int8 graph.
    NoInt8Graph,
    /// tract runs the graphs (it plans no int8 graphs).
    NotOnOnnxRuntime,
    /// The int8 graph was made from another float graph (model.json's `source_sha256`).
    Stale,
    /// 8-bit weights on an x86 CPU without VNNI: its dot products saturate.
    Saturates,
    /// The model card measured the int8 graph less accurate than float on this kind of CPU.
    LessAccurate { float: f64, int8: f64 },
    /// Timed at load, the int8 graph was not faster (median ms of one crop).
    NotFaster { int8_ms: f64, float_ms: f64 },
    /// Timed at load, the int8 graph was faster (median ms of one crop).
    Faster { int8_ms: f64, float_ms: f64 },
}

impl fmt::Display for Int8Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Int8Reason::Forced => write!(f, "int8_estimator is true"),
            Int8Reason::Disabled => write!(f, "int8_estimator is false"),
            Int8Reason::NoInt8Graph => write!(f, "the model has no int8 graph"),
            Int8Reason::NotOnOnnxRuntime => write!(f, "tract runs no int8 graphs"),
            Int8Reason::Stale => write!(f, "the int8 graph was made from another float graph"),
            Int8Reason::Saturates => write!(f, "8-bit weights saturate on x86 without VNNI"),
            Int8Reason::LessAccurate { float, int8 } => {
                write!(f, "the model card measured int8 {int8:.3} against float {float:.3} on this kind of CPU")
            }
            Int8Reason::NotFaster { int8_ms, float_ms } => {
                write!(f, "int8 not faster at load ({int8_ms:.2} ms against float {float_ms:.2} ms)")
            }
            Int8Reason::Faster { int8_ms, float_ms } => {
                write!(f, "int8 faster at load ({int8_ms:.2} ms against float {float_ms:.2} ms)")
            }
        }
    }
}

/// The estimator graph chosen, and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorChoice {
    pub int8: bool,
    pub reason: Int8Reason,
}

impl EstimatorChoice {
    pub fn float(reason: Int8Reason) -> EstimatorChoice {
        EstimatorChoice { int8: false, reason }
    }

    /// `int8` or `float`, as `/diagnostics` and `inn3d predict`'s JSON say it.
    pub fn graph_name(&self) -> &'static str {
        if self.int8 { "int8" } else { "float" }
    }
}

/// A measured metric on which an int8 graph may lose at most this much (as a fraction, e.g. PCK)
/// to its float graph before `auto` refuses it: one point, the run-to-run spread of the rendered
/// test set's PCK.
pub const ACCURACY_TOLERANCE: f64 = 0.01;

/// Whether the int8 graph is safe on `cpu` and its model card allows it; `None`: go on to time it.
pub fn refusal(graph: &QuantizedGraph, cpu: &CpuInt8) -> Option<Int8Reason> {
    if cpu.dot == Int8Dot::Saturating && !graph.scheme.survives_saturation() {
        return Some(Int8Reason::Saturates);
    }
    graph
        .measured
        .iter()
        .filter(|m| m.dot == cpu.dot)
        .find(|m| m.int8 < m.float - ACCURACY_TOLERANCE)
        .map(|m| Int8Reason::LessAccurate { float: m.float, int8: m.int8 })
}

/// Runs of each graph in the load-time timing (after one warm-up run each): the median of these.
const TIMED_RUNS: usize = 7;

/// Times one crop through each graph and keeps int8 where it is faster by at least 5 % (less is
/// within the noise of a few runs, and float is then the safer choice). The two graphs' runs
/// alternate, so that a burst of load from another process slows both alike.
pub fn by_timing(int8: &mut dyn Graph, float: &mut dyn Graph) -> Result<EstimatorChoice> {
    let (mut int8_runs, mut float_runs) = (Timed::new(int8)?, Timed::new(float)?);
    for _ in 0..TIMED_RUNS {
        int8_runs.run()?;
        float_runs.run()?;
    }
    let (int8_ms, float_ms) = (int8_runs.median_ms(), float_runs.median_ms());
    Ok(if int8_ms < 0.95 * float_ms {
        EstimatorChoice { int8: true, reason: Int8Reason::Faster { int8_ms, float_ms } }
    } else {
        EstimatorChoice::float(Int8Reason::NotFaster { int8_ms, float_ms })
    })
}

/// One graph's timed runs on a grey crop.
struct Timed<'a> {
    graph: &'a mut dyn Graph,
    input: Vec<f32>,
    outputs: Vec<Vec<f32>>,
    ms: Vec<f64>,
}

impl<'a> Timed<'a> {
    /// Ready to time `graph`, after one untimed warm-up run.
    fn new(graph: &'a mut dyn Graph) -> Result<Timed<'a>> {
        let input = vec![0.5f32; graph.input_values()];
        let mut outputs = vec![Vec::new(); graph.output_names().len()];
        graph.run(&input, 1, &mut outputs)?;
        Ok(Timed { graph, input, outputs, ms: Vec::with_capacity(TIMED_RUNS) })
    }

    fn run(&mut self) -> Result<()> {
        let start = Instant::now();
        self.graph.run(&self.input, 1, &mut self.outputs)?;
        self.ms.push(start.elapsed().as_secs_f64() * 1e3);
        Ok(())
    }

    fn median_ms(&mut self) -> f64 {
        self.ms.sort_by(f64::total_cmp);
        self.ms[self.ms.len() / 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::{Int8Measurement, QuantScheme};

    fn cpu(dot: Int8Dot) -> CpuInt8 {
        CpuInt8 { model_name: "test".into(), flags: vec![], dot, forced_no_vnni: false }
    }

    fn graph(scheme: QuantScheme, measured: Vec<Int8Measurement>) -> QuantizedGraph {
        QuantizedGraph { file: "k.onnx".into(), source_sha256: "0".into(), method: String::new(), scheme, measured }
    }

    fn measurement(dot: Int8Dot, float: f64, int8: f64) -> Int8Measurement {
        Int8Measurement { dot, cpu: "test".into(), set: "rendered PCK@0.1".into(), float, int8 }
    }

    #[test]
    fn eight_bit_weights_are_refused_only_where_dot_products_saturate() {
        let plain = graph(QuantScheme::U8S8, vec![]);
        assert_eq!(refusal(&plain, &cpu(Int8Dot::Saturating)), Some(Int8Reason::Saturates));
        assert_eq!(refusal(&plain, &cpu(Int8Dot::Vnni)), None);
        assert_eq!(refusal(&plain, &cpu(Int8Dot::NotX86)), None);
        for safe in [QuantScheme::U8S8ReduceRange, QuantScheme::U8U8] {
            assert_eq!(refusal(&graph(safe, vec![]), &cpu(Int8Dot::Saturating)), None, "{safe:?}");
        }
    }

    #[test]
    fn a_measured_loss_on_this_kind_of_cpu_refuses_int8() {
        let measured = vec![measurement(Int8Dot::Saturating, 0.60, 0.55), measurement(Int8Dot::Vnni, 0.60, 0.60)];
        let g = graph(QuantScheme::U8S8ReduceRange, measured);
        assert_eq!(refusal(&g, &cpu(Int8Dot::Saturating)), Some(Int8Reason::LessAccurate { float: 0.60, int8: 0.55 }));
        assert_eq!(refusal(&g, &cpu(Int8Dot::Vnni)), None);
        let within = graph(QuantScheme::U8S8ReduceRange, vec![measurement(Int8Dot::Saturating, 0.60, 0.595)]);
        assert_eq!(refusal(&within, &cpu(Int8Dot::Saturating)), None);
    }

    #[test]
    fn modes_parse_from_the_parameter_values() {
        assert_eq!("auto".parse::<Int8Mode>().unwrap(), Int8Mode::Auto);
        assert_eq!("true".parse::<Int8Mode>().unwrap(), Int8Mode::On);
        assert_eq!("false".parse::<Int8Mode>().unwrap(), Int8Mode::Off);
        assert!("yes".parse::<Int8Mode>().is_err());
    }
}
