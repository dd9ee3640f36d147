//! The planner's one error type.

use duqim_shared::exit::{self, ExitStatus};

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
    /// A peer process that was running died or stopped (exit code 3).
    #[error(
        "{process} {how} (its iceoryx2 node is gone); see its log, then start the system again"
    )]
    PeerGone {
        /// Which process.
        process: &'static str,
        /// `died` (killed, crashed) or `stopped` (exited).
        how: &'static str,
    },
    /// The controller refused or aborted a motion.
    #[error("motion {id} failed: {reason}")]
    Motion {
        /// The request id.
        id: u64,
        /// The controller's error.
        reason: String,
        /// The tracking guard stopped the arm: it met something (the
        /// controller assumes a collision), as opposed to a refused request.
        contact: bool,
    },
    /// Perception answered frames with a refusal instead of an estimate.
    #[error(
        "duqim-perception refused {tries} frames in a row, the last ({frame}) because: {reason}"
    )]
    FrameRefused {
        /// Frames asked for and refused.
        tries: u32,
        /// The last refused frame's sequence number.
        frame: u64,
        /// Perception's reason.
        reason: String,
    },
    /// A signal asked the planner to stop.
    #[error("stopped by a signal")]
    Interrupted,
    /// An output file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error from the shared contracts (validation, IK, algebra).
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
}

impl PlannerError {
    /// The skill phase a failed motion belongs to (`lift` of "lift: ..."), as
    /// the skills name it in [`PlannerError::Motion`]'s reason.
    pub fn phase(&self) -> Option<&str> {
        match self {
            Self::Motion { reason, .. } => reason.split_once(':').map(|(p, _)| p.trim()),
            _ => None,
        }
    }
}

impl ExitStatus for PlannerError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Config(_) => exit::USAGE,
            // Another process never answered (the message names it).
            Self::Timeout { .. } | Self::PeerGone { .. } => exit::PEER,
            Self::Interrupted => exit::INTERRUPTED,
            Self::Shared(e) => e.exit_code(),
            Self::Unreachable(_)
            | Self::Motion { .. }
            | Self::FrameRefused { .. }
            | Self::Io { .. } => exit::FAILED,
        }
    }
}

/// `Result` with [`PlannerError`].
pub type Result<T> = core::result::Result<T, PlannerError>;

/// iceoryx2 errors become [`duqim_shared::Error::Ipc`] (then `Shared`).
pub(crate) use duqim_shared::services::ipc;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shared_table() {
        assert_eq!(PlannerError::Config("x".into()).exit_code(), 2);
        let timeout = PlannerError::Timeout {
            what: "a state",
            seconds: 1.0,
            process: "duqim-sim",
        };
        assert_eq!(timeout.exit_code(), 3);
        assert_eq!(PlannerError::Interrupted.exit_code(), 130);
        assert_eq!(PlannerError::Unreachable("x".into()).exit_code(), 1);
    }
}
