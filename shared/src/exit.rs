//! Exit codes, the same in every binary (listed in the README, "Exit codes").
//!
//! A script that drives the processes (the launcher, the experiment, CI) tells
//! from the code alone whether to fix its command, look for a dead peer, or
//! read the job's own log.

/// The job ran and failed (a motion aborted, a rehearsal scenario failed, a
/// file could not be written).
pub const FAILED: u8 = 1;
/// Bad usage or set-up: an option, a scene or model file, a missing library.
/// The message says what to change; nothing was run.
pub const USAGE: u8 = 2;
/// A peer process died or never answered (the message names it).
pub const PEER: u8 = 3;
/// Stopped by SIGINT or SIGTERM (128 + SIGINT, as shells report it).
pub const INTERRUPTED: u8 = 130;

/// An error's exit code, one of the constants above.
pub trait ExitStatus {
    /// The code the process exits with when this error ends it.
    fn exit_code(&self) -> u8;
}

impl ExitStatus for crate::Error {
    fn exit_code(&self) -> u8 {
        match self {
            // Values checked at the boundary: an option or a file that the
            // user gave (the processes validate what they receive themselves
            // and say so in their own errors).
            Self::NonFinite { .. }
            | Self::NotAProbability { .. }
            | Self::OutOfRange { .. }
            | Self::Dimension { .. }
            | Self::Capacity { .. }
            | Self::UnknownCode { .. }
            | Self::Inconsistent { .. }
            | Self::Workcell { .. } => USAGE,
            Self::Association(_) | Self::Ipc { .. } | Self::IkNotConverged { .. } => FAILED,
        }
    }
}
