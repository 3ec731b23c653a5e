//! What this CPU does with int8 dot products, which decides whether an int8 graph is safe here.
//!
//! ONNX Runtime's u8×s8 kernels on x86 without VNNI (SSE4.1, AVX2, AVX-512 without VNNI) multiply
//! with `vpmaddubsw`, whose pairwise sums are 16-bit and saturate: with full 8-bit weights the
//! results drift, most in networks with few redundant channels such as EfficientNet-Lite (ONNX
//! Runtime's quantization docs, "When and why do I need to try U8U8?"). VNNI (`vpdpbusd`) sums into
//! 32 bits and does not saturate; neither do 7-bit weights (`reduce_range`) nor u8×u8 kernels.

use std::fmt;

/// The environment variable that makes [`CpuInt8::detect`] report an x86 CPU without VNNI: the
/// int8 choice and its tests then behave as on an AVX2-only machine, whatever this one has.
pub const FORCE_NO_VNNI_ENV: &str = "INN3D_CPU_NO_VNNI";

/// How a CPU computes ONNX Runtime's u8×s8 dot products.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Int8Dot {
    /// x86 with AVX-512 VNNI or AVX-VNNI: 32-bit sums, no saturation.
    Vnni,
    /// x86 without VNNI: 16-bit intermediate sums that saturate with 8-bit weights.
    Saturating,
    /// Not x86 (e.g. Arm's widening multiply-accumulate): no 16-bit saturation.
    NotX86,
}

impl fmt::Display for Int8Dot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Int8Dot::Vnni => "VNNI (no saturation)",
            Int8Dot::Saturating => "x86 without VNNI (16-bit sums saturate)",
            Int8Dot::NotX86 => "not x86 (no 16-bit saturation)",
        })
    }
}

/// This CPU as the int8 choice sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CpuInt8 {
    /// `lscpu`'s model name (from /proc/cpuinfo; `unknown` where there is none).
    pub model_name: String,
    /// The instruction sets that matter for int8 kernels, as /proc/cpuinfo names them.
    pub flags: Vec<&'static str>,
    pub dot: Int8Dot,
    /// Whether [`FORCE_NO_VNNI_ENV`] hid this CPU's VNNI.
    pub forced_no_vnni: bool,
}

impl CpuInt8 {
    /// Reads this CPU's features, honouring [`FORCE_NO_VNNI_ENV`].
    pub fn detect() -> CpuInt8 {
        let forced_no_vnni = std::env::var_os(FORCE_NO_VNNI_ENV).is_some_and(|v| !v.is_empty() && v != "0");
        let (flags, has_vnni, x86) = x86_flags();
        let dot = match (x86, has_vnni && !forced_no_vnni) {
            (false, _) => Int8Dot::NotX86,
            (true, true) => Int8Dot::Vnni,
            (true, false) => Int8Dot::Saturating,
        };
        CpuInt8 { model_name: model_name(), flags, dot, forced_no_vnni }
    }

    /// One line for logs and `/diagnostics`: the model name and the int8-relevant flags.
    pub fn summary(&self) -> String {
        let forced = if self.forced_no_vnni { format!(", VNNI hidden by {FORCE_NO_VNNI_ENV}") } else { String::new() };
        format!("{} [{}]{forced}", self.model_name, self.flags.join(" "))
    }
}

#[cfg(target_arch = "x86_64")]
fn x86_flags() -> (Vec<&'static str>, bool, bool) {
    use std::arch::is_x86_feature_detected as has;
    let known = [
        ("sse4_1", has!("sse4.1")),
        ("avx2", has!("avx2")),
        ("avx512f", has!("avx512f")),
        ("avx512bw", has!("avx512bw")),
        ("avx512_vnni", has!("avx512vnni")),
        ("avx_vnni", has!("avxvnni")),
    ];
    let vnni = has!("avx512vnni") || has!("avxvnni");
    (known.into_iter().filter(|(_, on)| *on).map(|(name, _)| name).collect(), vnni, true)
}

#[cfg(not(target_arch = "x86_64"))]
fn x86_flags() -> (Vec<&'static str>, bool, bool) {
    (Vec::new(), false, false)
}

fn model_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_names_the_cpu_and_its_int8_flags() {
        let cpu = CpuInt8::detect();
        assert!(!cpu.model_name.is_empty());
        assert!(cpu.summary().starts_with(&cpu.model_name));
        if cpu.dot == Int8Dot::Vnni {
            assert!(cpu.flags.iter().any(|f| f.ends_with("vnni")));
        }
    }
}
