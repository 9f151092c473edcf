//! Errors of the core as Python exceptions: `ValueError` naming what is wrong.

use pyo3::PyErr;
use pyo3::exceptions::{PyTypeError, PyValueError};

pub(crate) fn core(e: tpik_core::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn value(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

pub(crate) fn type_error(message: impl Into<String>) -> PyErr {
    PyTypeError::new_err(message.into())
}

pub(crate) fn display(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}
