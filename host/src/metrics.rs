//! How good a learned policy is under the true reward, beside the policy error of
//! `FORMATS.md`: the expected value difference (EVD), the metric of the Bayesian IRL papers:
//! the value of the expert's optimal policy minus the value of the learner's policy, both
//! under the true reward, averaged over a uniform start state.

use active_irl_core::{Error, Mdp, Reward, RewardKind, SolveOptions, solve};

use crate::errors::{CliError, Context};
use crate::io::{MdpFile, RewardData};
use crate::solving::OptimalSolution;
use crate::solving::target_optimal;

/// The true reward solved once (the value of its optimal policy), and the memory of the policy
/// evaluations.
#[derive(Clone, Debug)]
pub struct ValueDifference {
    start: Vec<f32>,
    optimal: Vec<f32>,
    values: Vec<f32>,
}

impl ValueDifference {
    /// From the target's solution (`V*` and the greedy policy of the true `reward`): the
    /// reference is the optimal policy evaluated by the same policy evaluation as the
    /// learner's, warm-started from `V*`, so that the optimal policy's EVD is exactly 0
    /// rather than the difference of two solvers' rounding.
    pub fn new(mdp: &Mdp<'_>, reward: Reward<'_>, target: &OptimalSolution) -> Result<Self, Error> {
        let mut optimal = target.values.clone();
        solve::evaluate_policy(
            mdp,
            reward,
            &target.policy,
            &mut optimal,
            SolveOptions::DEFAULT,
        )?;
        Ok(ValueDifference {
            start: target.values.clone(),
            values: vec![0.0; optimal.len()],
            optimal,
        })
    }

    /// The value of the optimal policy under the true reward (`V*`, evaluated as the
    /// learner's policies are).
    pub fn optimal_values(&self) -> &[f32] {
        &self.optimal
    }

    /// `mean_x (V*(x) - V^pi(x))` for the learner's `policy` under `reward` (the true one),
    /// `V^pi` by the core's policy evaluation warm-started from `V*`, to the default
    /// tolerance; summed in `f64`.
    pub fn evd(&mut self, mdp: &Mdp<'_>, reward: Reward<'_>, policy: &[u8]) -> Result<f64, Error> {
        self.values.copy_from_slice(&self.start);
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

/// A target file (`active --target`) solved once: its `Q*` (the simulated expert's and the
/// policy error's) and the EVD of the learner's policies on the target's MDP and reward.
pub struct TargetScore {
    file: MdpFile,
    name: String,
    optimal: OptimalSolution,
    difference: ValueDifference,
}

impl TargetScore {
    /// Checks `target` against the learner's `file` (the same states and actions, a reward)
    /// and solves it; `name` names it in errors.
    pub fn new(file: &MdpFile, target: MdpFile, name: &str) -> Result<Self, CliError> {
        let optimal = target_optimal(file, &target, name)?;
        let difference = {
            let mdp = target.mdp().context(name)?;
            let (kind, values) = reward_of(&target, name)?;
            let reward = Reward::new_checked(&mdp, kind, values).context(name)?;
            ValueDifference::new(&mdp, reward, &optimal).context(name)?
        };
        Ok(TargetScore {
            file: target,
            name: name.to_string(),
            optimal,
            difference,
        })
    }

    /// The target's `Q*` (`S A`, row-major by state).
    pub fn q(&self) -> &[f32] {
        &self.optimal.q
    }

    /// The policy error (FORMATS.md) of `policy`.
    pub fn policy_error(&self, policy: &[u8]) -> Result<f32, CliError> {
        self.optimal.policy_error(policy).context(&self.name)
    }

    /// The expected value difference of `policy` under the target's reward.
    pub fn evd(&mut self, policy: &[u8]) -> Result<f64, CliError> {
        let mdp = self.file.mdp().context(&self.name)?;
        let (kind, values) = reward_of(&self.file, &self.name)?;
        let reward = Reward::new_checked(&mdp, kind, values).context(&self.name)?;
        self.difference
            .evd(&mdp, reward, policy)
            .context(&self.name)
    }
}

fn reward_of<'f>(file: &'f MdpFile, name: &str) -> Result<(RewardKind, &'f [f32]), CliError> {
    match file.reward() {
        Some(RewardData::State(r)) => Ok((RewardKind::State, r)),
        Some(RewardData::StateAction(r)) => Ok((RewardKind::StateAction, r)),
        None => Err(CliError::input(format!(
            "{name}: reward: the target needs a reward"
        ))),
    }
}
