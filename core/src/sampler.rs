//! Posterior samplers: MCMC PolicyWalk (Algorithm 1) and the fixed-size local sampler
//! around the MAP (Algorithm 2).
//!
//! Both stream every sample into a [`PosteriorSummary`] (its Boltzmann policy, its reward and
//! its weight) and can also write the sampled parameters into caller storage.

use rand_core::Rng;

use crate::entropy::PosteriorSummary;
use crate::error::{Error, Field, check_finite, check_len};
use crate::gradient::Problem;
use crate::likelihood::BoltzmannPolicy;
use crate::map::BoxPrior;
use crate::math;
use crate::mdp::Reward;
use crate::model::RewardModel;
use crate::observe::Observer;
use crate::random;
use crate::solve;
use crate::workspace::WorkspaceMut;

/// Policy-iteration rounds of one PolicyWalk proposal before value iteration takes over.
const POLICY_ITERATION_ROUNDS: u32 = 8;

/// Burn-in and thinning of a PolicyWalk run.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WalkOptions {
    /// The grid step `delta` of the walk.
    pub delta: f32,
    /// Steps discarded before the first sample.
    pub burn_in: u32,
    /// Steps between two kept samples (1 keeps every step).
    pub thinning: u32,
}

/// What an observer of [`PolicyWalk`] sees after each step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WalkIterate {
    /// Steps so far.
    pub step: u32,
    /// Whether this step's proposal was accepted.
    pub accepted: bool,
    /// The chain's current log-likelihood.
    pub log_likelihood: f32,
    /// MDP solves so far (policy evaluations and full solves).
    pub solves: u32,
}

/// Counts of a PolicyWalk run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WalkReport {
    /// Steps taken.
    pub steps: u32,
    /// Proposals accepted.
    pub accepted: u32,
    /// Proposals that left the box (rejected without a solve).
    pub off_box: u32,
    /// MDP solves: one per in-box proposal, and the initial solve. A proposal's solve is
    /// policy iteration from the current greedy policy (warm-started): usually one policy
    /// evaluation, more when the policy must improve.
    pub solves: u32,
    /// Of those, the solves where the current policy was no longer greedy (policy
    /// improvement, or value iteration after a few rounds), and the initial solve.
    pub full_solves: u32,
    /// Policy-evaluation sweeps over all proposals (the walk's main cost).
    pub evaluation_sweeps: u64,
}

impl WalkReport {
    /// `accepted / steps` (0 before the first step).
    pub fn acceptance(&self) -> f32 {
        if self.steps == 0 {
            0.0
        } else {
            self.accepted as f32 / self.steps as f32
        }
    }
}

/// The PolicyWalk chain (Ramachandran and Amir 2007; the paper's inference method 2) over a
/// grid of step `delta` in the box prior.
///
/// Each step picks a coordinate and a direction uniformly and proposes `theta +- delta e_i`.
/// A proposal off the box is rejected (the chain stays, which keeps the proposal symmetric).
/// Otherwise the current greedy policy is evaluated under the proposed reward first; only
/// when it stops being greedy does a full value iteration run (warm-started). The proposal is
/// accepted with probability `min(1, exp(ll' - ll))`, all in log space.
#[derive(Debug)]
pub struct PolicyWalk<'p, 'a, 'b, M> {
    problem: &'p Problem<'a, M>,
    prior: BoxPrior<'p>,
    delta: f32,
    current: WorkspaceMut<'b>,
    proposal: WorkspaceMut<'b>,
    theta: &'b mut [f32],
    proposal_theta: &'b mut [f32],
    log_likelihood: f32,
    report: WalkReport,
}

