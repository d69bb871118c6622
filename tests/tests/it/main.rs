//! The integration tests of active-irl, as one test binary (one link instead of one per file),
//! grouped by the layer they exercise: [`core`] (the `no_std` core's API), [`host`] (the host
//! library, without its binary) and [`cli`] (the `active-irl` binary). Shared helpers live in
//! the crate's library (`tests/src/`).

mod cli;
mod core;
mod host;
