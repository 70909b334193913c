//! The crate's one error type.

/// Everything that can go wrong when configuring or driving a flock.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlockError {
    /// A parameter is out of its admissible range.
    #[error("parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name as in the FMU interface.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A per-agent array has the wrong length.
    #[error("`{what}` has {got} entries, expected {expected} (one per agent)")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Number of agents.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An obstacle description is degenerate.
    #[error("obstacle {index}: {reason}")]
    InvalidObstacle {
        /// Position in the obstacle list.
        index: usize,
        /// Why it is rejected.
        reason: &'static str,
    },
}
