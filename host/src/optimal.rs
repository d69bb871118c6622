//! An MDP solved for one reward, in owned buffers: the host's shorthand for the core's
//! value iteration plus greedy policy (targets of simulated experts, policy errors).

use active_irl_core::{Error, Mdp, Reward, SolveOptions, SolveReport, solve};

/// `V*`, `Q*` and the greedy policy of one reward.
#[derive(Clone, Debug)]
pub struct Optimal {
    /// `V*` (length `S`).
    pub values: Vec<f32>,
    /// `Q*` (length `S A`, row-major by state).
    pub q: Vec<f32>,
    /// The greedy policy, ties to the lowest action.
    pub policy: Vec<u8>,
    /// How the solve ended.
    pub report: SolveReport,
}

impl Optimal {
    /// Solves `mdp` for `reward` from `V = 0` with the default options.
    pub fn solve(mdp: &Mdp<'_>, reward: Reward<'_>) -> Result<Self, Error> {
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        let (mut values, mut q) = (vec![0.0; s], vec![0.0; s * a]);
        let report =
            solve::value_iteration(mdp, reward, &mut values, &mut q, SolveOptions::DEFAULT)?;
        let mut policy = vec![0; s];
        solve::greedy_policy(&q, a, &mut policy)?;
        Ok(Optimal {
            values,
            q,
            policy,
            report,
        })
    }

    /// The policy error (FORMATS.md) of `policy` against this solution.
    pub fn policy_error(&self, policy: &[u8]) -> Result<f32, Error> {
        solve::policy_error(&self.q, self.q.len() / self.values.len().max(1), policy)
    }
}
