//! The recorder's one error type.

use std::path::PathBuf;

use duqim_shared::exit::{self, ExitStatus};

/// Everything that can go wrong in `duqim-recorder`.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// A bad option value (exit code 2).
    #[error("invalid option: {0}")]
    Usage(String),
    /// The recording file could not be created or written.
    #[error(
        "cannot write the recording {path}: {detail}; check that its folder exists and is writable"
    )]
    Output {
        /// The `.rrd` path.
        path: PathBuf,
        /// What Rerun's file sink said.
        detail: String,
    },
    /// iceoryx2 or a contract check in `duqim-shared`.
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
    /// The writer thread stopped unexpectedly.
    #[error("the recording's writer thread {0}; the recording may be incomplete")]
    Writer(&'static str),
}

/// The recorder's results.
pub type Result<T> = core::result::Result<T, RecorderError>;

impl ExitStatus for RecorderError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Usage(_) => exit::USAGE,
            Self::Output { .. } | Self::Writer(_) => exit::FAILED,
            Self::Shared(e) => match e {
                // A service opened with other settings is a set-up fault of
                // the run, not of an option: the run failed.
                duqim_shared::Error::Ipc { .. } => exit::FAILED,
                other => other.exit_code(),
            },
        }
    }
}
