//! The simulator's one error type.

use duqim_shared::exit::{self, ExitStatus};

/// Everything that can go wrong in `duqim-sim`.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scene file could not be read.
    #[error("cannot read scene file {path}: {source}")]
    SceneIo {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A scene file is not valid TOML for the scene format.
    #[error("scene file {path} is malformed: {message}")]
    SceneFormat {
        /// The file (or `<string>`).
        path: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A scene that cannot be built: sizes, counts or placements that make no sense.
    #[error("impossible scene: {0}")]
    ImpossibleScene(String),
    /// A bad option value; the message says which and what it takes (exit code 2).
    #[error("{0}")]
    Config(String),
    /// A file of ours (a data set) could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A peer the simulator depends on stopped answering (exit code 3).
    #[error("{0}")]
    PeerGone(String),
    /// The physics diverged (NaN or runaway velocities): the run stops here.
    #[error(
        "physics diverged at tick {tick}: {what}; the step is unstable (check torques, masses and armature)"
    )]
    Diverged {
        /// The simulation tick.
        tick: u64,
        /// What went wrong, naming the body.
        what: String,
    },
    /// An error from the shared contracts.
    #[error(transparent)]
    Shared(#[from] duqim_shared::Error),
}

impl ExitStatus for SimError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::SceneIo { .. }
            | Self::SceneFormat { .. }
            | Self::ImpossibleScene(_)
            | Self::Config(_) => exit::USAGE,
            Self::PeerGone(_) => exit::PEER,
            Self::Shared(e) => e.exit_code(),
            Self::Io { .. } | Self::Diverged { .. } => exit::FAILED,
        }
    }
}

/// `Result` with [`SimError`].
pub type Result<T> = core::result::Result<T, SimError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shared_table() {
        assert_eq!(SimError::Config("x".into()).exit_code(), 2);
        assert_eq!(SimError::ImpossibleScene("x".into()).exit_code(), 2);
        assert_eq!(SimError::PeerGone("x".into()).exit_code(), 3);
        let io = SimError::Io {
            path: "/x".into(),
            source: std::io::Error::other("x"),
        };
        assert_eq!(io.exit_code(), 1);
    }
}
