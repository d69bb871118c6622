//! `experiment`: reproduces one of the paper's experiments; the flags and the experiments
//! themselves live in [`crate::experiments`].

use crate::errors::CliError;

/// Flags of `experiment`.
pub use crate::experiments::ExperimentArgs as Args;

/// Runs `experiment` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    crate::experiments::run(args)
}
