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

    /// The reader of stdout went away (`| head -n 1`): the command ends quietly, with exit
    /// code 0 and no message.
    pub fn closed_pipe() -> Self {
        CliError {
            message: String::new(),
            code: 0,
        }
    }

    /// Whether this ends the command quietly ([`CliError::closed_pipe`]).
    pub fn is_quiet(&self) -> bool {
        self.code == 0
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

/// A solve that overflowed `f32` (the core's "`q[i]`: not a finite number" from finite inputs),
/// told as what it is: `source` names where the reward came from (`"FILE: reward"`,
/// `"--theta"`), the state is named, and what to do; any other core error is bad input with
/// the context `what`.
pub fn solve_error(
    e: active_irl_core::Error,
    what: &str,
    source: &str,
    num_actions: usize,
) -> CliError {
    use active_irl_core::{Error, Field};
    let state = match e {
        Error::NotFinite {
            field: Field::Q,
            at,
            ..
        } => Some(at / num_actions.max(1)),
        Error::NotFinite {
            field: Field::Values,
            at,
        } => Some(at),
        _ => None,
    };
    match state {
        Some(x) => CliError::input(format!(
            "{source}: the values overflow a 32-bit float (beyond {:e}) at state {x}: \
             the discounted sum of rewards must stay below that; scale the reward down",
            f32::MAX
        )),
        None => CliError::input(format!("{what}: {e}")),
    }
}

impl std::error::Error for CliError {}