impl<'p, 'a, 'b, M: RewardModel> PolicyWalk<'p, 'a, 'b, M> {
    /// Starts the chain at `theta` (inside the box), solving there once in `current`.
    /// `proposal` is a second workspace of the same size; `theta` and `proposal_theta` have
    /// length `P`.
    pub fn new_checked(
        problem: &'p Problem<'a, M>,
        prior: BoxPrior<'p>,
        delta: f32,
        mut current: WorkspaceMut<'b>,
        proposal: WorkspaceMut<'b>,
        theta: &'b mut [f32],
        proposal_theta: &'b mut [f32],
    ) -> Result<Self, Error> {
        let p = problem.model().num_params();
        prior.check_params(p)?;
        check_len(Field::Theta, theta, p)?;
        check_len(Field::Buffer, proposal_theta, p)?;
        check_finite(Field::Theta, theta)?;
        if !(delta.is_finite() && delta > 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: delta,
            });
        }
        if !prior.contains(theta) {
            return Err(Error::Bounds {
                at: 0,
                lo: prior.bounds(0).0,
                hi: prior.bounds(0).1,
            });
        }
        proposal.check_dims(current.num_states, current.num_actions)?;
        let eval = problem.evaluate(theta, &mut current, None)?;
        Ok(PolicyWalk {
            problem,
            prior,
            delta,
            current,
            proposal,
            theta,
            proposal_theta,
            log_likelihood: eval.log_likelihood,
            report: WalkReport {
                solves: 1,
                full_solves: 1,
                ..WalkReport::default()
            },
        })
    }

    /// One step of the chain; returns whether the proposal was accepted.
    pub fn step<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<bool, Error> {
        self.report.steps += 1;
        let p = self.theta.len();
        let i = random::below(rng, p as u32) as usize;
        let up = rng.next_u32() & 1 == 1;
        self.proposal_theta.copy_from_slice(self.theta);
        self.proposal_theta[i] += if up { self.delta } else { -self.delta };
        let (lo, hi) = self.prior.bounds(i);
        // A tiny slack absorbs the rounding of repeated +-delta steps on the grid.
        let slack = 1e-4 * self.delta;
        if self.proposal_theta[i] < lo - slack || self.proposal_theta[i] > hi + slack {
            self.report.off_box += 1;
            return Ok(false);
        }
        self.proposal_theta[i] = self.proposal_theta[i].clamp(lo, hi);
        let ll = self.solve_proposal()?;
        // Accept with probability min(1, exp(ll - current)): u in (0, 1], ln u <= 0.
        let u = 1.0 - random::uniform01(rng);
        let accept = math::ln(u) <= ll - self.log_likelihood;
        if accept {
            core::mem::swap(&mut self.current, &mut self.proposal);
            core::mem::swap(&mut self.theta, &mut self.proposal_theta);
            self.log_likelihood = ll;
            self.report.accepted += 1;
        }
        Ok(accept)
    }

    /// Solves the MDP of `proposal_theta` in the proposal workspace: policy evaluation of the
    /// current greedy policy first, value iteration only if that policy is not greedy.
    fn solve_proposal(&mut self) -> Result<f32, Error> {
        let mdp = self.problem.mdp();
        let model = self.problem.model();
        let options = self.problem.solve_options();
        let len = model.reward_len();
        let ws = &mut self.proposal;
        model.reward(self.proposal_theta, &mut ws.reward[..len]);
        let reward = Reward::new_checked(mdp, model.kind(), &ws.reward[..len])?;
        let a_n = mdp.num_actions();
        ws.values.copy_from_slice(self.current.values);
        ws.policy.copy_from_slice(self.current.policy);
        self.report.solves += 1;
        // Policy iteration from the current policy, warm-started: evaluate, and improve while
        // the policy is not greedy. Usually the current policy is still greedy (one
        // evaluation); otherwise one or two improvements follow. Near-ties can make f32
        // policy iteration cycle, so after a few rounds value iteration finishes the solve.
        let mut greedy = false;
        for round in 0..POLICY_ITERATION_ROUNDS {
            let evaluation = solve::evaluate_policy(mdp, reward, ws.policy, ws.values, options)?;
            self.report.evaluation_sweeps += evaluation.iterations as u64;
            solve::q_from_values(mdp, reward, ws.values, ws.q)?;
            if solve::is_greedy(ws.q, a_n, ws.policy) {
                greedy = true;
                break;
            }
            if round == 0 {
                self.report.full_solves += 1;
            }
            solve::greedy_policy(ws.q, a_n, ws.policy)?;
        }
        if !greedy {
            solve::value_iteration(mdp, reward, ws.values, ws.values_scratch, ws.q, options)?;
        }
        // Ties to the lowest action index, as everywhere.
        solve::greedy_policy(ws.q, a_n, ws.policy)?;
        self.problem.log_likelihood(ws)
    }

    /// Adds the current state of the chain to `summary`; `policy_buffer` (length `S A`)
    /// receives its Boltzmann policy.
    pub fn record(
        &self,
        summary: &mut PosteriorSummary<'_>,
        policy_buffer: &mut [f32],
    ) -> Result<(), Error> {
        BoltzmannPolicy::new_checked(
            self.current.q,
            self.problem.mdp().num_actions(),
            self.problem.eta(),
        )?
        .write_probs(policy_buffer)?;
        let len = self.problem.model().reward_len();
        summary.add(policy_buffer, &self.current.reward[..len])
    }

    /// The current `theta`.
    pub fn theta(&self) -> &[f32] {
        self.theta
    }

    /// The current log-likelihood.
    pub fn log_likelihood(&self) -> f32 {
        self.log_likelihood
    }

    /// The counts so far.
    pub fn report(&self) -> WalkReport {
        self.report
    }

    /// The workspace of the current state (its `Q*`, policy, reward).
    pub fn current(&self) -> &WorkspaceMut<'b> {
        &self.current
    }

    /// Runs `burn_in` steps, then `num_samples` samples each `thinning` steps apart: each is
    /// recorded into `summary` and, when `samples` is not empty, its `theta` written to row
    /// `i` of `samples` (length `num_samples * P`).
    #[allow(clippy::too_many_arguments)]
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        rng: &mut R,
        options: WalkOptions,
        num_samples: usize,
        summary: &mut PosteriorSummary<'_>,
        policy_buffer: &mut [f32],
        samples: &mut [f32],
        observer: &mut impl Observer<WalkIterate>,
    ) -> Result<WalkReport, Error> {
        let p = self.theta.len();
        if !samples.is_empty() {
            check_len(Field::Samples, samples, num_samples.saturating_mul(p))?;
        }
        check_len(Field::Buffer, policy_buffer, self.current.q.len())?;
        let thinning = options.thinning.max(1);
        let mut run_steps = |walk: &mut Self, rng: &mut R, n: u32| -> Result<(), Error> {
            for _ in 0..n {
                let accepted = walk.step(rng)?;
                observer.observe(&WalkIterate {
                    step: walk.report.steps,
                    accepted,
                    log_likelihood: walk.log_likelihood,
                    solves: walk.report.solves,
                });
            }
            Ok(())
        };
        run_steps(self, rng, options.burn_in)?;
        for i in 0..num_samples {
            run_steps(self, rng, thinning)?;
            self.record(summary, policy_buffer)?;
            if let Some(row) = samples.get_mut(i * p..(i + 1) * p) {
                row.copy_from_slice(self.theta);
            }
        }
        Ok(self.report)
    }
}

