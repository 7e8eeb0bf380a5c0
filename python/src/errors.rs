//! Errors as Python sees them: one exception class per kind of failure, each a `ValueError`
//! (bad input: the binary's exit code 2) or a `RuntimeError` (a run that failed: exit 1), with
//! the binary's message; work too large refused as the command line refuses it.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use cubli::error::Error;

create_exception!(
    cubli,
    SceneError,
    PyValueError,
    "A scene or sweep file that cannot be read or breaks a rule (its file, line and field named), \
     or parameters that cannot be built into a plant."
);
create_exception!(
    cubli,
    InputError,
    PyValueError,
    "An argument out of range or inconsistent, or an output path refused before the run."
);
create_exception!(
    cubli,
    TooLargeError,
    PyValueError,
    "Work estimated beyond the machine's limits, refused before it starts (pass allow_large=True)."
);
create_exception!(
    cubli,
    OutputError,
    PyRuntimeError,
    "An output (a CSV, a recording) could not be written during the run."
);
create_exception!(
    cubli,
    NonFiniteError,
    PyRuntimeError,
    "The state went non-finite (NaN or infinity): the step, the time and what became non-finite."
);
create_exception!(
    cubli,
    LinkError,
    PyRuntimeError,
    "The controller outside the simulator (a process, the emulated or a real board) could not \
     be started or configured, or failed during the run."
);
create_exception!(
    cubli,
    TrialsFailedError,
    PyRuntimeError,
    "Some trials of a sweep could not run; the others' results are written."
);

/// Adds the exception classes to the module.
/// The longest value a message quotes whole, characters (as `cubli._args.SHOWN`).
const SHOWN: usize = 40;

/// `repr(v)`, cut to its ends past [`SHOWN`] characters: a message stays one line.
pub(crate) fn shown(v: &Bound<'_, PyAny>) -> String {
    let text = v
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<a value without a repr>".into());
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= SHOWN {
        return text;
    }
    let head: String = chars[..24].iter().collect();
    let tail: String = chars[chars.len() - 8..].iter().collect();
    format!("{head}...{tail} ({} characters)", chars.len())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("TooLargeError", py.get_type::<TooLargeError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add("LinkError", py.get_type::<LinkError>())?;
    m.add("TrialsFailedError", py.get_type::<TrialsFailedError>())?;
    Ok(())
}

pub(crate) fn scene_error(e: cubli::scene::SceneError) -> PyErr {
    SceneError::new_err(e.to_string())
}

/// The exception of each of the binary's errors, with its message.
pub(crate) fn run_error(e: Error) -> PyErr {
    let text = e.to_string();
    match e {
        Error::Scene(_) | Error::Build(_) => SceneError::new_err(text),
        Error::Usage(_) | Error::Output(_) | Error::CreateOutput { .. } => {
            InputError::new_err(text)
        }
        Error::TooLarge(_) => TooLargeError::new_err(text),
        Error::WriteOutput { .. } | Error::Recording(_) => OutputError::new_err(text),
        Error::NonFinite { .. } => NonFiniteError::new_err(text),
        Error::Link(_) | Error::Lost(_) => LinkError::new_err(text),
        Error::TrialsFailed(_) => TrialsFailedError::new_err(text),
        Error::Interrupted(_) => PyRuntimeError::new_err(text),
    }
}

/// The command line's refusal of large work, as a [`TooLargeError`] that names
/// `allow_large=True`; a warning when the work is long (or large and allowed).
pub(crate) fn admit(work: &cubli::experiment::budget::Work, allow_large: bool) -> PyResult<()> {
    match work.admit(allow_large) {
        Ok(Some(note)) => Python::attach(|py| {
            py.import("warnings")?.call_method1("warn", (note,))?;
            Ok(())
        }),
        Ok(None) => Ok(()),
        Err(e) => Err(TooLargeError::new_err(
            e.to_string().replace("--allow-large", "allow_large=True"),
        )),
    }
}
