//! The tabular MDP's likelihood: an MDP solved exactly for `Q*` (value iteration, or warm
//! policy iteration near an earlier solution), a parameterised reward `r = f(theta)`
//! ([`crate::model`]) and the Boltzmann expert with confidence `eta` (paper eq. 2), with the
//! gradient of eqs. 6-8 by the adjoint `T^T mu = d` ([`crate::gradient`]).
//!
//! [`TabularLikelihood`] implements [`Likelihood`] and [`LikelihoodGradient`] over a [`WorkspaceMut`],
//! which holds one solution (reward, `V`, `Q*`, greedy policy) and the warm starts of the
//! next solve and of the next adjoint solve.

use crate::boltzmann::{BoltzmannPolicy, check_eta};
use crate::error::{Error, Field, check_finite, check_len};
use crate::gradient;
use crate::likelihood::{Cost, Likelihood, LikelihoodGradient, OwnSolution};
use crate::mdp::{Demonstration, Mdp, Reward, RewardKind, Transitions};
use crate::model::RewardModel;
use crate::solve::{self, SolveOptions, SolveReport, SolveStatus, ValuesSolver};
use crate::workspace::WorkspaceMut;

/// Rounds of policy iteration in [`Likelihood::solve_near`] before value iteration takes over
/// (near-ties can make `f32` policy iteration cycle).
const POLICY_ITERATION_ROUNDS: u32 = 8;

/// The loose evaluations of [`Likelihood::solve_near`] stop at this many times the solve's
/// tolerance.
const LOOSE_EVALUATION: f32 = 1000.0;

/// Past this many states (the 16-bit layouts' limit: only the wide layouts of the feature
/// `wide-states` get there), [`Likelihood::solve_near`] is value iteration from `near`'s
/// values rather than policy iteration from its policy. A policy evaluation's sweep fetches
/// the same cache lines as value iteration's (a state's rows lie together), so it costs
/// about as much; and the larger the MDP, the more states of near-tied actions (far from
/// every reward, or inside a wide region of one reward) the loose evaluations leave
/// flipping, so that more rounds run and more solves end by value iteration after the last
/// (`docs/BENCHMARKS.md`, the `algorithm2` bench). Smaller MDPs keep policy iteration, and
/// with it their bits.
const POLICY_ITERATION_UP_TO: usize = crate::mdp::MAX_STATES;

/// Whether a warm solve of an MDP of `num_states` states is value iteration
/// ([`POLICY_ITERATION_UP_TO`]): never without the wide layouts, so the firmware's solve
/// compiles without the branch.
#[inline(always)]
fn warm_value_iteration(num_states: usize) -> bool {
    cfg!(feature = "wide-states") && num_states > POLICY_ITERATION_UP_TO
}

/// What one [`TabularLikelihood::evaluate`] computed.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Evaluation {
    /// `ln L_r(D)`.
    pub log_likelihood: f32,
    /// How the MDP solve ended.
    pub solve: SolveReport,
    /// How the adjoint solve ended (`None` when no gradient was asked for).
    pub adjoint: Option<SolveReport>,
}

/// The tabular IRL likelihood: an MDP, a reward model and the expert's confidence `eta`.
///
/// Every method works in a caller-provided [`WorkspaceMut`], whose values and adjoint carry
/// over from call to call as warm starts.
#[derive(Clone, Copy, Debug)]
pub struct TabularLikelihood<'a, M> {
    mdp: Mdp<'a>,
    model: M,
    eta: f32,
    solve_options: SolveOptions,
    adjoint_options: SolveOptions,
    /// What solves the values past 65,535 states, when lent ([`Self::with_values_solver`]).
    values_solver: Option<&'a dyn ValuesSolver>,
}

fn limit(report: &SolveReport) -> u32 {
    u32::from(report.status == SolveStatus::IterationLimit)
}

impl<'a, M: RewardModel> TabularLikelihood<'a, M> {
    /// Checks that the model's reward fits the MDP and that `eta >= 0` is finite.
    pub fn new_checked(mdp: Mdp<'a>, model: M, eta: f32) -> Result<Self, Error> {
        check_eta(eta)?;
        let expected = model.kind().len(mdp.num_states(), mdp.num_actions());
        if model.reward_len() != expected {
            return Err(Error::Shape {
                field: Field::Reward,
                expected,
                got: model.reward_len(),
            });
        }
        Ok(TabularLikelihood {
            mdp,
            model,
            eta,
            solve_options: SolveOptions::DEFAULT,
            adjoint_options: SolveOptions {
                tolerance: 1e-6,
                max_iterations: 100_000,
            },
            values_solver: None,
        })
    }

