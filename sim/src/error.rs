//! The simulator's one error type.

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

/// `Result` with [`SimError`].
pub type Result<T> = core::result::Result<T, SimError>;