/// The proposal distribution of the local sampler.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LocalProposal {
    /// Uniform in the ball `|theta - theta*| <= eps`.
    UniformBall,
    /// Gaussian around `theta*` with standard deviation `eps` per coordinate.
    Gaussian,
}

/// What the local sampler does with a point outside the box prior.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum OffBox {
    /// Weight zero (exact importance sampling; no solve is spent on it).
    Reject,
    /// Clamp it into the box and weight it by its likelihood (approximate: near a box face the
    /// proposal density is folded onto the face). With a MAP on the boundary of a
    /// high-dimensional box nearly every ball point is off the box, so this is the choice that
    /// keeps `N` useful samples there.
    Clamp,
}

/// Settings of the local sampler.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalOptions {
    /// The ball radius (or the Gaussian's standard deviation) `eps`.
    pub radius: f32,
    /// The proposal.
    pub proposal: LocalProposal,
    /// Off-box points.
    pub off_box: OffBox,
}

/// Counts of a local-sampler run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalReport {
    /// Points drawn.
    pub samples: u32,
    /// MDP solves spent (one per point kept).
    pub solves: u32,
    /// Points rejected for leaving the box.
    pub off_box: u32,
}

/// The local sampler of Algorithm 2: `N` points around the MAP `center`, each solved once
/// (warm-started from the previous solve in `ws`), weighted by
/// `prior * likelihood / proposal` and streamed into `summary` (which normalises the weights).
///
/// `theta` (length `P`) is working space; `samples` (empty, or `N * P`) and `log_weights`
/// (empty, or `N`) receive the points and their unnormalised log weights when given.
#[allow(clippy::too_many_arguments)]
pub fn local_sampler<M: RewardModel, R: Rng + ?Sized>(
    problem: &Problem<'_, M>,
    prior: &BoxPrior<'_>,
    center: &[f32],
    options: LocalOptions,
    num_samples: usize,
    rng: &mut R,
    ws: &mut WorkspaceMut<'_>,
    theta: &mut [f32],
    summary: &mut PosteriorSummary<'_>,
    policy_buffer: &mut [f32],
    samples: &mut [f32],
    log_weights: &mut [f32],
) -> Result<LocalReport, Error> {
    let p = problem.model().num_params();
    prior.check_params(p)?;
    check_len(Field::Theta, center, p)?;
    check_finite(Field::Theta, center)?;
    check_len(Field::Buffer, theta, p)?;
    check_len(Field::Buffer, policy_buffer, ws.q.len())?;
    if !samples.is_empty() {
        check_len(Field::Samples, samples, num_samples.saturating_mul(p))?;
    }
    if !log_weights.is_empty() {
        check_len(Field::Samples, log_weights, num_samples)?;
    }
    if !(options.radius.is_finite() && options.radius > 0.0) {
        return Err(Error::OutOfRange {
            field: Field::Option,
            at: 0,
            value: options.radius,
        });
    }
    let mut report = LocalReport::default();
    let len = problem.model().reward_len();
    for i in 0..num_samples {
        report.samples += 1;
        // Draw a direction from P normals; its length decides the point.
        let mut norm2 = 0.0f32;
        for t in theta.iter_mut() {
            let z = random::standard_normal(rng);
            *t = z;
            norm2 += z * z;
        }
        let mut log_proposal = 0.0f32;
        match options.proposal {
            LocalProposal::UniformBall => {
                // Radius eps * u^(1/P) makes the point uniform in the ball; the density is
                // constant, so it drops out of the normalised weights.
                let u = 1.0 - random::uniform01(rng);
                let r = options.radius * math::exp(math::ln(u) / p as f32);
                let scale = if norm2 > 0.0 {
                    r / math::sqrt(norm2)
                } else {
                    0.0
                };
                for (t, &c) in theta.iter_mut().zip(center) {
                    *t = c + scale * *t;
                }
            }
            LocalProposal::Gaussian => {
                // ln q(theta) = -|z|^2 / 2 + const.
                log_proposal = -0.5 * norm2;
                for (t, &c) in theta.iter_mut().zip(center) {
                    *t = c + options.radius * *t;
                }
            }
        }
        let inside = prior.contains(theta);
        let log_weight = if !inside && options.off_box == OffBox::Reject {
            report.off_box += 1;
            f32::NEG_INFINITY
        } else {
            prior.project(theta);
            problem.solve(theta, ws)?;
            report.solves += 1;
            problem.log_likelihood(ws)? - log_proposal
        };
        if log_weight == f32::NEG_INFINITY {
            summary.add_log_weighted(policy_buffer, &ws.reward[..len], log_weight)?;
        } else {
            problem.boltzmann(ws)?.write_probs(policy_buffer)?;
            summary.add_log_weighted(policy_buffer, &ws.reward[..len], log_weight)?;
        }
        if let Some(row) = samples.get_mut(i * p..(i + 1) * p) {
            row.copy_from_slice(theta);
        }
        if let Some(w) = log_weights.get_mut(i) {
            *w = log_weight;
        }
    }
    Ok(report)
}