    /// Lends `solver` the value iterations of the solves past 65,535 states (the wide
    /// layouts': [`Likelihood::solve`] and the warm solves of [`Likelihood::solve_near`]),
    /// such as the host's value iteration on several threads: each solve's values are
    /// `solver`'s, its `Q` their backup, its report `solver`'s. Smaller MDPs keep the core's
    /// solvers, and with them their bits; the adjoint solves of the gradient stay the core's.
    pub fn with_values_solver(mut self, solver: &'a dyn ValuesSolver) -> Self {
        self.values_solver = Some(solver);
        self
    }

    /// Replaces the stopping settings of the MDP solve and of the adjoint solve.
    pub fn with_options(
        mut self,
        solve: SolveOptions,
        adjoint: SolveOptions,
    ) -> Result<Self, Error> {
        solve.check()?;
        adjoint.check()?;
        self.solve_options = solve;
        self.adjoint_options = adjoint;
        Ok(self)
    }

    /// The MDP.
    pub fn mdp(&self) -> &Mdp<'a> {
        &self.mdp
    }

    /// The reward model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// `eta`.
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// The MDP solve's stopping settings.
    pub fn solve_options(&self) -> SolveOptions {
        self.solve_options
    }

    /// The adjoint solve's stopping settings.
    pub fn adjoint_options(&self) -> SolveOptions {
        self.adjoint_options
    }

    fn check(&self, theta: &[f32], ws: &WorkspaceMut<'_>) -> Result<(), Error> {
        ws.check_dims(self.mdp.num_states(), self.mdp.num_actions())?;
        check_len(Field::Theta, theta, self.model.num_params())?;
        check_finite(Field::Theta, theta)
    }

    /// Writes `r = f(theta)`, solves for `Q*` by value iteration (warm-started from the
    /// workspace's values) and takes the greedy policy; the solve's report (what
    /// [`Likelihood::solve`] does, with the report instead of a [`Cost`]).
    pub fn solve_with_report(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'_>,
    ) -> Result<SolveReport, Error> {
        // The rows lent to `ws` may be another MDP's: not this solve's to vouch for.
        if let Some(rows) = ws.rows.as_deref_mut() {
            rows.forget();
        }
        self.check(theta, ws)?;
        let len = self.model.reward_len();
        // `len <= S A` (checked by `new_checked`); `get` has no panic path (a shorter slice
        // would fail `Reward::new_checked`).
        self.model
            .reward(theta, ws.reward.get_mut(..len).unwrap_or(&mut []));
        let reward = Reward::new_checked(
            &self.mdp,
            self.model.kind(),
            ws.reward.get(..len).unwrap_or(&[]),
        )?;
        let (values, q, rows) = (&mut *ws.values, &mut *ws.q, ws.rows.as_deref_mut());
        let report = self.value_iteration(reward, (values, q, rows))?;
        solve::greedy_policy(ws.q, self.mdp.num_actions(), ws.policy)?;
        Ok(report)
    }

    /// The gradient at the workspace's solution (what [`LikelihoodGradient::gradient`] does),
    /// with the adjoint solve's report.
    pub fn gradient_with_report(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'_>,
        demo: &Demonstration<'_>,
        grad_theta: &mut [f32],
    ) -> Result<SolveReport, Error> {
        self.check(theta, ws)?;
        let (s, a_n) = (self.mdp.num_states(), self.mdp.num_actions());
        demo.check_fits(s, a_n)?;
        check_len(Field::Buffer, grad_theta, self.model.num_params())?;
        // eq. 7: g = dLogLik/dQ*.
        let policy = BoltzmannPolicy::new_checked(ws.q, a_n, self.eta)?;
        policy.dloglik_dq_unchecked(demo, ws.grad_state_action);
        let report = gradient::reward_gradient(&self.mdp, ws, self.adjoint_options);
        let len = self.model.reward_len();
        // `len <= S A` and `a_n >= 1` (checked); `get`, `max(1)` and the checked copy leave
        // no panic path.
        let grad_reward = ws.grad_reward.get_mut(..len).unwrap_or(&mut []);
        match self.model.kind() {
            RewardKind::StateAction => {
                crate::error::copy_checked(grad_reward, ws.grad_state_action)
            }
            RewardKind::State => {
                for (gr, row) in grad_reward
                    .iter_mut()
                    .zip(ws.grad_state_action.chunks_exact(a_n.max(1)))
                {
                    *gr = row.iter().sum();
                }
            }
        }
        self.model
            .vjp(theta, ws.grad_reward.get(..len).unwrap_or(&[]), grad_theta);
        Ok(report)
    }

    /// Solves at `theta`, then returns the log-likelihood of `demo` and, when `grad_theta`
    /// is given, writes the gradient; with the reports of both solves. The gradient leaves
    /// `dLogLik/dr(z,u)` in [`WorkspaceMut::grad_state_action`].
    pub fn evaluate(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'_>,
        demo: &Demonstration<'_>,
        grad_theta: Option<&mut [f32]>,
    ) -> Result<Evaluation, Error> {
        let solve = self.solve_with_report(theta, ws)?;
        let log_likelihood = self.log_likelihood(ws, demo)?;
        let adjoint = match grad_theta {
            Some(g) => Some(self.gradient_with_report(theta, ws, demo, g)?),
            None => None,
        };
        Ok(Evaluation {
            log_likelihood,
            solve,
            adjoint,
        })
    }

    /// The Boltzmann policy of the workspace's current `Q*`.
    pub fn boltzmann<'w>(&self, ws: &'w WorkspaceMut<'_>) -> Result<BoltzmannPolicy<'w>, Error> {
        ws.check_dims(self.mdp.num_states(), self.mdp.num_actions())?;
        BoltzmannPolicy::new_checked(ws.q, self.mdp.num_actions(), self.eta)
    }
}

