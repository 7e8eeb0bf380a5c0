//! Errors as Python sees them: bad input a `ValueError`, a failed run a `RuntimeError`, work
//! too large refused as the command line refuses it.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use cubli::scene::SceneError;

pub(crate) fn scene_error(e: SceneError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Bad input (the binary's exit code 2) is a `ValueError`, a failed run a `RuntimeError`.
pub(crate) fn run_error(e: cubli::error::Error) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// The command line's refusal of large work, as a `ValueError` that names `allow_large=True`;
/// a warning when the work is long (or large and allowed).
pub(crate) fn admit(work: &cubli::experiment::budget::Work, allow_large: bool) -> PyResult<()> {
    match work.admit(allow_large) {
        Ok(Some(note)) => Python::attach(|py| {
            py.import("warnings")?.call_method1("warn", (note,))?;
            Ok(())
        }),
        Ok(None) => Ok(()),
        Err(e) => Err(PyValueError::new_err(
            e.to_string().replace("--allow-large", "allow_large=True"),
        )),
    }
}
