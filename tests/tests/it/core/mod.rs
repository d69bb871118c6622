//! The core's behaviour through its public API: the test vectors, the properties on random
//! MDPs, value iteration's sweep over a block of states, the MAP, the posterior samplers, the
//! GMRF prior, the active-learning loop, learning quality, the cost counters, and the checked
//! entry points that never panic.

mod active;
mod block_sweep;
mod chunked_layout;
mod cost;
mod gmrf_prior;
mod learning_quality;
mod map;
mod no_panic;
mod posterior;
mod query;
mod random_mdps;
mod trajectories;
mod value_at_risk;
mod values_solver;
mod vectors;
mod vectors_copy;
mod wide_layouts;