/// [`solve::value_iteration`] of a workspace's values and `Q`, a small MDP's values copied
/// into the rows lent to the workspace during the sweeps when it has some (not into a stack
/// frame).
fn value_iteration_in(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    (values, q, rows): (&mut [f32], &mut [f32], Option<&mut solve::LentPolicyRows>),
    options: SolveOptions,
) -> Result<solve::SolveReport, Error> {
    match rows {
        Some(rows) => solve::value_iteration_in(mdp, reward, values, q, options, &mut rows.values),
        None => solve::value_iteration(mdp, reward, values, q, options),
    }
}

impl<M: RewardModel> TabularLikelihood<'_, M> {
    /// Value iteration of `reward` into the solution's values and `Q` with the solve's
    /// options: by the lent [`ValuesSolver`] past 65,535 states (`Q` backed up from its
    /// values), by the core otherwise.
    fn value_iteration(
        &self,
        reward: Reward<'_>,
        (values, q, rows): (&mut [f32], &mut [f32], Option<&mut solve::LentPolicyRows>),
    ) -> Result<SolveReport, Error> {
        match self.values_solver {
            Some(solver) if warm_value_iteration(self.mdp.num_states()) => {
                let report = solver.solve_values(&self.mdp, reward, values, self.solve_options)?;
                solve::q_from_values(&self.mdp, reward, values, q)?;
                Ok(report)
            }
            _ => value_iteration_in(&self.mdp, reward, (values, q, rows), self.solve_options),
        }
    }

    /// The body of [`Likelihood::solve_near`]; `own`: `near` is this problem's own solution
    /// ([`Likelihood::solve_near_own`]).
    fn solve_near_from(
        &self,
        theta: &[f32],
        near: &WorkspaceMut<'_>,
        own: bool,
        ws: &mut WorkspaceMut<'_>,
    ) -> Result<Cost, Error> {
        self.check(theta, ws)?;
        near.check_dims(self.mdp.num_states(), self.mdp.num_actions())?;
        let options = self.solve_options;
        let a_n = self.mdp.num_actions();
        let mdp = self.mdp;
        // Same dimensions (checked): copies without length assertions.
        crate::error::copy_checked(ws.values, near.values);
        crate::error::copy_checked(ws.policy, near.policy);
        // The adjoint's warm start too, for a gradient at this point (the MAP's next step).
        crate::error::copy_checked(ws.adjoint, near.adjoint);
        let len = self.model.reward_len();
        // As in `solve_with_report`: `get` has no panic path.
        self.model
            .reward(theta, ws.reward.get_mut(..len).unwrap_or(&mut []));
        let reward =
            Reward::new_checked(&mdp, self.model.kind(), ws.reward.get(..len).unwrap_or(&[]))?;
        if warm_value_iteration(self.mdp.num_states()) {
            let solution = (&mut *ws.values, &mut *ws.q, ws.rows.as_deref_mut());
            return self.value_iteration_near(reward, solution, ws.policy);
        }
        let mut cost = Cost {
            solves: 1,
            ..Cost::ZERO
        };
        // Modified policy iteration: the policy made greedy for the new reward under the old
        // values (one backup), then evaluated and improved (`policy_iteration_rounds`).
        // The states whose reward changed from `near`'s (all when `near` is not own).
        let reward_changed = if own {
            // `near.q` is the backup of `near.values` (copied into `ws.values`) under
            // `near`'s reward: every solve ends with that backup.
            let near_reward = near.reward.get(..len).unwrap_or(&[]);
            let scratch = ws.rows.as_deref_mut().map(|rows| &mut rows.values);
            let near = (near_reward, &*near.q);
            solve::q_from_values_near_in(&mdp, reward, (ws.values, ws.q), near, scratch)?
        } else {
            let scratch = ws.rows.as_deref_mut().map(|rows| &mut rows.values);
            solve::q_from_values_in(&mdp, reward, ws.values, ws.q, scratch)?;
            0..self.mdp.num_states()
        };
        let improved = !solve::is_greedy(ws.q, a_n, ws.policy);
        if improved {
            solve::greedy_policy(ws.q, a_n, ws.policy)?;
        }
        // The tight evaluation reuses the loose one's copy of the policy's rows: in the rows
        // lent to `ws`, which then keep them for the next solve near this one, else in a
        // local copy. An own `near`'s rows are of this MDP, so they are copied and only the
        // states whose action or reward changed recopied.
        let (policy, values, q) = (&mut *ws.policy, &mut *ws.values, &mut *ws.q);
        let (greedy, improved_in_rounds) = match (ws.rows.as_deref_mut(), near.rows.as_deref()) {
            (Some(rows), Some(near_rows)) if own && near_rows.is_held() => {
                rows.copy_from(near_rows);
                let mut evaluator =
                    solve::PolicyEvaluator::resume(&mdp, reward, rows, reward_changed);
                self.policy_iteration_rounds(&mut evaluator, reward, policy, values, q, &mut cost)
            }
            (Some(rows), _) => {
                let mut evaluator = solve::PolicyEvaluator::new(&mdp, reward, rows);
                self.policy_iteration_rounds(&mut evaluator, reward, policy, values, q, &mut cost)
            }
            (None, _) => self.rounds_in_local_rows(reward, policy, values, q, &mut cost),
        }?;
        cost.policy_improvements += u32::from(improved || improved_in_rounds);
        if !greedy {
            let (values, q, rows) = (&mut *ws.values, &mut *ws.q, ws.rows.as_deref_mut());
            let report = value_iteration_in(&mdp, reward, (values, q, rows), options)?;
            cost.value_iterations += 1;
            cost.value_sweeps += report.iterations as u64;
            cost.iteration_limits += limit(&report);
        }
        // Ties to the lowest action index, as everywhere.
        solve::greedy_policy(ws.q, a_n, ws.policy)?;
        Ok(cost)
    }

    /// [`solve_near_from`](Self::solve_near_from) past [`POLICY_ITERATION_UP_TO`] states:
    /// value iteration from the values copied from `near`, then the greedy policy.
    fn value_iteration_near(
        &self,
        reward: Reward<'_>,
        (values, q, rows): (&mut [f32], &mut [f32], Option<&mut solve::LentPolicyRows>),
        policy: &mut [u8],
    ) -> Result<Cost, Error> {
        let report = self.value_iteration(reward, (values, &mut *q, rows))?;
        solve::greedy_policy(q, self.mdp.num_actions(), policy)?;
        Ok(Cost {
            iteration_limits: limit(&report),
            ..Cost::value_iteration(report.iterations)
        })
    }

    /// [`policy_iteration_rounds`](Self::policy_iteration_rounds) over rows of its own, for
    /// a workspace that was lent none. Not inlined: the rows (5.3 KiB) stay in this frame,
    /// not in the solve's, which the lent rows' path runs in too.
    #[inline(never)]
    fn rounds_in_local_rows(
        &self,
        reward: Reward<'_>,
        policy: &mut [u8],
        values: &mut [f32],
        q: &mut [f32],
        cost: &mut Cost,
    ) -> Result<(bool, bool), Error> {
        let mut rows: solve::PolicyRows = solve::PolicyRows::new();
        let mut evaluator = solve::PolicyEvaluator::new(&self.mdp, reward, &mut rows);
        self.policy_iteration_rounds(&mut evaluator, reward, policy, values, q, cost)
    }

    /// The rounds of modified policy iteration after the first improvement: while the policy
    /// keeps changing, each evaluation stops at a loose tolerance (the values only have to be
    /// good enough to improve on); once it is greedy after a loose evaluation, the last
    /// evaluation runs to the full tolerance and the policy is checked once more. `q` ends as
    /// the backup of the last values. Returns whether the policy was greedy after that tight
    /// evaluation (else value iteration has to finish) and whether a round improved it.
    fn policy_iteration_rounds(
        &self,
        evaluator: &mut solve::PolicyEvaluator<'_, '_>,
        reward: Reward<'_>,
        policy: &mut [u8],
        values: &mut [f32],
        q: &mut [f32],
        cost: &mut Cost,
    ) -> Result<(bool, bool), Error> {
        let options = self.solve_options;
        let a_n = self.mdp.num_actions();
        let mdp = self.mdp;
        let loose = SolveOptions {
            tolerance: options.tolerance * LOOSE_EVALUATION,
            ..options
        };
        let mut improved = false;
        let mut tight = false;
        for _ in 0..POLICY_ITERATION_ROUNDS {
            let round = if tight { options } else { loose };
            let evaluation = evaluator.evaluate(policy, values, round)?;
            cost.policy_evaluations += 1;
            cost.evaluation_sweeps += evaluation.iterations as u64;
            if tight {
                cost.iteration_limits += limit(&evaluation);
            }
            let scratch = Some(evaluator.values_scratch());
            solve::q_from_values_in(&mdp, reward, values, q, scratch)?;
            if solve::is_greedy(q, a_n, policy) {
                if tight {
                    return Ok((true, improved));
                }
                tight = true;
            } else {
                tight = false;
                improved = true;
                solve::greedy_policy(q, a_n, policy)?;
            }
        }
        Ok((false, improved))
    }
}

