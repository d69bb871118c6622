//! The gradient of the log-likelihood with respect to the reward (paper eqs. 6-8).
//!
//! With the greedy policy `pi*` held fixed and `T = I - gamma P_pi*`,
//! `dQ*(x,a)/dr(z,u) = [x=z][a=u] + gamma sum_y P_a(x,y) T^-1(y,z) pi*(z,u)` (eq. 8).
//! Contracting with `g = dLogLik/dQ*` (eq. 7) gives
//! `dLogLik/dr(z,u) = g(z,u) + mu(z) pi*(z,u)`, where `mu = T^-T d` and
//! `d(y) = gamma sum_{x,a} g(x,a) P_a(x,y)`. We never form `T^-1`: the adjoint `mu` solves
//! `mu = d + gamma P_pi*^T mu` by fixed-point iteration over the sparse transitions,
//! warm-started from the previous `mu`; memory O(S A), time O(nonzeros x iterations).
//! A state reward sums over `u`; a parameterised reward applies the model's
//! vector-Jacobian product.

use crate::error::{Error, Field, check_finite, check_len};
use crate::likelihood::{BoltzmannPolicy, check_eta};
use crate::mdp::{Demonstration, Mdp, Reward, RewardKind};
use crate::model::RewardModel;
use crate::solve::{self, SolveOptions, SolveReport};
use crate::workspace::WorkspaceMut;

/// Solves the adjoint system `mu = d + gamma P_pi^T mu` by fixed-point iteration.
///
/// `mu` holds the warm start on entry and the solution on return; `scratch` has length `S`.
/// Stops when the remaining relative error bound `gamma / (1 - gamma) |mu_k+1 - mu_k|_1 /
/// |mu_k+1|_1` falls below `options.tolerance`.
pub fn solve_adjoint(
    mdp: &Mdp<'_>,
    policy: &[u8],
    d: &[f32],
    mu: &mut [f32],
    scratch: &mut [f32],
    options: SolveOptions,
) -> Result<SolveReport, Error> {
    options.check()?;
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Policy, policy, s)?;
    check_len(Field::Buffer, d, s)?;
    check_len(Field::Values, mu, s)?;
    check_len(Field::Buffer, scratch, s)?;
    check_finite(Field::Buffer, d)?;
    check_finite(Field::Values, mu)?;
    if let Some(at) = policy.iter().position(|&a| a as usize >= a_n) {
        return Err(Error::Index {
            field: Field::Policy,
            at,
            value: policy[at] as usize,
            limit: a_n,
        });
    }
    Ok(adjoint_iterations(mdp, policy, d, mu, scratch, options))
}

fn adjoint_iterations(
    mdp: &Mdp<'_>,
    policy: &[u8],
    d: &[f32],
    mu: &mut [f32],
    scratch: &mut [f32],
    options: SolveOptions,
) -> SolveReport {
    let gamma = mdp.gamma();
    let t = mdp.transitions();
    let (_, next, prob) = t.as_slices();
    let a_n = t.num_actions();
    let ratio = if gamma == 0.0 {
        0.0
    } else {
        gamma / (1.0 - gamma)
    };
    let mut iterations = 0;
    let mut stagnation = solve::Stagnation::new();
    loop {
        scratch.copy_from_slice(d);
        for (x, (&pi, &mu_x)) in policy.iter().zip(mu.iter()).enumerate() {
            let (start, end) = t.range(x * a_n + pi as usize);
            let w = gamma * mu_x;
            for (&y, &p) in next[start..end].iter().zip(&prob[start..end]) {
                scratch[y as usize] += w * p;
            }
        }
        let (mut change, mut size) = (0.0f32, 0.0f32);
        for (old, &new) in mu.iter_mut().zip(scratch.iter()) {
            change += (new - *old).abs();
            size += new.abs();
            *old = new;
        }
        iterations += 1;
        let floor = stagnation.stalled(change) || change <= 8.0 * f32::EPSILON * size;
        let status = solve::stop_status(
            ratio * change <= options.tolerance * size,
            floor,
            iterations,
            options.max_iterations,
        );
        if let Some(status) = status {
            return SolveReport {
                status,
                iterations,
                residual: change,
            };
        }
    }
}

