//! The learner's typed errors.

use active_irl_core::StateId;
use std::fmt;

use crate::errors::CliError;

/// Why a [`Learner`](super::Learner) call failed.
#[derive(Debug)]
pub enum LearnerError {
    /// A setting or an input the host's checks refused (the message names the setting as
    /// the command line spells it).
    Host(CliError),
    /// The core refused a value; `context` says where it arose.
    Core {
        /// What was being done.
        context: &'static str,
        /// The core's error.
        error: active_irl_core::Error,
    },
    /// A state outside `0..num_states`.
    StateOutOfRange {
        /// The state given.
        state: usize,
        /// `S`.
        num_states: usize,
    },
    /// An action outside `0..num_actions`.
    ActionOutOfRange {
        /// The action given.
        action: usize,
        /// `A`.
        num_actions: usize,
    },
    /// An answer for a state that the open batch does not ask (or already has an answer
    /// for).
    NotAsked {
        /// The state given.
        state: StateId,
    },
    /// `retract` with no answer of the open batch to take back.
    NothingToRetract,
    /// `ask` while the last batch still has unanswered questions.
    BatchOpen {
        /// The questions left.
        unanswered: usize,
    },
    /// `posterior` before any posterior step (`ask` or `estimate`).
    NotEstimated,
}

impl LearnerError {
    /// The process exit code of the command line for this error (2 for bad input, 1 for a
    /// failure that is not the input's fault).
    pub fn exit_code(&self) -> i32 {
        match self {
            LearnerError::Host(e) => e.code,
            _ => crate::errors::EXIT_BAD_INPUT,
        }
    }

    /// The error as the host's, told as arising in `what`: a core error as
    /// `"{what}: {error}"` (the learner's own context left out), a host error as it is,
    /// any other as `"{what}: {self}"`.
    pub fn within(self, what: &str) -> CliError {
        match self {
            LearnerError::Host(e) => e,
            LearnerError::Core { error, .. } => CliError::input(format!("{what}: {error}")),
            other => CliError::input(format!("{what}: {other}")),
        }
    }
}

impl fmt::Display for LearnerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LearnerError::Host(e) => write!(f, "{e}"),
            LearnerError::Core { context, error } => write!(f, "{context}: {error}"),
            LearnerError::StateOutOfRange { state, num_states } => {
                write!(f, "state {state} is not in 0..{num_states}")
            }
            LearnerError::ActionOutOfRange {
                action,
                num_actions,
            } => write!(f, "action {action} is not in 0..{num_actions}"),
            LearnerError::NotAsked { state } => write!(
                f,
                "state {state} is not an unanswered question of the current batch"
            ),
            LearnerError::NothingToRetract => {
                f.write_str("no answer of the current batch to take back")
            }
            LearnerError::BatchOpen { unanswered } => write!(
                f,
                "the current batch has {unanswered} unanswered questions; answer them before asking again"
            ),
            LearnerError::NotEstimated => {
                f.write_str("no posterior yet: call ask or estimate first")
            }
        }
    }
}

impl std::error::Error for LearnerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LearnerError::Host(e) => Some(e),
            LearnerError::Core { error, .. } => Some(error),
            _ => None,
        }
    }
}

impl From<CliError> for LearnerError {
    fn from(e: CliError) -> Self {
        LearnerError::Host(e)
    }
}

impl From<crate::io::InputError> for LearnerError {
    fn from(e: crate::io::InputError) -> Self {
        LearnerError::Host(e.into())
    }
}

impl From<LearnerError> for CliError {
    fn from(e: LearnerError) -> Self {
        match e {
            LearnerError::Host(e) => e,
            other => CliError::input(other.to_string()),
        }
    }
}

/// A core result with the context it arose in, as a [`LearnerError::Core`].
pub(crate) trait CoreContext<T> {
    /// `Err(e)` becomes `LearnerError::Core { context, error: e }`.
    fn core(self, context: &'static str) -> Result<T, LearnerError>;
}

impl<T> CoreContext<T> for Result<T, active_irl_core::Error> {
    fn core(self, context: &'static str) -> Result<T, LearnerError> {
        self.map_err(|error| LearnerError::Core { context, error })
    }
}
