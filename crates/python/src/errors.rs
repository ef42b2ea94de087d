//! Rust errors as Python exceptions: bad input is a `ValueError`, a file that cannot be read
//! an `OSError` (`FileNotFoundError`, `PermissionError`) naming the file.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::PyErr;
use triaid_eval::EvalError;

/// A `ValueError` with this message.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The `OSError` subclass for an I/O error of this kind, with this message.
pub fn os_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// An evaluation error: `OSError` for files that cannot be opened, `ValueError` otherwise
/// (the message names the file, line and field where known).
pub fn eval_error(e: EvalError) -> PyErr {
    match &e {
        EvalError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => value_error(e.to_string()),
    }
}
