//! active-irl on the host: the file formats, the command line and the paper's experiments,
//! over the allocation-free `active-irl-core`.
//!
//! The modules form layers, and a module imports only from the layers below it:
//!
//! 1. `main.rs` calls [`cli::main_with_args`];
//! 2. [`cli`]: the clap parser and the dispatch, nothing else; no module imports it;
//! 3. [`commands`]: one module per subcommand (its `Args` and `run`); a command never imports
//!    another; `experiment` hands over to [`experiments`], whose modules share
//!    [`experiments::common`] and never import each other;
//! 4. [`learner`]: the high-level ask/tell learner over an MDP file (what `active`, `query`
//!    and `posterior` run), over the leaf modules;
//! 5. the shared leaf modules: [`errors`], [`flags`], [`starting_points`], [`model`],
//!    [`memory`], [`evaluation`], [`estimation`], [`rendering`], [`solving`], [`priors`],
//!    [`criteria`], [`sampling`], [`rewards`], [`metrics`], [`generators`],
//!    [`map_estimate`], [`typed_grid`], [`parallel`] (value iteration on several threads),
//!    [`output`] (every write) and [`io`] (the file formats); they import each other (without a cycle) and the core, never a command, an experiment or
//!    the command line;
//! 6. the core, `active-irl-core`.
//!
//! `docs/ARCHITECTURE.md` has the module map.
pub mod cli;
pub mod commands;
pub mod criteria;
pub mod errors;
pub mod estimation;
pub mod evaluation;
pub mod experiments;
pub mod flags;
pub mod generators;
pub mod io;
pub mod learner;
pub mod map_estimate;
pub mod memory;
pub mod metrics;
pub mod model;
pub mod output;
pub mod parallel;
pub mod priors;
pub mod rendering;
pub mod rewards;
pub mod sampling;
pub mod solving;
pub mod starting_points;
pub mod typed_grid;
