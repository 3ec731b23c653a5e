//! Loading the keypoint estimator's graph, int8 or float, as `int8_estimator` says
//! ([`Int8Mode`]); the choice and its reason are logged once, with the CPU.

use std::path::Path;

use sha2::Digest;

use crate::contract::QuantizedGraph;
use crate::contract::model_json::GraphIo;
use crate::error::{Result, io_error};
use crate::infer::cpu::CpuInt8;
use crate::infer::int8::{self, EstimatorChoice, Int8Mode, Int8Reason};
use crate::infer::{self, Backend, Graph, Threads};

/// The estimator graph of model directory `dir` that `mode` chooses, and why.
pub fn load(
    dir: &Path,
    io: &GraphIo,
    backend: Backend,
    threads: Threads,
    mode: Int8Mode,
) -> Result<(Box<dyn Graph>, EstimatorChoice)> {
    let float = || infer::load(&dir.join(&io.file), backend, threads);
    let cpu = CpuInt8::detect();
    let (graph, choice) = match usable_int8(dir, io, backend, mode)? {
        Err(reason) => (float()?, EstimatorChoice::float(reason)),
        Ok(quantized) => {
            let int8 = infer::load(&dir.join(&quantized.file), backend, threads)?;
            match (mode, int8::refusal(quantized, &cpu)) {
                (Int8Mode::On, _) => (int8, EstimatorChoice { int8: true, reason: Int8Reason::Forced }),
                (_, Some(reason)) => (float()?, EstimatorChoice::float(reason)),
                (_, None) => timed(int8, float()?)?,
            }
        }
    };
    tracing::info!(
        model = %dir.display(),
        graph = choice.graph_name(),
        reason = %choice.reason,
        cpu = %cpu.summary(),
        int8_dot_products = %cpu.dot,
        "keypoint estimator graph chosen"
    );
    Ok((graph, choice))
}

/// Keeps whichever graph the load-time timing chooses.
fn timed(mut int8: Box<dyn Graph>, mut float: Box<dyn Graph>) -> Result<(Box<dyn Graph>, EstimatorChoice)> {
    let choice = int8::by_timing(int8.as_mut(), float.as_mut())?;
    Ok((if choice.int8 { int8 } else { float }, choice))
}

/// The estimator's int8 graph when `mode` allows one, `backend` will be ONNX Runtime and the
/// graph was made from the float graph as it is now; otherwise why not (a stale one is warned).
fn usable_int8<'a>(
    dir: &Path,
    io: &'a GraphIo,
    backend: Backend,
    mode: Int8Mode,
) -> Result<std::result::Result<&'a QuantizedGraph, Int8Reason>> {
    if mode == Int8Mode::Off {
        return Ok(Err(Int8Reason::Disabled));
    }
    let Some(quantized) = &io.int8 else { return Ok(Err(Int8Reason::NoInt8Graph)) };
    let on_ort = match backend {
        Backend::Ort => true,
        Backend::Tract => false,
        Backend::Auto => infer::ort_backend::unavailable_reason().is_none(),
    };
    if !on_ort {
        return Ok(Err(Int8Reason::NotOnOnnxRuntime));
    }
    let float = dir.join(&io.file);
    let bytes = std::fs::read(&float).map_err(io_error(&float))?;
    let sha256 = format!("{:x}", sha2::Sha256::digest(&bytes));
    if sha256 != quantized.source_sha256 {
        tracing::warn!(
            graph = %float.display(),
            int8 = %quantized.file,
            "the int8 estimator was made from another float graph (model.json's source_sha256); running the float one"
        );
        return Ok(Err(Int8Reason::Stale));
    }
    Ok(Ok(quantized))
}
