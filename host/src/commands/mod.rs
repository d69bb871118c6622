//! The subcommands, one module (or folder) each: its clap `Args` and `run(&Args)`, which
//! returns what the command prints on stdout. A command module imports [`crate::learner`]
//! (`active`, `query`, `posterior`) and the shared leaf modules (errors, flags, model,
//! memory, evaluation, estimation, rendering, io) and never another command; `experiment`
//! hands over to [`crate::experiments`].

pub mod active;
pub mod experiment;
pub mod generate;
pub mod loglik;
pub mod map;
pub mod posterior;
pub mod query;
pub mod solve;
