//! Core errors to the exception classes of the public contract. The classes themselves are
//! defined in Python (`primitives/errors.py`) so that they can inherit from both
//! `PrimitivesError` and `ValueError`; each is imported once, on its first raise.

use primcore::PrimError;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// The exception classes of `primitives.errors` the bindings raise.
#[derive(Clone, Copy, Debug)]
pub enum Class {
    Primitives,
    InvalidInput,
    NoPath,
    ResourceLimit,
    NotFitted,
    ModelFormat,
}

impl Class {
    const ALL: usize = 6;

    fn name(self) -> &'static str {
        match self {
            Class::Primitives => "PrimitivesError",
            Class::InvalidInput => "InvalidInputError",
            Class::NoPath => "NoPathError",
            Class::ResourceLimit => "ResourceLimitError",
            Class::NotFitted => "NotFittedError",
            Class::ModelFormat => "ModelFormatError",
        }
    }

    /// The class of each core error: internal errors are ours, not the caller's.
    fn of(e: &PrimError) -> Class {
        match e {
            PrimError::InvalidSequence { .. }
            | PrimError::InvalidParameter { .. }
            | PrimError::InvalidInput(_)
            | PrimError::NotPositiveDefinite { .. } => Class::InvalidInput,
            PrimError::NoPath(_) => Class::NoPath,
            PrimError::ResourceLimit(_) => Class::ResourceLimit,
            PrimError::ModelFormat(_) => Class::ModelFormat,
            PrimError::NotFitted(_) => Class::NotFitted,
            PrimError::Internal(_) | PrimError::Interrupted => Class::Primitives,
        }
    }
}

static CLASSES: [PyOnceLock<Py<PyType>>; Class::ALL] = [const { PyOnceLock::new() }; Class::ALL];

/// Raises `primitives.errors.<class>(msg)`. If that module cannot be imported (a broken
/// installation), a RuntimeError says so and carries the message.
pub fn raise(class: Class, msg: String) -> PyErr {
    Python::attach(|py| {
        match CLASSES[class as usize].import(py, "primitives.errors", class.name()) {
            Ok(c) => PyErr::from_type(c.clone(), msg),
            Err(e) => PyRuntimeError::new_err(format!(
                "primitives.errors.{} could not be imported ({e}); the error was: {msg}",
                class.name()
            )),
        }
    })
}

/// Wrapper that carries a [`PrimError`] across the orphan rule into a `PyErr`.
pub struct PyPrimError(pub PrimError);

impl From<PrimError> for PyPrimError {
    fn from(e: PrimError) -> Self {
        Self(e)
    }
}

impl From<PyPrimError> for PyErr {
    fn from(e: PyPrimError) -> PyErr {
        raise(Class::of(&e.0), e.0.to_string())
    }
}
