//! Core errors to the exception classes of the public contract. The classes themselves are
//! defined in Python (`primitives/errors.py`) so that they can inherit from both
//! `PrimitivesError` and `ValueError`; this newtype looks them up when an error is raised.

use primcore::PrimError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Wrapper that carries a [`PrimError`] across the orphan rule into a `PyErr`.
pub struct PyPrimError(pub PrimError);

impl From<PrimError> for PyPrimError {
    fn from(e: PrimError) -> Self {
        Self(e)
    }
}

fn class_name(e: &PrimError) -> &'static str {
    match e {
        PrimError::InvalidSequence { .. }
        | PrimError::InvalidParameter { .. }
        | PrimError::InvalidInput(_)
        | PrimError::NotPositiveDefinite { .. } => "InvalidInputError",
        PrimError::ModelFormat(_) => "ModelFormatError",
        PrimError::NotFitted(_) => "NotFittedError",
        PrimError::Interrupted => "PrimitivesError",
    }
}

/// Raises `primitives.errors.<name>(msg)`, or `ValueError` if that module is unavailable.
pub fn raise(name: &str, msg: String) -> PyErr {
    Python::attach(|py| {
        let cls = py
            .import("primitives.errors")
            .and_then(|m| m.getattr(name))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
        match cls {
            Ok(c) => PyErr::from_type(c, msg),
            Err(_) => PyValueError::new_err(msg),
        }
    })
}

impl From<PyPrimError> for PyErr {
    fn from(e: PyPrimError) -> PyErr {
        raise(class_name(&e.0), e.0.to_string())
    }
}
