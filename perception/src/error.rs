//! The perception process's one error type.

use std::path::PathBuf;

use duqim_shared::exit::{self, ExitStatus};

/// Everything that can go wrong in `duqim-perception`.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// No ONNX Runtime library was found.
    #[error(
        "ONNX Runtime library not found (looked at: {searched}); run `bash training/setup_venv.sh` \
         (it installs the onnxruntime wheel) or set ORT_DYLIB_PATH to libonnxruntime.so"
    )]
    RuntimeMissing {
        /// Where we looked.
        searched: String,
    },
    /// The library exists but could not be loaded or initialised.
    #[error("cannot load ONNX Runtime from {path}: {detail}")]
    RuntimeLoad {
        /// The library.
        path: PathBuf,
        /// What ONNX Runtime or the loader said.
        detail: String,
    },
    /// The model file could not be opened by ONNX Runtime.
    #[error("cannot load model {path}: {detail}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// ONNX Runtime's message.
        detail: String,
    },
    /// The model's inputs or outputs are not its contract (see models/README.md).
    #[error("model {path} does not match {model}'s I/O contract: {detail} (see models/README.md)")]
    ModelContract {
        /// The model file.
        path: PathBuf,
        /// Which network was expected (Adj-Net, the grasp network).
        model: &'static str,
        /// What differs.
        detail: String,
    },
    /// Running the model failed.
    #[error("inference failed: {0}")]
    Inference(String),
    /// A camera frame the model cannot take.
    #[error("unusable camera frame: {0}")]
    Frame(String),
    /// A data-set file is missing or malformed.
    #[error("data set file {path}: {detail}")]
    Data {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        detail: String,
    },
    /// A bad option value.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// An output file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error from the shared contracts (validation of messages).
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
}

impl ExitStatus for PerceptionError {
    fn exit_code(&self) -> u8 {
        match self {
            // A file, a library or an option to fix before anything runs.
            Self::Config(_)
            | Self::Data { .. }
            | Self::Model { .. }
            | Self::ModelContract { .. }
            | Self::RuntimeMissing { .. } => exit::USAGE,
            Self::Shared(e) => e.exit_code(),
            Self::RuntimeLoad { .. } | Self::Inference(_) | Self::Frame(_) | Self::Io { .. } => {
                exit::FAILED
            }
        }
    }
}

/// `Result` with [`PerceptionError`].
pub type Result<T> = core::result::Result<T, PerceptionError>;

/// iceoryx2 errors become [`duqim_shared::Error::Ipc`] (then `Shared`).
pub(crate) use duqim_shared::services::ipc;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shared_table() {
        assert_eq!(PerceptionError::Config("x".into()).exit_code(), 2);
        let missing = PerceptionError::RuntimeMissing {
            searched: "here".into(),
        };
        assert_eq!(missing.exit_code(), 2);
        assert_eq!(PerceptionError::Inference("x".into()).exit_code(), 1);
    }
}
