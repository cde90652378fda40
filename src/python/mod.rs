//! The Python module `vbo` (feature `python`, built by maturin from
//! `pyproject.toml`): [`Optimizer`](optimizer::PyOptimizer) and
//! [`Model`](model::PyModel), a thin layer that converts Python values to
//! the library's and back and calls [`crate::experiment::session`]. The
//! package's Python side (re-exports, type stubs, `py.typed`) is in
//! `src/python/vbo/`.
//!
//! `seed` defaults to 0 here and to 1 on the command line, and the journal
//! does not record it (see [`crate::experiment::session`]).
//!
//! Errors become exceptions with the command line's message
//! ([`exception`]); fits and acquisition maximizations run with the GIL
//! released.

use std::error::Error;
use std::io::ErrorKind;

use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyIsADirectoryError, PyNotADirectoryError, PyOSError,
    PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;

use crate::acquisition::AcquisitionError;
use crate::experiment::journal::JournalError;
use crate::experiment::session::SessionError;
use crate::experiment::ExperimentError;
use crate::optim::OptimError;
use crate::surrogate::gp::GpError;
use crate::surrogate::model::ModelError;
use crate::surrogate::vhgp::VhgpError;

mod model;
mod optimizer;

#[pymodule]
fn _vbo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", crate::build_info::VBO)?;
    m.add_class::<optimizer::PyOptimizer>()?;
    m.add_class::<model::PyModel>()?;
    Ok(())
}

/// The exception for a library error: its message and its causes joined
/// by `: ` (a cause the message already ends with is not repeated), as an
/// `OSError` subclass when a file or a folder lock is at fault, a
/// `RuntimeError` when a fit or a maximization failed, a `ValueError`
/// otherwise (input refused).
pub(crate) fn exception(e: &(dyn Error + 'static)) -> PyErr {
    let mut message = e.to_string();
    let mut class = Class::Value;
    let mut cause = Some(e);
    while let Some(error) = cause {
        let text = error.to_string();
        if !message.ends_with(&text) {
            message = format!("{message}: {text}");
        }
        class = class.max(classify(error));
        cause = error.source();
    }
    match class {
        Class::Value => PyValueError::new_err(message),
        Class::Runtime => PyRuntimeError::new_err(message),
        Class::Os(kind) => match kind {
            Some(ErrorKind::NotFound) => PyFileNotFoundError::new_err(message),
            Some(ErrorKind::PermissionDenied) => PyPermissionError::new_err(message),
            Some(ErrorKind::AlreadyExists) => PyFileExistsError::new_err(message),
            Some(ErrorKind::IsADirectory) => PyIsADirectoryError::new_err(message),
            Some(ErrorKind::NotADirectory) => PyNotADirectoryError::new_err(message),
            _ => PyOSError::new_err(message),
        },
    }
}

/// Which exception an error calls for; the most specific one in a chain
/// wins (`Os` over `Runtime` over `Value`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Value,
    Runtime,
    Os(Option<ErrorKind>),
}

/// The class of one error of a chain, looking through the
/// `#[error(transparent)]` wrappers (whose `source()` skips the error they
/// wrap).
fn classify(error: &(dyn Error + 'static)) -> Class {
    let error = unwrap_transparent(error);
    if let Some(io) = error.downcast_ref::<std::io::Error>() {
        return Class::Os(Some(io.kind()));
    }
    if let Some(JournalError::Locked { .. } | JournalError::Busy { .. }) = error.downcast_ref() {
        return Class::Os(None);
    }
    if let Some(ModelError::Data(_)) = error.downcast_ref() {
        return Class::Value;
    }
    let numerical = error.is::<OptimError>()
        || error.is::<VhgpError>()
        || error.is::<GpError>()
        || error.downcast_ref::<AcquisitionError>().is_some_and(|a| {
            !matches!(
                a,
                AcquisitionError::InvalidSetting { .. } | AcquisitionError::KappaRange { .. }
            )
        });
    if numerical {
        Class::Runtime
    } else {
        Class::Value
    }
}

fn unwrap_transparent<'a>(mut error: &'a (dyn Error + 'static)) -> &'a (dyn Error + 'static) {
    loop {
        error = match error.downcast_ref() {
            Some(SessionError::Experiment(e)) => e,
            Some(SessionError::Settings(e)) => e,
            _ => match error.downcast_ref() {
                Some(ExperimentError::Journal(e)) => e,
                Some(ExperimentError::Optimizer(e)) => e,
                Some(ExperimentError::Model(e)) => e,
                _ => return error,
            },
        };
    }
}

/// Converts a library result for Python.
pub(crate) fn raised<T, E: Error + 'static>(result: Result<T, E>) -> PyResult<T> {
    result.map_err(|e| exception(&e))
}
