//! The host's error: what a failed command tells the user and the exit code it ends with,
//! and the conversions from the file readers' errors and (with a context) the core's.

use std::fmt;

use crate::io::InputError;

/// The exit code for bad input (files, flags, values).
pub const EXIT_BAD_INPUT: i32 = 2;
/// The exit code for a failure that is not the input's fault (I/O on stdout, ...).
pub const EXIT_FAILURE: i32 = 1;

/// A failed command: what to tell the user, and the exit code.
#[derive(Debug)]
pub struct CliError {
    /// The message (already naming file and field where there is one).
    pub message: String,
    /// The process exit code.
    pub code: i32,
}

impl CliError {
    /// Bad input: exit code 2.
    pub fn input(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: EXIT_BAD_INPUT,
        }
    }

    /// A failure that is not the input's fault (writing a file, reading stdin): exit code 1.
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: EXIT_FAILURE,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<InputError> for CliError {
    fn from(e: InputError) -> Self {
        CliError::input(e.to_string())
    }
}

/// A core error about an input that passed the file checks (for example a feature matrix that
/// does not match `--theta`), turned into bad input with the context it arose in.
pub trait Context<T> {
    /// `Err(e)` becomes the bad input `"{what}: {e}"` (exit code 2).
    fn context(self, what: &str) -> Result<T, CliError>;
}

impl<T> Context<T> for Result<T, active_irl_core::Error> {
    fn context(self, what: &str) -> Result<T, CliError> {
        self.map_err(|e| CliError::input(format!("{what}: {e}")))
    }
}
