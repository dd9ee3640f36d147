//! The controller's one error type.

use duqim_shared::msg::MotionError;

/// Everything that can go wrong in `duqim-controller`.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// A motion request was refused; `reason` says what was wrong.
    #[error("motion request {id} refused ({code:?}): {reason}")]
    Refused {
        /// The request id.
        id: u64,
        /// The status code the planner receives.
        code: MotionError,
        /// What was wrong and what to do.
        reason: String,
    },
    /// The robot sent no state in time.
    #[error(
        "no robot state for {ms} ms; is duqim-sim (or the robot) running with the same --prefix?"
    )]
    NoState {
        /// How long we waited.
        ms: u64,
    },
    /// The Franka Control Interface failed.
    #[error("FCI {what}: {detail}")]
    Fci {
        /// What was being done.
        what: &'static str,
        /// franka-rs's error.
        detail: String,
    },
    /// The robot may not be driven now; the message says why and what to do.
    #[error("robot not ready: {0}")]
    RobotNotReady(String),
    /// A child process (the latency benchmark's simulator) failed.
    #[error("{0}")]
    Process(String),
    /// An error from the shared contracts.
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
    /// An option or setting that cannot be used; exit code 2 (bad usage).
    #[error("{0}")]
    Config(String),
}

/// `Result` with [`ControllerError`].
pub type Result<T> = core::result::Result<T, ControllerError>;