impl<M: RewardModel + ?Sized> RewardModel for &M {
    fn num_params(&self) -> usize {
        (**self).num_params()
    }
    fn kind(&self) -> RewardKind {
        (**self).kind()
    }
    fn reward_len(&self) -> usize {
        (**self).reward_len()
    }
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        (**self).reward(theta, out)
    }
    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        (**self).vjp(theta, grad_reward, out)
    }
}

/// What one evaluation of a [`Problem`] computed.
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

/// An IRL problem: an MDP, a reward model, a demonstration and the expert's confidence `eta`.
///
/// Every method works in a caller-provided [`WorkspaceMut`], whose values and adjoint carry
/// over from call to call as warm starts.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a, M> {
    mdp: Mdp<'a>,
    model: M,
    demo: Demonstration<'a>,
    eta: f32,
    solve_options: SolveOptions,
    adjoint_options: SolveOptions,
}

impl<'a, M: RewardModel> Problem<'a, M> {
    /// Checks that the model's reward fits the MDP and that `eta >= 0` is finite. The
    /// demonstration was already checked against the MDP by its constructor, but is checked
    /// again here in case it was made for another MDP.
    pub fn new_checked(
        mdp: Mdp<'a>,
        model: M,
        demo: Demonstration<'a>,
        eta: f32,
    ) -> Result<Self, Error> {
        check_eta(eta)?;
        let expected = model.kind().len(mdp.num_states(), mdp.num_actions());
        if model.reward_len() != expected {
            return Err(Error::Shape {
                field: Field::Reward,
                expected,
                got: model.reward_len(),
            });
        }
        let demo = Demonstration::new_checked(&mdp, demo.pairs())?;
        Ok(Problem {
            mdp,
            model,
            demo,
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

    /// The demonstration.
    pub fn demonstration(&self) -> &Demonstration<'a> {
        &self.demo
    }

    /// Replaces the demonstration (for example after the expert answered a query).
    pub fn set_demonstration(&mut self, demo: Demonstration<'a>) -> Result<(), Error> {
        self.demo = Demonstration::new_checked(&self.mdp, demo.pairs())?;
        Ok(())
    }

    /// `eta`.
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// The MDP solve's stopping settings.
    pub fn solve_options(&self) -> SolveOptions {
        self.solve_options
    }

    fn check(&self, theta: &[f32], ws: &WorkspaceMut<'_>) -> Result<(), Error> {
        ws.check_dims(self.mdp.num_states(), self.mdp.num_actions())?;
        check_len(Field::Theta, theta, self.model.num_params())?;
        check_finite(Field::Theta, theta)
    }

    /// Writes `r = f(theta)` into the workspace, solves for `Q*` (warm-started from the
    /// workspace's values) and takes the greedy policy.
    pub fn solve(&self, theta: &[f32], ws: &mut WorkspaceMut<'_>) -> Result<SolveReport, Error> {
        self.check(theta, ws)?;
        let len = self.model.reward_len();
        self.model.reward(theta, &mut ws.reward[..len]);
        let reward = Reward::new_checked(&self.mdp, self.model.kind(), &ws.reward[..len])?;
        let report = solve::value_iteration(
            &self.mdp,
            reward,
            ws.values,
            ws.values_scratch,
            ws.q,
            self.solve_options,
        )?;
        solve::greedy_policy(ws.q, self.mdp.num_actions(), ws.policy)?;
        Ok(report)
    }

    /// The log-likelihood of the demonstration under the workspace's current `Q*`.
    pub fn log_likelihood(&self, ws: &WorkspaceMut<'_>) -> Result<f32, Error> {
        ws.check_dims(self.mdp.num_states(), self.mdp.num_actions())?;
        let policy = BoltzmannPolicy::new_checked(ws.q, self.mdp.num_actions(), self.eta)?;
        Ok(policy.log_likelihood_unchecked(&self.demo))
    }

    /// The Boltzmann policy of the workspace's current `Q*`.
    pub fn boltzmann<'w>(&self, ws: &'w WorkspaceMut<'_>) -> Result<BoltzmannPolicy<'w>, Error> {
        BoltzmannPolicy::new_checked(ws.q, self.mdp.num_actions(), self.eta)
    }

    /// The gradient at the workspace's current solution (call [`solve`](Self::solve) with the
    /// same `theta` first). Leaves `dLogLik/dr(z,u)` in `ws.grad_state_action`, the gradient
    /// with respect to the model's reward in `ws.grad_reward`, and writes
    /// `dLogLik/dtheta` into `grad_theta`.
    pub fn gradient(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'_>,
        grad_theta: &mut [f32],
    ) -> Result<SolveReport, Error> {
        self.check(theta, ws)?;
        check_len(Field::Buffer, grad_theta, self.model.num_params())?;
        let a_n = self.mdp.num_actions();
        let gamma = self.mdp.gamma();
        // eq. 7: g = dLogLik/dQ*.
        let policy = BoltzmannPolicy::new_checked(ws.q, a_n, self.eta)?;
        policy.dloglik_dq_unchecked(&self.demo, ws.grad_state_action);
        // d = gamma P^T g, into the values scratch (free between solves).
        let d = &mut *ws.values_scratch;
        d.fill(0.0);
        let g = &*ws.grad_state_action;
        self.mdp.transitions().for_each_row(|row, next, prob| {
            let w = gamma * g[row];
            if w != 0.0 {
                for (&y, &p) in next.iter().zip(prob) {
                    d[y as usize] += w * p;
                }
            }
        });
        // mu = T^-T d, warm-started.
        let report = adjoint_iterations(
            &self.mdp,
            ws.policy,
            d,
            ws.adjoint,
            ws.adjoint_scratch,
            self.adjoint_options,
        );
        // eq. 8: dLogLik/dr(z,u) = g(z,u) + mu(z) [u = pi*(z)].
        for (z, (&mu_z, &pi)) in ws.adjoint.iter().zip(ws.policy.iter()).enumerate() {
            ws.grad_state_action[z * a_n + pi as usize] += mu_z;
        }
        let len = self.model.reward_len();
        match self.model.kind() {
            RewardKind::StateAction => ws.grad_reward[..len].copy_from_slice(ws.grad_state_action),
            RewardKind::State => {
                for (gr, row) in ws.grad_reward[..len]
                    .iter_mut()
                    .zip(ws.grad_state_action.chunks_exact(a_n))
                {
                    *gr = row.iter().sum();
                }
            }
        }
        self.model.vjp(theta, &ws.grad_reward[..len], grad_theta);
        Ok(report)
    }

    /// Solves, then returns the log-likelihood and, when `grad_theta` is given, the gradient.
    pub fn evaluate(
        &self,
        theta: &[f32],
        ws: &mut WorkspaceMut<'_>,
        grad_theta: Option<&mut [f32]>,
    ) -> Result<Evaluation, Error> {
        let solve = self.solve(theta, ws)?;
        let log_likelihood = self.log_likelihood(ws)?;
        let adjoint = match grad_theta {
            Some(g) => Some(self.gradient(theta, ws, g)?),
            None => None,
        };
        Ok(Evaluation {
            log_likelihood,
            solve,
            adjoint,
        })
    }
}

/// `sum_u grad_state_action(z, u)`: the gradient with respect to a state reward.
pub fn state_gradient(
    grad_state_action: &[f32],
    num_actions: usize,
    out: &mut [f32],
) -> Result<(), Error> {
    if num_actions == 0 {
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got: 0,
        });
    }
    check_len(
        Field::Buffer,
        grad_state_action,
        out.len().saturating_mul(num_actions),
    )?;
    for (o, row) in out
        .iter_mut()
        .zip(grad_state_action.chunks_exact(num_actions))
    {
        *o = row.iter().sum();
    }
    Ok(())
}
