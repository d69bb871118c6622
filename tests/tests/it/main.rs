//! The integration tests of active-irl, as one test binary (one link instead of one per file).
//! Each module is one former test file; shared helpers live in the crate's library
//! (`tests/src/`).

mod active;
mod beyond;
mod cli_active;
mod cli_bad_input;
mod cli_posterior;
mod cli_vectors;
mod core_no_panic;
mod cost;
mod experiments;
mod host_learner;
mod io_rules;
mod learning;
mod map;
mod posterior;
mod properties;
#[cfg(unix)]
mod pty_session;
mod reliability;
mod vectors;
mod vectors_copy;
