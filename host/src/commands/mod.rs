//! The subcommands, one module each: its clap `Args` and `run(&Args)`, which returns what the
//! command prints on stdout. A command module imports the shared leaf modules (errors, setup,
//! model, memory, evaluation, posterior step, rendering, io) and never another command;
//! `experiment` hands over to [`crate::experiments`].

pub mod active;
pub mod experiment;
pub mod generate;
pub mod loglik;
pub mod map;
pub mod posterior;
pub mod query;
pub mod solve;
