//! The controller's one error type.

use duqim_shared::exit::{self, ExitStatus};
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
    /// A process the controller depends on ended (its pidfd said so).
    #[error(
        "{process} (pid {pid}) is gone; the arm was braked. Restart the system (scripts/launch.sh) or that process with the same --prefix"
    )]
    PeerGone {
        /// Its process name.
        process: &'static str,
        /// Its PID.
        pid: u32,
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
    /// A child process (the latency benchmark's simulator) or a thread of ours
    /// failed, or a rehearsal scenario did not pass.
    #[error("{0}")]
    Process(String),
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error from the shared contracts.
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
    /// An option or setting that cannot be used; exit code 2 (bad usage).
    #[error("{0}")]
    Config(String),
}

impl ExitStatus for ControllerError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Config(_) => exit::USAGE,
            Self::NoState { .. } | Self::PeerGone { .. } => exit::PEER,
            Self::Shared(e) => e.exit_code(),
            Self::Refused { .. }
            | Self::Fci { .. }
            | Self::RobotNotReady(_)
            | Self::Process(_)
            | Self::Io { .. } => exit::FAILED,
        }
    }
}

/// `Result` with [`ControllerError`].
pub type Result<T> = core::result::Result<T, ControllerError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shared_table() {
        assert_eq!(ControllerError::Config("x".into()).exit_code(), 2);
        assert_eq!(ControllerError::NoState { ms: 1 }.exit_code(), 3);
        let gone = ControllerError::PeerGone {
            process: "duqim-sim",
            pid: 7,
        };
        assert_eq!(gone.exit_code(), 3);
        assert!(gone.to_string().contains("duqim-sim (pid 7)"), "{gone}");
        assert_eq!(ControllerError::Process("x".into()).exit_code(), 1);
        let io = ControllerError::Io {
            path: "/x".into(),
            source: std::io::Error::other("x"),
        };
        assert_eq!(io.exit_code(), 1);
        assert!(io.to_string().contains("/x"), "{io}");
    }
}
