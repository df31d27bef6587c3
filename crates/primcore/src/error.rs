//! The one error type of primcore. Every message says what was wrong and what to do.

use thiserror::Error;

/// Errors raised by primcore. The Python bindings map each variant to an exception class of
/// the public contract (`InvalidInputError`, `ModelFormatError`, ...).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PrimError {
    /// A sequence (by index) is unusable: empty, too short, non-finite, wrong dimension.
    #[error("sequence {index}: {problem}")]
    InvalidSequence { index: usize, problem: String },

    /// A parameter value is out of its domain.
    #[error("invalid parameter `{name}`: {problem}")]
    InvalidParameter { name: &'static str, problem: String },

    /// Generic bad input that is not tied to one sequence.
    #[error("{0}")]
    InvalidInput(String),

    /// A covariance matrix could not be made positive definite, even after flooring.
    #[error("state covariance is not positive definite even after adding {floor:e} to its diagonal; the data may contain non-finite values or be scaled beyond floating-point range")]
    NotPositiveDefinite { floor: f64 },

    /// A serialized model could not be read.
    #[error("model format error: {0}")]
    ModelFormat(String),

    /// The operation needs a fitted model.
    #[error("{0}")]
    NotFitted(String),

    /// Valid input that no state path of the model explains (probability 0): a model
    /// outcome, not a fault of the data's form.
    #[error("{0}")]
    NoPath(String),

    /// Valid input beyond a limit of the chosen method (cubic parsing of a long stream,
    /// back-pointer storage of a beam); the message says what to do instead.
    #[error("{0}")]
    ResourceLimit(String),

    /// A broken invariant of primcore itself: a bug, never the caller's fault.
    #[error("internal error in primitives: {0}; this is a bug, please report it with the call and the data that raised it")]
    Internal(String),

    /// A long computation was asked to stop (Ctrl-C); nothing was changed.
    #[error("interrupted; nothing was changed")]
    Interrupted,
}

/// Result alias of primcore.
pub type Result<T> = std::result::Result<T, PrimError>;

impl PrimError {
    pub(crate) fn seq(index: usize, problem: impl Into<String>) -> Self {
        PrimError::InvalidSequence {
            index,
            problem: problem.into(),
        }
    }
    pub(crate) fn param(name: &'static str, problem: impl Into<String>) -> Self {
        PrimError::InvalidParameter {
            name,
            problem: problem.into(),
        }
    }

    /// This error as raised by sequence `index` of a batch: the faults of a sequence's data
    /// (and generic bad input) name that sequence; other errors are returned as they are.
    pub fn for_sequence(self, index: usize) -> Self {
        match self {
            PrimError::InvalidSequence { problem, .. } | PrimError::InvalidInput(problem) => {
                PrimError::InvalidSequence { index, problem }
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn internal_errors_say_they_are_ours() {
        let msg = PrimError::Internal("broken unary chain".into()).to_string();
        assert!(msg.starts_with("internal error in primitives: broken unary chain"));
        assert!(msg.contains("please report"));
        // the caller's errors carry no such wording
        assert!(!PrimError::ResourceLimit("too many".into())
            .to_string()
            .contains("report"));
    }
}
