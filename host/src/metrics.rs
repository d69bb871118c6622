//! How good a learned policy is under the true reward, beside the policy error of
//! `FORMATS.md`: the expected value difference (EVD), the metric of the Bayesian IRL papers:
//! the value of the expert's optimal policy minus the value of the learner's policy, both
//! under the true reward, averaged over a uniform start state.

use active_irl_core::{Error, Mdp, Reward, SolveOptions, solve};

use crate::optimal::Optimal;

/// The true reward solved once (`V*`), and the memory of the policy evaluations.
#[derive(Clone, Debug)]
pub struct ValueDifference {
    optimal: Vec<f32>,
    values: Vec<f32>,
}

impl ValueDifference {
    /// From the target's solution (`V*` of the true reward).
    pub fn new(target: &Optimal) -> Self {
        ValueDifference {
            optimal: target.values.clone(),
            values: vec![0.0; target.values.len()],
        }
    }

    /// `V*` of the true reward.
    pub fn optimal_values(&self) -> &[f32] {
        &self.optimal
    }

    /// `mean_x (V*(x) - V^pi(x))` for the learner's `policy` under `reward` (the true one),
    /// `V^pi` by the core's policy evaluation warm-started from `V*`, to the default
    /// tolerance; summed in `f64`.
    pub fn evd(&mut self, mdp: &Mdp<'_>, reward: Reward<'_>, policy: &[u8]) -> Result<f64, Error> {
        self.values.copy_from_slice(&self.optimal);
        solve::evaluate_policy(mdp, reward, policy, &mut self.values, SolveOptions::DEFAULT)?;
        let n = self.optimal.len().max(1) as f64;
        Ok(self
            .optimal
            .iter()
            .zip(&self.values)
            .map(|(&o, &v)| o as f64 - v as f64)
            .sum::<f64>()
            / n)
    }
}
