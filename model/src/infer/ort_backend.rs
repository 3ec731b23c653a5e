//! ONNX Runtime through `ort` with `load-dynamic`: no download at build time; the shared library
//! is found at run time (`ORT_DYLIB_PATH`, else the PyPI `onnxruntime` wheel of a Python on the
//! machine, else the system's library path).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::TensorRef;

use super::{Graph, GraphSignature, check_input};
use crate::error::{ModelError, Result};

/// A failure of ONNX Runtime itself, kept as the source.
fn ort_failed(doing: &str) -> impl FnOnce(ort::Error) -> ModelError + '_ {
    move |e| ModelError::Inference { backend: "ort".into(), reason: doing.into(), source: Some(Box::new(e)) }
}

/// A failure described in words (session-builder errors hold the builder and cannot cross
/// threads, so only their text is kept).
fn ort_error(reason: impl std::fmt::Display) -> ModelError {
    ModelError::Inference { backend: "ort".into(), reason: reason.to_string(), source: None }
}

/// The process-wide ONNX Runtime environment (ort allows one), or why it could not be made.
static ENVIRONMENT: OnceLock<std::result::Result<ort::environment::Environment, Unavailable>> = OnceLock::new();

/// Why ONNX Runtime cannot be used in this process (kept for the process's life, so only the
/// text of ort's errors is kept: they do not all cross threads).
#[derive(Debug, Clone, thiserror::Error)]
pub enum Unavailable {
    #[error("no onnxruntime library found (set ORT_DYLIB_PATH, or `pip install onnxruntime`)")]
    NoLibrary,
    #[error("loading onnxruntime from {}: {reason}", library.display())]
    Load { library: PathBuf, reason: String },
    #[error("onnxruntime environment: {0}")]
    Environment(String),
}

/// Where `libonnxruntime.so` is: `ORT_DYLIB_PATH`; then the `onnxruntime` package of the
/// project's `.venv`, `$VIRTUAL_ENV` or `python3`; `None` if none has it.
pub fn find_onnxruntime() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).filter(|p| p.exists()) {
        return Some(p);
    }
    let mut pythons: Vec<PathBuf> = Vec::new();
    if let Some(v) = std::env::var_os("VIRTUAL_ENV") {
        pythons.push(PathBuf::from(v).join("bin/python3"));
    }
    // The venv `.ci/run` and the README create at the workspace root.
    let mut dir = std::env::current_dir().ok();
    while let Some(d) = dir {
        pythons.push(d.join(".venv/bin/python3"));
        dir = d.parent().map(Path::to_path_buf);
    }
    pythons.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python3"));
    pythons.push(PathBuf::from("python3"));
    pythons.into_iter().filter(|p| !p.is_absolute() || p.exists()).find_map(|py| wheel_library(&py))
}

/// `onnxruntime/capi/libonnxruntime.so*` of the package that `python` imports.
fn wheel_library(python: &Path) -> Option<PathBuf> {
    let out = std::process::Command::new(python)
        .args(["-c", "import onnxruntime, os; print(os.path.dirname(onnxruntime.__file__))"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let capi = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("capi");
    let mut libs: Vec<PathBuf> = std::fs::read_dir(&capi)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("libonnxruntime.so")))
        .collect();
    libs.sort();
    libs.pop()
}

/// The process-wide environment, loading the library on first use.
fn environment() -> Result<&'static ort::environment::Environment> {
    let env = ENVIRONMENT.get_or_init(|| {
        let library = find_onnxruntime().ok_or(Unavailable::NoLibrary)?;
        let builder = ort::init_from(&library)
            .map_err(|e| Unavailable::Load { library: library.clone(), reason: e.to_string() })?;
        builder.with_name("inn3d").build().map_err(|e| Unavailable::Environment(e.to_string()))
    });
    env.as_ref().map_err(ort_error)
}

/// Why ONNX Runtime cannot be used in this process, or `None` when it can.
pub fn unavailable_reason() -> Option<String> {
    environment().err().map(|e| e.to_string())
}

/// A graph in an ONNX Runtime session.
pub struct OrtGraph {
    session: Session,
    signature: GraphSignature,
}

impl OrtGraph {
    /// Loads `path`, running ops on `threads.intra_op` intra-op threads (0: ONNX Runtime's
    /// default), idle threads spinning as `threads.spinning` says.
    pub fn load(path: &Path, threads: super::Threads) -> Result<OrtGraph> {
        let bytes = std::fs::read(path).map_err(crate::error::io_error(path))?;
        Self::from_bytes(&bytes, threads, &path.display().to_string())
    }

    /// A graph from its serialized bytes (`what` names it in errors).
    pub fn from_bytes(bytes: &[u8], threads: super::Threads, what: &str) -> Result<OrtGraph> {
        let env = environment()?;
        // Builder errors carry the builder and are not Send + Sync: map them to text here.
        let mut builder = Session::builder(env)
            .map_err(ort_error)?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| ort_error(e.to_string()))?;
        if threads.intra_op > 0 {
            builder = builder.with_intra_threads(threads.intra_op).map_err(|e| ort_error(e.to_string()))?;
        }
        let spin = threads.spinning != super::Spinning::Off;
        builder = builder.with_intra_op_spinning(spin).map_err(|e| ort_error(e.to_string()))?;
        if threads.spinning == super::Spinning::DuringRun {
            // Applies to this session's own thread pool (not a global one, which we do not use).
            builder =
                builder.with_config_entry("session.force_spinning_stop", "1").map_err(|e| ort_error(e.to_string()))?;
        }
        // Our own reading first: it refuses what the graphs of this crate never hold.
        let signature = GraphSignature::read(bytes)?;
        // The ort crate unwraps some of ONNX Runtime's answers about a graph's inputs and
        // outputs (`ValueType::to_tensor_type_info`: "infallible"), which a damaged file can make
        // fail: a panic there is this graph's error, not the process's end.
        let committed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| builder.commit_from_memory(bytes)));
        let session = match committed {
            Ok(session) => session.map_err(|e| ort_error(format!("{what}: {e}")))?,
            Err(_) => return Err(ort_error(format!("{what}: ONNX Runtime could not describe the graph's inputs"))),
        };
        Ok(OrtGraph { session, signature })
    }
}

impl Graph for OrtGraph {
    fn backend(&self) -> &'static str {
        "ort"
    }

    fn signature(&self) -> &GraphSignature {
        &self.signature
    }

    fn run(&mut self, input: &[f32], batch: usize, outputs: &mut [Vec<f32>]) -> Result<()> {
        check_input("ort", input, batch, self.input_values())?;
        let sig = &self.signature;
        let tensor = TensorRef::from_array_view((sig.batch_shape(batch), input)).map_err(ort_failed("input tensor"))?;
        let result = self
            .session
            .run(ort::inputs![sig.input_name.as_str() => tensor])
            .map_err(ort_failed("running the session"))?;
        for ((name, &per), out) in sig.output_names.iter().zip(&sig.output_values).zip(outputs.iter_mut()) {
            let (_, values) =
                result[name.as_str()].try_extract_tensor::<f32>().map_err(ort_failed("reading an output"))?;
            if values.len() != batch * per {
                return Err(ort_error(format!("output {name} has {} values, expected {}", values.len(), batch * per)));
            }
            out.clear();
            out.extend_from_slice(values);
        }
        Ok(())
    }
}
