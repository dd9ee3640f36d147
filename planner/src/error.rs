//! The planner's one error type.

/// Everything that can go wrong in `duqim-planner`.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// A bad option value.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A pose the arm cannot reach.
    #[error("unreachable: {0}")]
    Unreachable(String),
    /// Another process did not answer in time.
    #[error(
        "timed out waiting for {what} after {seconds:.1} s; is {process} running with the same --prefix?"
    )]
    Timeout {
        /// What we waited for.
        what: &'static str,
        /// How long.
        seconds: f64,
        /// Which process should have answered.
        process: &'static str,
    },
    /// The controller refused or aborted a motion.
    #[error("motion {id} failed: {reason}")]
    Motion {
        /// The request id.
        id: u64,
        /// The controller's error.
        reason: String,
    },
    /// A signal asked the planner to stop.
    #[error("stopped by a signal")]
    Interrupted,
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error from the shared contracts (validation, IK, algebra).
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
}

/// `Result` with [`PlannerError`].
pub type Result<T> = core::result::Result<T, PlannerError>;

/// iceoryx2 errors become [`duqim_shared::Error::Ipc`] (then `Shared`).
pub(crate) use duqim_shared::services::ipc;