impl<'b, M: RewardModel> Likelihood<WorkspaceMut<'b>> for TabularLikelihood<'_, M> {
    fn num_params(&self) -> usize {
        self.model.num_params()
    }

    fn num_states(&self) -> usize {
        self.mdp.num_states()
    }

    fn num_actions(&self) -> usize {
        self.mdp.num_actions()
    }

    fn reward_len(&self) -> usize {
        self.model.reward_len()
    }

    fn check_solution(&self, solution: &WorkspaceMut<'b>) -> Result<(), Error> {
        solution.check_dims(self.mdp.num_states(), self.mdp.num_actions())
    }

    /// A model of state kind (tabular state, linear features, quadratic) gives every action
    /// of a state the same reward, so the states whose actions all have the same transition
    /// row ([`Transitions::actions_alike`](crate::mdp::Transitions::actions_alike)) have the
    /// same `Q` for every action under every `theta`. A state-action model gives each action
    /// its own reward: every state informs.
    fn uninformative_state(&self, x: usize) -> bool {
        self.num_uninformative_states() > 0 && self.mdp.transitions().actions_alike(x)
    }

    fn transitions(&self) -> Option<Transitions<'_>> {
        Some(*self.mdp.transitions())
    }

    fn num_uninformative_states(&self) -> usize {
        match self.model.kind() {
            RewardKind::State => self.mdp.transitions().num_alike_states(),
            RewardKind::StateAction => 0,
        }
    }

    /// Value iteration warm-started from the workspace's values, then the greedy policy.
    fn solve(&self, theta: &[f32], ws: &mut WorkspaceMut<'b>) -> Result<Cost, Error> {
        let report = self.solve_with_report(theta, ws)?;
        Ok(Cost {
            iteration_limits: limit(&report),
            ..Cost::value_iteration(report.iterations)
        })
    }

    /// Warm policy iteration from `near`'s greedy policy and values: usually that policy is
    /// still greedy for the new reward (one Gauss-Seidel policy evaluation); otherwise one or
    /// two improvements follow, and after a few rounds value iteration finishes the solve.
    /// Past 65,535 states (the 16-bit layouts' limit), value iteration from `near`'s values.
    fn solve_near(
        &self,
        theta: &[f32],
        near: &WorkspaceMut<'b>,
        ws: &mut WorkspaceMut<'b>,
    ) -> Result<Cost, Error> {
        self.solve_near_from(theta, near, false, ws)
    }

    /// [`solve_near`](Likelihood::solve_near), knowing that `near`'s `Q` is the backup of its
    /// values under its reward, and that its policy rows (when lent) are of this MDP: the
    /// first backup recomputes only the states whose reward changed, and the first evaluation
    /// recopies only the rows of the states whose action or reward changed. The same bits.
    fn solve_near_own(
        &self,
        theta: &[f32],
        near: OwnSolution<'_, WorkspaceMut<'b>>,
        ws: &mut WorkspaceMut<'b>,
    ) -> Result<Cost, Error> {
        self.solve_near_from(theta, near.get(), true, ws)
    }

    fn log_likelihood(
        &self,
        ws: &WorkspaceMut<'b>,
        demo: &Demonstration<'_>,
    ) -> Result<f32, Error> {
        let (s, a_n) = (self.mdp.num_states(), self.mdp.num_actions());
        ws.check_dims(s, a_n)?;
        demo.check_fits(s, a_n)?;
        let policy = BoltzmannPolicy::new_checked(ws.q, a_n, self.eta)?;
        Ok(policy.log_likelihood_unchecked(demo))
    }

    fn write_policy(&self, ws: &WorkspaceMut<'b>, out: &mut [f32]) -> Result<(), Error> {
        self.boltzmann(ws)?.write_probs(out)
    }

    fn reward<'s>(&self, ws: &'s WorkspaceMut<'b>) -> &'s [f32] {
        let len = self.model.reward_len().min(ws.reward.len());
        &ws.reward[..len]
    }

    fn greedy_policy<'s>(&self, ws: &'s WorkspaceMut<'b>) -> &'s [u8] {
        ws.policy
    }

    fn q_values<'s>(&self, ws: &'s WorkspaceMut<'b>) -> Option<&'s [f32]> {
        Some(ws.q)
    }

    /// Each row evaluated by [`solve::evaluate_policy`] with the row as a state reward, from
    /// `V = 0`, with the likelihood's solve options; a value below 0 (the rounding of a state
    /// where `policy` is optimal) is written as 0.
    fn value_differences(
        &self,
        policy: &[u8],
        losses: &mut [f32],
        scratch: &mut [f32],
    ) -> Result<bool, Error> {
        let s = self.mdp.num_states();
        check_len(Field::Policy, policy, s)?;
        check_len(Field::Values, scratch, s)?;
        if !losses.len().is_multiple_of(s.max(1)) {
            return Err(Error::Shape {
                field: Field::Samples,
                expected: (losses.len() / s.max(1) + 1) * s,
                got: losses.len(),
            });
        }
        for row in losses.chunks_exact_mut(s.max(1)) {
            scratch.fill(0.0);
            let reward = Reward::new_checked(&self.mdp, RewardKind::State, row)?;
            solve::evaluate_policy(&self.mdp, reward, policy, scratch, self.solve_options)?;
            for (loss, &v) in row.iter_mut().zip(scratch.iter()) {
                *loss = v.max(0.0);
            }
        }
        Ok(true)
    }
}

