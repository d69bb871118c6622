//! The host's errors as Python exceptions: bad input (the command line's exit code 2) raises
//! `ValueError`, a learner used out of order raises `RuntimeError`, any other failure
//! `RuntimeError`; the message is the host's, with the command line's flag names
//! (`--samples`) spelt as the keyword arguments (`samples`).

use active_irl::errors::{CliError, EXIT_BAD_INPUT};
use active_irl::io::InputError;
use active_irl::learner::LearnerError;
use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};

/// `--flag-name` as the keyword `flag_name`, wherever a flag is named in `message`.
pub fn keyword_names(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("--") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 2..];
        let len = after
            .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'))
            .unwrap_or(after.len());
        if len == 0 || !after.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push_str("--");
        } else {
            out.push_str(&after[..len].replace('-', "_"));
        }
        rest = &after[len..];
    }
    out.push_str(rest);
    out
}

/// A host error as `ValueError` (bad input) or `RuntimeError`.
pub fn host_error(e: CliError) -> PyErr {
    let message = keyword_names(&e.message);
    if e.code == EXIT_BAD_INPUT {
        PyValueError::new_err(message)
    } else {
        PyRuntimeError::new_err(message)
    }
}

/// A reader's error: always bad input.
pub fn input_error(e: InputError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A learner's error: used out of order (`ask` with questions open, `retract` with nothing
/// to take back, a summary before any estimate) raises `RuntimeError`, anything else is bad
/// input or the host's.
pub fn learner_error(e: LearnerError) -> PyErr {
    match e {
        LearnerError::Host(e) => host_error(e),
        LearnerError::BatchOpen { .. }
        | LearnerError::NothingToRetract
        | LearnerError::NotEstimated => PyRuntimeError::new_err(e.to_string()),
        other => PyValueError::new_err(keyword_names(&other.to_string())),
    }
}
