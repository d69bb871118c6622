//! How the host solves an MDP: [`OptimalSolution`], one reward solved into owned buffers
//! (the core's value iteration plus the greedy policy: the targets of simulated experts,
//! policy errors), the tabular likelihood with the host's solve options, and a target file's
//! `Q*`.

use active_irl_core::{
    Error, Mdp, Reward, RewardKind, RewardModel, SolveOptions, SolveReport, TabularLikelihood,
    solve,
};

use crate::errors::{CliError, Context, solve_error};
use crate::io::{MdpFile, RewardData};

/// `V*`, `Q*` and the greedy policy of one reward.
#[derive(Clone, Debug)]
pub struct OptimalSolution {
    /// `V*` (length `S`).
    pub values: Vec<f32>,
    /// `Q*` (length `S A`, row-major by state).
    pub q: Vec<f32>,
    /// The greedy policy, ties to the lowest action.
    pub policy: Vec<u8>,
    /// How the solve ended.
    pub report: SolveReport,
}

impl OptimalSolution {
    /// Solves `mdp` for `reward` from `V = 0` with the default options.
    pub fn solve(mdp: &Mdp<'_>, reward: Reward<'_>) -> Result<Self, Error> {
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        let (mut values, mut q) = (vec![0.0; s], vec![0.0; s * a]);
        let report =
            solve::value_iteration(mdp, reward, &mut values, &mut q, SolveOptions::DEFAULT)?;
        let mut policy = vec![0; s];
        solve::greedy_policy(&q, a, &mut policy)?;
        Ok(OptimalSolution {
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

/// The tabular likelihood of `model` on `mdp` with the MDP solve's `options` and the host's
/// adjoint solve (tolerance `1e-6`, at most 100,000 sweeps).
pub fn host_problem<M: RewardModel>(
    mdp: Mdp<'_>,
    model: M,
    eta: f32,
    options: SolveOptions,
) -> Result<TabularLikelihood<'_, M>, CliError> {
    TabularLikelihood::new_checked(mdp, model, eta)
        .and_then(|p| {
            p.with_options(
                options,
                SolveOptions {
                    tolerance: 1e-6,
                    max_iterations: 100_000,
                },
            )
        })
        .context("problem")
}

/// The target's `Q*` (for the simulated expert and the policy error); `name` names the
/// target file in messages.
pub fn target_q(file: &MdpFile, target: &MdpFile, name: &str) -> Result<Vec<f32>, CliError> {
    target_optimal(file, target, name).map(|solved| solved.q)
}

/// The target's reward solved on the target's MDP (`V*`, `Q*`, the greedy policy), after the
/// checks of [`target_q`].
pub fn target_optimal(
    file: &MdpFile,
    target: &MdpFile,
    name: &str,
) -> Result<OptimalSolution, CliError> {
    if target.num_states() != file.num_states() || target.num_actions() != file.num_actions() {
        return Err(CliError::input(format!(
            "{name}: {} states and {} actions, but the MDP has {} and {}",
            target.num_states(),
            target.num_actions(),
            file.num_states(),
            file.num_actions()
        )));
    }
    let mdp = target.mdp().context(name)?;
    let (kind, values) = match target.reward() {
        Some(RewardData::State(r)) => (RewardKind::State, r),
        Some(RewardData::StateAction(r)) => (RewardKind::StateAction, r),
        None => {
            return Err(CliError::input(format!(
                "{name}: reward: the target needs a reward"
            )));
        }
    };
    let reward = Reward::new_checked(&mdp, kind, values).context(name)?;
    OptimalSolution::solve(&mdp, reward)
        .map_err(|e| solve_error(e, name, &format!("{name}: reward"), target.num_actions()))
}
