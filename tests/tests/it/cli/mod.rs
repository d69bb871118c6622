//! The `active-irl` binary (`ACTIVE_IRL_BIN`, or the one cargo built): every command's output,
//! its input errors and exit codes, the priors and criteria on the command line, the
//! experiments and their harness, and sessions under hostile conditions.

mod active;
mod bad_input;
mod compare;
mod criteria;
mod demos;
mod experiments;
mod final_estimate;
mod large_mdps;
mod posterior_and_query;
mod priors;
#[cfg(unix)]
mod pty_session;
mod reliability;
mod threads;
mod trajectories;
mod uninformative;
mod value_difference;
mod vectors;
mod vocabulary;