impl<'b, M: RewardModel> LikelihoodGradient<WorkspaceMut<'b>> for TabularLikelihood<'_, M> {
    /// Eqs. 6-8: with the greedy policy held fixed, `dLogLik/dr(z,u) = g(z,u) + mu(z)
    /// pi*(z,u)` where the adjoint `mu` solves `mu = d + gamma P_pi^T mu`, `d = gamma P^T g`
    /// (warm-started from the workspace's previous `mu`); then the model's vector-Jacobian
    /// product.
    fn gradient(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'b>,
        demo: &Demonstration<'_>,
        grad: &mut [f32],
    ) -> Result<Cost, Error> {
        let report = self.gradient_with_report(theta, ws, demo, grad)?;
        Ok(Cost {
            gradients: 1,
            adjoint_iterations: report.iterations as u64,
            iteration_limits: limit(&report),
            ..Cost::ZERO
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::likelihood::LogPosterior;
    use crate::mdp::{PaddedStorage, Pair};
    use crate::model::Tabular;
    use crate::prior::BoxPrior;
    use crate::sampler::{PolicyWalk, WalkStep};
    use crate::solve::{LentPolicyRows, PolicyRows};
    use crate::workspace::Workspace;
    use crate::worlds::{GridWorld, World};
    use rand_core::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Four workspaces over `owned`, the first two lent `rows`.
    fn two_with_rows_two_without<'a>(
        owned: &'a mut [Workspace<100, 4>; 4],
        rows: &'a mut [PolicyRows; 2],
    ) -> [WorkspaceMut<'a>; 4] {
        let [o0, o1, r0, r1] = owned;
        let [rows0, rows1] = rows;
        [
            o0.view().with_policy_rows(rows0),
            o1.view().with_policy_rows(rows1),
            r0.view(),
            r1.view(),
        ]
    }

    /// The same answer, bit for bit: values, `Q`, policy and reward.
    fn assert_same(a: &WorkspaceMut<'_>, b: &WorkspaceMut<'_>, what: &str) {
        let bits = |v: &[f32]| {
            v.iter()
                .map(|x| x.to_bits())
                .collect::<heapless::Vec<u32, 400>>()
        };
        assert_eq!(bits(a.values()), bits(b.values()), "values, {what}");
        assert_eq!(bits(a.q()), bits(b.q()), "Q, {what}");
        assert_eq!(a.policy(), b.policy(), "policy, {what}");
        assert_eq!(bits(a.reward()), bits(b.reward()), "reward, {what}");
    }

    /// `solve_near_own` (the first backup only where the reward changed, the rows resumed
    /// from `near`'s) gives `solve_near`'s bits and cost along a walk of single-parameter
    /// steps with an occasional large one (which changes the greedy policy), for a state and
    /// a state-action reward; the walk keeps its proposal every other step. Rows of another
    /// MDP (slip 0.3) are never resumed: not by a `solve_near` from a solution that holds
    /// them, and not after a `solve`, which drops them.
    #[test]
    fn solving_near_an_own_solution_gives_the_bits_of_solving_near_it() {
        let mut storage = PaddedStorage::<100, 4>::new();
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let mut other_storage = PaddedStorage::<100, 4>::new();
        let other = GridWorld::new_checked(10, 10, 0.3).unwrap();
        let other = other.build_into_padded(&mut other_storage).unwrap();
        let other = Mdp::new_checked(other, 0.95).unwrap();
        for (kind, len) in [(RewardKind::State, 100), (RewardKind::StateAction, 400)] {
            let problem =
                TabularLikelihood::new_checked(mdp, Tabular::new(kind, 100, 4), 5.0).unwrap();
            let other =
                TabularLikelihood::new_checked(other, Tabular::new(kind, 100, 4), 5.0).unwrap();
            let mut owned = [const { Workspace::<100, 4>::new() }; 4];
            let mut rows = [<PolicyRows>::new(), <PolicyRows>::new()];
            let [mut own, mut own_proposal, mut plain, mut plain_proposal] =
                two_with_rows_two_without(&mut owned, &mut rows);
            let mut theta = [0.5f32; 400];
            let theta = &mut theta[..len];
            // Rows of the other MDP in `own`, and the same solution without rows in `plain`.
            other.solve(theta, &mut own).unwrap();
            other.solve_near(theta, &own, &mut own_proposal).unwrap();
            core::mem::swap(&mut own, &mut own_proposal);
            other.solve(theta, &mut plain).unwrap();
            other
                .solve_near(theta, &plain, &mut plain_proposal)
                .unwrap();
            // A solve near it that is not this problem's own starts its rows afresh.
            let a = problem.solve_near(theta, &own, &mut own_proposal).unwrap();
            let b = problem
                .solve_near(theta, &plain_proposal, &mut plain)
                .unwrap();
            assert_eq!(a, b, "{kind:?}, near another MDP's rows");
            assert_same(&own_proposal, &plain, "near another MDP's rows");
            // The same cold start in both (a solve starts from the values it finds), the
            // rows `own` holds dropped.
            own.reset();
            plain.reset();
            problem.solve(theta, &mut own).unwrap();
            problem.solve(theta, &mut plain).unwrap();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
            let mut improvements = 0;
            for step in 0..200 {
                let i = crate::random::below(&mut rng, len as u32) as usize;
                let change = if step % 25 == 24 { 3.0 } else { 0.05 };
                let mut proposal = [0.0f32; 400];
                let proposal = &mut proposal[..len];
                proposal.copy_from_slice(theta);
                proposal[i] += if rng.next_u32() & 1 == 1 {
                    change
                } else {
                    -change
                };
                let near = OwnSolution::new(&own);
                let a = problem
                    .solve_near_own(proposal, near, &mut own_proposal)
                    .unwrap();
                let b = problem
                    .solve_near(proposal, &plain, &mut plain_proposal)
                    .unwrap();
                let what = format_args!("{kind:?}, step {step}");
                assert_eq!(a, b, "cost, {what}");
                assert_same(&own_proposal, &plain_proposal, &alloc_free(what));
                improvements += a.policy_improvements;
                if step % 2 == 0 {
                    core::mem::swap(&mut own, &mut own_proposal);
                    core::mem::swap(&mut plain, &mut plain_proposal);
                    theta.copy_from_slice(proposal);
                }
            }
            assert!(improvements >= 4, "{kind:?}: {improvements} improvements");
        }
    }

    /// Lent rows are kept through a reborrow and filled by a solve near another solution;
    /// lending them again drops what they hold, and so does a `solve`.
    #[test]
    fn lent_policy_rows_are_held_until_lent_again_or_solved_over() {
        let mut storage = PaddedStorage::<100, 4>::new();
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let problem =
            TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 100, 4), 5.0)
                .unwrap();
        let theta = [0.5f32; 100];
        let (mut near, mut owned) = (Workspace::<100, 4>::new(), Workspace::<100, 4>::new());
        let mut near = near.view();
        problem.solve(&theta, &mut near).unwrap();
        let mut rows = <PolicyRows>::new();
        {
            let mut ws = owned.view().with_policy_rows(&mut rows);
            let mut again = ws.reborrow();
            assert!(again.rows.is_some());
            problem.solve_near(&theta, &near, &mut again).unwrap();
        }
        assert!(rows.is_held());
        let mut ws = owned.view().with_policy_rows(&mut rows);
        assert!(!ws.rows.as_deref().is_some_and(LentPolicyRows::is_held));
        problem.solve_near(&theta, &near, &mut ws).unwrap();
        assert!(ws.rows.as_deref().is_some_and(LentPolicyRows::is_held));
        problem.solve(&theta, &mut ws).unwrap();
        assert!(!ws.rows.as_deref().is_some_and(LentPolicyRows::is_held));
    }

    /// The likelihood's dimensions are the problem's, and a workspace of other dimensions is
    /// refused: the samplers check their workspaces with `check_solution` before any solve.
    #[test]
    fn a_problem_reports_its_dimensions_and_refuses_another_workspace() {
        let mut storage = PaddedStorage::<100, 4>::new();
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        for (kind, len) in [(RewardKind::State, 100), (RewardKind::StateAction, 400)] {
            let problem =
                TabularLikelihood::new_checked(mdp, Tabular::new(kind, 100, 4), 5.0).unwrap();
            let l: &dyn Likelihood<WorkspaceMut<'_>> = &problem;
            let dims = (
                l.num_params(),
                l.num_states(),
                l.num_actions(),
                l.reward_len(),
            );
            assert_eq!(dims, (len, 100, 4, len));
            let (mut fits, mut other) = (Workspace::<100, 4>::new(), Workspace::<99, 4>::new());
            assert_eq!(l.check_solution(&fits.view()), Ok(()));
            let refused = l.check_solution(&other.view());
            assert!(matches!(
                refused,
                Err(Error::Shape {
                    expected: 100,
                    got: 99,
                    ..
                })
            ));
        }
    }

    /// A test message without an allocator: the first 64 bytes of `args`.
    fn alloc_free(args: core::fmt::Arguments<'_>) -> heapless::String<64> {
        let mut s = heapless::String::new();
        let _ = core::fmt::write(&mut s, args);
        s
    }

    /// PolicyWalk over workspaces with policy rows lent takes the same chain as over
    /// workspaces without: the same parameters, log-posterior, acceptances and costs at each
    /// step.
    #[test]
    fn a_walk_with_policy_rows_takes_the_chain_of_one_without() {
        let mut storage = PaddedStorage::<100, 4>::new();
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let pairs: [Pair; 20] = core::array::from_fn(|k| Pair {
            state: ((k * 37) % 100) as crate::StateId,
            action: ((k * 5) % 4) as u8,
        });
        let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
        let problem =
            TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 100, 4), 5.0)
                .unwrap();
        let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
        let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
        let mut owned = [const { Workspace::<100, 4>::new() }; 4];
        let mut rows = [<PolicyRows>::new(), <PolicyRows>::new()];
        let [mut a0, mut a1, mut b0, mut b1] = two_with_rows_two_without(&mut owned, &mut rows);
        let mut params = [[0.5f32; 100]; 4];
        let [ta, pa, tb, pb] = &mut params;
        let step = WalkStep::Uniform(0.05);
        let mut with = PolicyWalk::new_checked(posterior, step, &mut a0, &mut a1, ta, pa).unwrap();
        let mut without =
            PolicyWalk::new_checked(posterior, step, &mut b0, &mut b1, tb, pb).unwrap();
        let (mut rng_a, mut rng_b) = (
            Xoshiro256PlusPlus::seed_from_u64(3),
            Xoshiro256PlusPlus::seed_from_u64(3),
        );
        for step in 0..300 {
            let accepted = with.step(&mut rng_a).unwrap();
            assert_eq!(accepted, without.step(&mut rng_b).unwrap(), "step {step}");
            assert_eq!(with.theta(), without.theta(), "step {step}");
            let (lp_a, lp_b) = (with.log_posterior(), without.log_posterior());
            assert_eq!(lp_a.to_bits(), lp_b.to_bits(), "step {step}");
        }
        assert_eq!(with.report(), without.report());
        assert!(with.report().full_solves > 1, "{:?}", with.report());
    }
}
