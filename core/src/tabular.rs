//! The tabular MDP's likelihood: an MDP solved exactly for `Q*` (value iteration, or warm
//! policy iteration near an earlier solution), a parameterised reward `r = f(theta)`
//! ([`crate::model`]) and the Boltzmann expert with confidence `eta` (paper eq. 2), with the
//! gradient of eqs. 6-8 by the adjoint `T^T mu = d` ([`crate::gradient`]).
//!
//! [`Problem`] implements [`Likelihood`] and [`LikelihoodGradient`] over a [`WorkspaceMut`],
//! which holds one solution (reward, `V`, `Q*`, greedy policy) and the warm starts of the
//! next solve and of the next adjoint solve.

use crate::error::{Error, Field, check_finite, check_len};
use crate::gradient;
use crate::likelihood::{BoltzmannPolicy, check_eta};
use crate::mdp::{Demonstration, Mdp, Reward, RewardKind};
use crate::model::RewardModel;
use crate::problem::{Cost, Likelihood, LikelihoodGradient};
use crate::solve::{self, SolveOptions, SolveReport, SolveStatus};
use crate::workspace::WorkspaceMut;

/// Rounds of policy iteration in [`Likelihood::solve_near`] before value iteration takes over
/// (near-ties can make `f32` policy iteration cycle).
const POLICY_ITERATION_ROUNDS: u32 = 8;

/// The loose evaluations of [`Likelihood::solve_near`] stop at this many times the solve's
/// tolerance.
const LOOSE_EVALUATION: f32 = 1000.0;

/// What one [`Problem::evaluate`] computed.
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
pub struct Problem<'a, M> {
    mdp: Mdp<'a>,
    model: M,
    eta: f32,
    solve_options: SolveOptions,
    adjoint_options: SolveOptions,
}

fn limit(report: &SolveReport) -> u32 {
    u32::from(report.status == SolveStatus::IterationLimit)
}

impl<'a, M: RewardModel> Problem<'a, M> {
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
        Ok(Problem {
            mdp,
            model,
            eta,
            solve_options: SolveOptions::DEFAULT,
            adjoint_options: SolveOptions {
                tolerance: 1e-6,
                max_iterations: 100_000,
            },
        })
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
        let report =
            solve::value_iteration(&self.mdp, reward, ws.values, ws.q, self.solve_options)?;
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

impl<'b, M: RewardModel> Likelihood<WorkspaceMut<'b>> for Problem<'_, M> {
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
    fn solve_near(
        &self,
        theta: &[f32],
        near: &WorkspaceMut<'b>,
        ws: &mut WorkspaceMut<'b>,
    ) -> Result<Cost, Error> {
        self.check(theta, ws)?;
        self.check_solution(near)?;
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
        let mut cost = Cost {
            solves: 1,
            ..Cost::ZERO
        };
        // Modified policy iteration: the policy is first made greedy for the new reward under
        // the old values (one backup); while it keeps changing, each evaluation stops at a
        // loose tolerance (the values only have to be good enough to improve on); once it is
        // greedy after a loose evaluation, the last evaluation runs to the full tolerance and
        // the policy is checked once more.
        let loose = SolveOptions {
            tolerance: options.tolerance * LOOSE_EVALUATION,
            ..options
        };
        solve::q_from_values(&mdp, reward, ws.values, ws.q)?;
        let mut improved = !solve::is_greedy(ws.q, a_n, ws.policy);
        if improved {
            solve::greedy_policy(ws.q, a_n, ws.policy)?;
        }
        let mut greedy = false;
        let mut tight = false;
        // The tight evaluation reuses the loose one's copy of the policy's rows.
        let mut rows = solve::PolicyRows::new();
        let mut evaluator = solve::PolicyEvaluator::new(&mdp, reward, &mut rows);
        for _ in 0..POLICY_ITERATION_ROUNDS {
            let round = if tight { options } else { loose };
            let evaluation = evaluator.evaluate(ws.policy, ws.values, round)?;
            cost.policy_evaluations += 1;
            cost.evaluation_sweeps += evaluation.iterations as u64;
            if tight {
                cost.iteration_limits += limit(&evaluation);
            }
            solve::q_from_values(&mdp, reward, ws.values, ws.q)?;
            if solve::is_greedy(ws.q, a_n, ws.policy) {
                if tight {
                    greedy = true;
                    break;
                }
                tight = true;
            } else {
                tight = false;
                improved = true;
                solve::greedy_policy(ws.q, a_n, ws.policy)?;
            }
        }
        cost.policy_improvements += u32::from(improved);
        if !greedy {
            let report = solve::value_iteration(&mdp, reward, ws.values, ws.q, options)?;
            cost.value_iterations += 1;
            cost.value_sweeps += report.iterations as u64;
            cost.iteration_limits += limit(&report);
        }
        // Ties to the lowest action index, as everywhere.
        solve::greedy_policy(ws.q, a_n, ws.policy)?;
        Ok(cost)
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
}

impl<'b, M: RewardModel> LikelihoodGradient<WorkspaceMut<'b>> for Problem<'_, M> {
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
