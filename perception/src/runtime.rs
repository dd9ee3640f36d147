//! Finding and loading the ONNX Runtime library (ort's `load-dynamic`).
//!
//! The library comes from the PyPI `onnxruntime` wheel that
//! `training/setup_venv.sh` installs into `.venv`; `ORT_DYLIB_PATH` overrides
//! the search. Loading happens once per process.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::{TensorElementType, ValueType};

use crate::error::{PerceptionError, Result};

static ENVIRONMENT: OnceLock<Environment> = OnceLock::new();

/// `libonnxruntime.so*` inside a venv's `onnxruntime/capi`, if any.
fn in_venv(venv: &Path) -> Option<PathBuf> {
    let lib = venv.join("lib");
    for python in std::fs::read_dir(&lib).ok()?.flatten() {
        let capi = python.path().join("site-packages/onnxruntime/capi");
        let Ok(entries) = std::fs::read_dir(&capi) else {
            continue;
        };
        let mut found: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("libonnxruntime.so"))
            })
            .collect();
        // The fully versioned name sorts last.
        found.sort();
        if let Some(p) = found.pop() {
            return Some(p);
        }
    }
    None
}

/// The library to load: `ORT_DYLIB_PATH`, else `.venv` in the working
/// directory, next to the executable, or in any folder above either.
pub fn find_library() -> Result<PathBuf> {
    if let Ok(p) = std::env::var("ORT_DYLIB_PATH")
        && !p.is_empty()
    {
        let path = PathBuf::from(&p);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(PerceptionError::RuntimeMissing {
                searched: format!("ORT_DYLIB_PATH={p} (no such file)"),
            })
        };
    }
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.extend(cwd.ancestors().map(Path::to_path_buf));
    }
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).map(Path::to_path_buf));
    }
    roots.dedup();
    for root in &roots {
        if let Some(p) = in_venv(&root.join(".venv")) {
            return Ok(p);
        }
    }
    Err(PerceptionError::RuntimeMissing {
        searched: format!(
            "ORT_DYLIB_PATH (unset), .venv under {}",
            roots
                .iter()
                .take(4)
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })
}

/// The process's ONNX Runtime environment, loading the library on first use.
pub fn environment() -> Result<&'static Environment> {
    if let Some(env) = ENVIRONMENT.get() {
        return Ok(env);
    }
    let path = find_library()?;
    let env = ort::init_from(&path)
        .map_err(|e| PerceptionError::RuntimeLoad {
            path: path.clone(),
            detail: e.to_string(),
        })?
        .with_name("duqim-perception")
        .with_telemetry(false)
        .build()
        .map_err(|e| PerceptionError::RuntimeLoad {
            path,
            detail: e.to_string(),
        })?;
    Ok(ENVIRONMENT.get_or_init(|| env))
}

/// A session for the model at `path` with `threads` intra-op threads and
/// full graph optimisation; `Model` errors say what ONNX Runtime refused.
pub fn session(path: &Path, threads: usize) -> Result<Session> {
    if !path.is_file() {
        let detail = if path.is_dir() {
            "a directory, not a model file; name the .onnx file in it (e.g. models/adjnet.onnx)"
        } else {
            "no such file; give the path of an exported .onnx model"
        };
        return Err(PerceptionError::Model {
            path: path.to_path_buf(),
            detail: detail.into(),
        });
    }
    let env = environment()?;
    let model_err = |e: &dyn core::fmt::Display| PerceptionError::Model {
        path: path.to_path_buf(),
        detail: e.to_string(),
    };
    Session::builder(env)
        .map_err(|e| model_err(&e))?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(|e| model_err(&e))?
        .with_intra_threads(threads.max(1))
        .map_err(|e| model_err(&e))?
        .with_inter_threads(1)
        .map_err(|e| model_err(&e))?
        .commit_from_file(path)
        .map_err(|e| model_err(&e))
}

/// The declared shapes of a model's float32 inputs and outputs, in contract order.
#[derive(Debug)]
pub struct ModelIo {
    /// One shape per input (`-1` for a dynamic axis).
    pub inputs: Vec<Vec<i64>>,
    /// One shape per output.
    pub outputs: Vec<Vec<i64>>,
}

/// A tensor's declared shape, refusing anything but float32 tensors.
fn dims(path: &Path, model: &'static str, what: &str, ty: &ValueType) -> Result<Vec<i64>> {
    let bad = |detail: String| PerceptionError::ModelContract {
        path: path.to_path_buf(),
        model,
        detail,
    };
    match ty {
        ValueType::Tensor { ty, shape, .. } if *ty == TensorElementType::Float32 => {
            Ok(shape.iter().copied().collect())
        }
        ValueType::Tensor { ty, .. } => Err(bad(format!("{what} is {ty:?}, expected float32"))),
        other => Err(bad(format!("{what} is {other:?}, expected a tensor"))),
    }
}

/// Checks that `session` has exactly the named inputs and outputs, in order,
/// all float32 tensors, and returns their declared shapes for the caller's
/// own shape checks. Errors are `ModelContract` naming `model`.
pub fn check_io(
    path: &Path,
    model: &'static str,
    session: &Session,
    inputs: &[&str],
    outputs: &[&str],
) -> Result<ModelIo> {
    let bad = |detail: String| PerceptionError::ModelContract {
        path: path.to_path_buf(),
        model,
        detail,
    };
    let input_names: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
    if input_names != inputs {
        return Err(bad(format!(
            "inputs are {input_names:?}, expected {inputs:?}"
        )));
    }
    let output_names: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
    if output_names != outputs {
        return Err(bad(format!(
            "outputs are {output_names:?}, expected {outputs:?}"
        )));
    }
    Ok(ModelIo {
        inputs: session
            .inputs()
            .iter()
            .map(|i| dims(path, model, &format!("input {}", i.name()), i.dtype()))
            .collect::<Result<_>>()?,
        outputs: session
            .outputs()
            .iter()
            .map(|o| dims(path, model, &format!("output {}", o.name()), o.dtype()))
            .collect::<Result<_>>()?,
    })
}
