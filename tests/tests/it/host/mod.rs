//! The host library (`active_irl`) called directly: the readers and their rules, the
//! learner's ask/tell API, value iteration on several threads, the posterior's kept samples,
//! the prior storage and the expected value difference; and `docs/FORMATS.md` against the
//! shared spec.

mod formats_copy;
mod io_rules;
mod kept_samples;
mod learner;
mod parallel;
mod prior_storage;
mod value_difference;
