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
}
