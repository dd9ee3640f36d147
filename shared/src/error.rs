//! The crate's one error type.

/// Everything that can go wrong in `duqim-shared`. Messages say what was wrong
/// and, where it helps, what to do about it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A value that must be finite was NaN or infinite.
    #[error("{what} is not finite ({value}); NaN and Inf are rejected at every boundary")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A probability outside [0, 1].
    #[error("{what} = {value} is not a probability; values must lie in [0, 1]")]
    NotAProbability {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A value outside its documented range.
    #[error("{what} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// Buffers or matrices whose sizes do not fit together.
    #[error("{what}: expected {expected}, got {got}")]
    Dimension {
        /// What was being sized.
        what: &'static str,
        /// The size needed.
        expected: usize,
        /// The size given.
        got: usize,
    },
    /// More items than a fixed-capacity container holds.
    #[error("{what}: {got} exceeds the capacity of {capacity}")]
    Capacity {
        /// What overflowed.
        what: &'static str,
        /// The capacity.
        capacity: usize,
        /// The number asked for.
        got: usize,
    },
    /// An enum code in a message that this version does not know.
    #[error("unknown {what} code {code}; is the sender built from another contract version?")]
    UnknownCode {
        /// Which enum.
        what: &'static str,
        /// The code received.
        code: u32,
    },
    /// A field of a message that must follow from another does not (a
    /// sender that filled them from different data, or a corrupt sample).
    #[error(
        "{what} does not follow from {from}: {detail}; fill both from the same data \
         (the message's constructor does)"
    )]
    Inconsistent {
        /// The derived field.
        what: &'static str,
        /// The field it follows from.
        from: &'static str,
        /// Where they disagree.
        detail: String,
    },
    /// An association between views that is not a partial injection.
    #[error("association: {0}")]
    Association(&'static str),
    /// A shared-memory service could not be opened or used.
    #[error(
        "iceoryx2 ({service}): {detail}; if a previous run crashed, its stale shared \
         memory is cleaned when the next node starts"
    )]
    Ipc {
        /// The service, or the operation on it (`"send state"`).
        service: &'static str,
        /// iceoryx2's own error.
        detail: String,
    },
    /// A workcell description that cannot be read or used.
    #[error(
        "workcell description {path}: {detail}; see config/workcell.toml for the \
         format (metres, robot base frame)"
    )]
    Workcell {
        /// The file.
        path: String,
        /// What was wrong with it.
        detail: String,
    },
    /// Inverse kinematics found no solution within tolerance.
    #[error(
        "inverse kinematics did not converge after {iterations} iterations \
         (position error {position_error:.2e} m, orientation error {orientation_error:.2e} rad); \
         the pose may be unreachable: try another seed or a pose nearer the workspace centre"
    )]
    IkNotConverged {
        /// Iterations run, summed over restarts.
        iterations: usize,
        /// Best remaining position error.
        position_error: f64,
        /// Best remaining orientation error.
        orientation_error: f64,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = core::result::Result<T, Error>;
