//! Value iteration by another executor: [`ValuesSolver`], what a
//! [`TabularLikelihood`](crate::TabularLikelihood) past 65,535 states solves its values with
//! when one is lent to it ([`TabularLikelihood::with_values_solver`](crate::TabularLikelihood::with_values_solver)),
//! such as the host's value iteration on several threads.

use crate::error::Error;
use crate::mdp::{Mdp, Reward};

use super::{SolveOptions, SolveReport};

/// Solves an MDP's values for a reward, as [`value_iteration`](super::value_iteration) does
/// them but by its own means (on several threads, say): the caller backs up `Q` from the
/// values it returns. `Sync`, so that a likelihood that borrows one can move between threads.
pub trait ValuesSolver: core::fmt::Debug + Sync {
    /// Solves `values` (the warm start on entry, `V*` on return) for `reward` on `mdp` under
    /// `options`, with the stop rule, the statuses and the report of
    /// [`value_iteration`](super::value_iteration): a status that says converged only with
    /// its certificate. The checks of `mdp`, `reward`, `values` and `options` are its own,
    /// and fail as that function's do.
    fn solve_values(
        &self,
        mdp: &Mdp<'_>,
        reward: Reward<'_>,
        values: &mut [f32],
        options: SolveOptions,
    ) -> Result<SolveReport, Error>;
}
