//! Value iteration, `Q*`, the greedy policy and policy evaluation (the paper's section 2).
//!
//! Value iteration sweeps Gauss-Seidel-style, in place: `V(x) <- max_a r(x,a) + gamma sum_y
//! P_a(x,y) V(y)`, each state reading the values already updated in this sweep (about half
//! the sweeps of the Jacobi form on grid worlds; the operator is a `gamma`-contraction in the
//! max norm all the same). It stops when `max_x |V_{k+1}(x) - V_k(x)| <= eps (1 - gamma) /
//! (2 gamma)`, which bounds the distance to `V*` by `eps / 2` in the max norm; every report
//! carries that certificate. Every solve starts from the `values` the caller passes in, so
//! passing the previous solution warm-starts it. The hot loops are specialised per layout of
//! the transitions ([`crate::mdp`]) and have no panic path.
//!
//! One job per file: the options, the report and the stop rule (`stop`), value iteration
//! (`value_iteration`), the `Q` backup (`backup`), the greedy policy and the checks of a
//! policy's actions (`greedy`), policy evaluation (`evaluation`) and the rows it keeps for a
//! small MDP (`rows`), the Bellman residual and the policy error (`residual`); the order and
//! the writes of the Gauss-Seidel sweeps (`gauss_seidel`) and the scans of the values
//! (`scan`) are shared by the sweeps; value iteration's sweep over a block of states, for a
//! caller that sweeps blocks side by side (`block`: [`BlockSweep`], with [`StopRule`], the
//! stop rule as a value); the values solved by another executor, lent to a likelihood
//! (`values_solver`: [`ValuesSolver`]).

mod backup;
mod block;
mod evaluation;
mod gauss_seidel;
mod greedy;
mod residual;
mod rows;
mod scan;
mod stop;
#[cfg(test)]
mod tests;
mod value_iteration;
mod values_solver;

pub use backup::{q_from_values, q_from_values_near};
pub(crate) use backup::{q_from_values_in, q_from_values_near_in};
pub use block::BlockSweep;
pub use evaluation::{PolicyEvaluator, evaluate_policy};
pub(crate) use greedy::check_actions;
pub use greedy::{greedy_policy, is_greedy};
pub use residual::{bellman_residual, policy_error};
pub use rows::{
    LentPolicyRows, POLICY_BLOCKS, POLICY_ROWS_STATES, PolicyBlock, PolicyRows, PolicyRowsOf,
    policy_blocks,
};
pub use scan::max_abs;
pub use stop::{
    FLOOR_ULPS, SolveOptions, SolveReport, SolveStatus, StopRule, Sweep, stop_threshold,
};
pub(crate) use stop::{Stagnation, at_precision_floor, certificate_factor, stop_status};
pub(crate) use value_iteration::value_iteration_in;
pub use value_iteration::{ValueIteration, value_iteration};
pub use values_solver::ValuesSolver;
