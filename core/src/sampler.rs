//! Posterior samplers: MCMC PolicyWalk (Algorithm 1) and the fixed-size local sampler
//! around the MAP (Algorithm 2), generic over the [`Likelihood`] and the [`Prior`].
//!
//! Both are a `step()` plus a loop with an observer, and both stream every sample into a
//! [`SampleSink`]: a [`PosteriorSummary`] (the sample's Boltzmann policy, reward and weight)
//! and, when the caller gives the buffers, the sampled parameters and their log weights.

use rand_core::Rng;

use crate::error::{Error, Field, check_finite, check_len};
use crate::likelihood::{Cost, Likelihood, LogPosterior, OwnSolution, Prior};
use crate::math;
use crate::observe::Observer;
use crate::random;
use crate::summary::PosteriorSummary;

/// Where the samples of a sampler go: the streaming summary, and optionally each sample's
/// parameters (`N x P`, row-major) and its unnormalised log weight (`N`).
#[derive(Debug)]
pub struct SampleSink<'s, 'b> {
    summary: &'s mut PosteriorSummary<'b>,
    thetas: &'s mut [f32],
    log_weights: &'s mut [f32],
    losses: &'s mut [f32],
    loss_policy: &'s [u8],
    policies: &'s mut [f32],
    recorded: usize,
}

impl<'s, 'b> SampleSink<'s, 'b> {
    /// A sink that only summarises.
    pub fn new(summary: &'s mut PosteriorSummary<'b>) -> Self {
        SampleSink {
            summary,
            thetas: &mut [],
            log_weights: &mut [],
            losses: &mut [],
            loss_policy: &[],
            policies: &mut [],
            recorded: 0,
        }
    }

    /// Also keeps each sample's Boltzmann policy: row `i` of `policies` (`N x S A`) holds
    /// the `i`-th sample's `pi_i(x, a)` ([`Likelihood::write_policy`]).
    pub fn with_policies(mut self, policies: &'s mut [f32]) -> Self {
        self.policies = policies;
        self
    }

    /// Also keeps each sample's parameters, row `i` of `thetas` for the `i`-th sample (a
    /// sampler checks the length against its `N x P` before it starts).
    pub fn with_thetas(mut self, thetas: &'s mut [f32]) -> Self {
        self.thetas = thetas;
        self
    }

    /// Also keeps each sample's unnormalised log weight (0 for MCMC samples).
    pub fn with_log_weights(mut self, log_weights: &'s mut [f32]) -> Self {
        self.log_weights = log_weights;
        self
    }

    /// Also keeps each sample's value loss of `policy` (`S` actions): row `i` of `losses`
    /// (`N x S`) holds `max_a Q_i(x, a) - Q_i(x, policy(x))` for the `i`-th sample (0 for a
    /// zero-weight sample, and for a model without `Q`, [`Likelihood::q_values`]).
    pub fn with_value_losses(mut self, losses: &'s mut [f32], policy: &'s [u8]) -> Self {
        self.losses = losses;
        self.loss_policy = policy;
        self
    }

    /// The samples recorded so far.
    pub fn recorded(&self) -> usize {
        self.recorded
    }

    /// The summary.
    pub fn summary(&self) -> &PosteriorSummary<'b> {
        self.summary
    }

    /// Checks that the optional buffers have room for `more` samples of `num_params`.
    pub fn check_room(&self, more: usize, num_params: usize) -> Result<(), Error> {
        let rows = self.recorded.saturating_add(more);
        if !self.thetas.is_empty() {
            let needed = rows.saturating_mul(num_params);
            if self.thetas.len() < needed {
                return Err(Error::Shape {
                    field: Field::Samples,
                    expected: needed,
                    got: self.thetas.len(),
                });
            }
        }
        if !self.log_weights.is_empty() && self.log_weights.len() < rows {
            return Err(Error::Shape {
                field: Field::Samples,
                expected: rows,
                got: self.log_weights.len(),
            });
        }
        let pairs = self.summary.num_states() * self.summary.num_actions();
        if !self.policies.is_empty() && self.policies.len() < rows.saturating_mul(pairs) {
            return Err(Error::Shape {
                field: Field::Samples,
                expected: rows.saturating_mul(pairs),
                got: self.policies.len(),
            });
        }
        let states = self.loss_policy.len();
        if !self.losses.is_empty() && self.losses.len() < rows.saturating_mul(states) {
            return Err(Error::Shape {
                field: Field::Samples,
                expected: rows.saturating_mul(states),
                got: self.losses.len(),
            });
        }
        Ok(())
    }

    /// Records one sample: `solution`'s Boltzmann policy and reward into the summary with
    /// `log_weight` (`-inf` counts the sample but adds nothing), `theta` and the weight into
    /// the optional buffers.
    pub fn record<L: Likelihood<W> + ?Sized, W: ?Sized>(
        &mut self,
        likelihood: &L,
        solution: &W,
        theta: &[f32],
        log_weight: f32,
    ) -> Result<(), Error> {
        self.summary
            .add_solution(likelihood, solution, log_weight)?;
        let (i, p) = (self.recorded, theta.len());
        if let Some(row) = self.thetas.get_mut(i * p..(i + 1) * p) {
            row.copy_from_slice(theta);
        }
        if let Some(w) = self.log_weights.get_mut(i) {
            *w = log_weight;
        }
        let pairs = self.summary.num_states() * self.summary.num_actions();
        if let Some(row) = self.policies.get_mut(i * pairs..(i + 1) * pairs) {
            likelihood.write_policy(solution, row)?;
        }
        let states = self.loss_policy.len();
        if let Some(row) = self.losses.get_mut(i * states..(i + 1) * states) {
            row.fill(0.0);
            let q = likelihood
                .q_values(solution)
                .filter(|_| log_weight > f32::NEG_INFINITY);
            if let Some(q) = q {
                let a_n = q.len() / states.max(1);
                for ((loss, &action), q_x) in row
                    .iter_mut()
                    .zip(self.loss_policy)
                    .zip(q.chunks_exact(a_n.max(1)))
                {
                    let best = q_x
                        .iter()
                        .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
                    *loss = best - q_x.get(action as usize).copied().unwrap_or(best);
                }
            }
        }
        self.recorded += 1;
        Ok(())
    }
}

/// The grid step of PolicyWalk, per parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WalkStep {
    /// The same step `delta` for every parameter.
    Uniform(f32),
    /// `delta_i = fraction * (hi_i - lo_i)`: the same fraction of each side of the prior's
    /// box (the puddle world's parameters have boxes of different sizes).
    BoxFraction(f32),
}

impl WalkStep {
    fn check(self) -> Result<(), Error> {
        let v = match self {
            WalkStep::Uniform(d) | WalkStep::BoxFraction(d) => d,
        };
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: v,
            })
        }
    }

    /// The step of parameter `i` under `prior`.
    pub fn delta(self, prior: &impl Prior, i: usize) -> f32 {
        match self {
            WalkStep::Uniform(d) => d,
            WalkStep::BoxFraction(f) => {
                let (lo, hi) = prior.bounds(i);
                f * (hi - lo)
            }
        }
    }
}

/// The step, burn-in and thinning of a PolicyWalk run.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WalkOptions {
    /// The grid step `delta` of the walk.
    pub step: WalkStep,
    /// Steps discarded before the first sample.
    pub burn_in: u32,
    /// Steps between two kept samples (1 keeps every step).
    pub thinning: u32,
}

impl WalkOptions {
    /// The defaults of the host's `--method mcmc` and of the firmware example: a step of a
    /// twentieth of each side of the prior's box ([`WalkStep::BoxFraction`]; on the unit box,
    /// the CLI's default `--delta` of 0.05), 500 burn-in steps, a sample every 5 steps.
    pub const DEFAULT: WalkOptions = WalkOptions {
        step: WalkStep::BoxFraction(1.0 / 20.0),
        burn_in: 500,
        thinning: 5,
    };
}

impl Default for WalkOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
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
    /// The solves that were more than one policy evaluation: the initial solve, and the
    /// proposals whose current policy was no longer greedy (policy improvement, or value
    /// iteration after a few rounds); past 65,535 states every proposal's (value iteration).
    pub full_solves: u32,
    /// What the walk spent: one solve per in-box proposal and the initial solve; a
    /// proposal's solve is warm policy iteration from the current greedy policy (usually one
    /// policy evaluation, more when the policy must improve; value iteration from the current
    /// values past 65,535 states).
    pub cost: Cost,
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
/// grid of step `delta_i` in the prior's box.
///
/// Each step picks a coordinate and a direction uniformly and proposes `theta +- delta_i e_i`.
/// A proposal off the box is rejected (the chain stays, which keeps the proposal symmetric).
/// Otherwise it is solved near the current solution ([`Likelihood::solve_near`]: for the
/// tabular MDP, the current greedy policy is evaluated under the proposed reward first, and
/// only when it stops being greedy does policy improvement run) and accepted with probability
/// `min(1, exp(lp' - lp))`, `lp` the log-posterior, all in log space.
#[derive(Debug)]
pub struct PolicyWalk<'p, 'w, L, P, W: ?Sized> {
    posterior: LogPosterior<'p, L, P>,
    step: WalkStep,
    current: &'w mut W,
    proposal: &'w mut W,
    theta: &'w mut [f32],
    proposal_theta: &'w mut [f32],
    log_likelihood: f32,
    log_posterior: f32,
    report: WalkReport,
}

impl<'p, 'w, L, P, W> PolicyWalk<'p, 'w, L, P, W>
where
    L: Likelihood<W>,
    P: Prior,
    W: ?Sized,
{
    /// Starts the chain at `theta` (inside the prior's box), solving there once in
    /// `current` (warm-started from what it holds). `proposal` is a second solution of the
    /// same likelihood; `theta` and `proposal_theta` have length `P`.
    pub fn new_checked(
        posterior: LogPosterior<'p, L, P>,
        step: WalkStep,
        current: &'w mut W,
        proposal: &'w mut W,
        theta: &'w mut [f32],
        proposal_theta: &'w mut [f32],
    ) -> Result<Self, Error> {
        let likelihood = posterior.likelihood();
        let prior = posterior.prior();
        likelihood.check_solution(current)?;
        likelihood.check_solution(proposal)?;
        let p = likelihood.num_params();
        check_len(Field::Theta, theta, p)?;
        check_len(Field::Buffer, proposal_theta, p)?;
        check_finite(Field::Theta, theta)?;
        step.check()?;
        // `position` over the slice, not `theta[i]` over `0..p`: no bounds check to survive.
        if let Some(at) = theta.iter().enumerate().position(|(i, &t)| {
            let (lo, hi) = prior.bounds(i);
            !(lo <= t && t <= hi)
        }) {
            let (lo, hi) = prior.bounds(at);
            return Err(Error::Bounds { at, lo, hi });
        }
        let cost = likelihood.solve(theta, current)?;
        let (log_likelihood, log_prior) = posterior.log_terms(theta, current)?;
        Ok(PolicyWalk {
            posterior,
            step,
            current,
            proposal,
            theta,
            proposal_theta,
            log_likelihood,
            log_posterior: log_likelihood + log_prior,
            report: WalkReport {
                full_solves: 1,
                cost,
                ..WalkReport::default()
            },
        })
    }

    /// One step of the chain; returns whether the proposal was accepted.
    pub fn step<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<bool, Error> {
        self.report.steps += 1;
        let likelihood = self.posterior.likelihood();
        let prior = self.posterior.prior();
        let p = self.theta.len();
        let i = random::below(rng, p as u32) as usize;
        let up = rng.next_u32() & 1 == 1;
        let delta = self.step.delta(prior, i);
        // Both have length `P` (checked): a copy without a length assertion.
        crate::error::copy_checked(self.proposal_theta, self.theta);
        // `i < P`, except for a likelihood without parameters: nothing to propose then.
        let Some(t) = self.proposal_theta.get_mut(i) else {
            return Ok(false);
        };
        *t += if up { delta } else { -delta };
        let (lo, hi) = prior.bounds(i);
        // A tiny slack absorbs the rounding of repeated +-delta steps on the grid.
        let slack = 1e-4 * delta;
        if *t < lo - slack || *t > hi + slack {
            self.report.off_box += 1;
            return Ok(false);
        }
        // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
        *t = math::clamp(*t, lo, hi);
        // `current` is this likelihood's own solution: `new_checked` solved it, and `step`
        // swaps in only a proposal it solved, both held by `&mut` since.
        let near = OwnSolution::new(&*self.current);
        let cost = likelihood.solve_near_own(self.proposal_theta, near, self.proposal)?;
        if cost.policy_improvements > 0 || cost.value_iterations > 0 {
            self.report.full_solves += 1;
        }
        self.report.cost += cost;
        let (ll, lp) = self
            .posterior
            .log_terms(self.proposal_theta, self.proposal)?;
        let log_posterior = ll + lp;
        // Accept with probability min(1, exp(lp' - lp)): u in (0, 1], ln u <= 0.
        let u = 1.0 - random::uniform01(rng);
        let accept = math::ln(u) <= log_posterior - self.log_posterior;
        if accept {
            core::mem::swap(&mut self.current, &mut self.proposal);
            core::mem::swap(&mut self.theta, &mut self.proposal_theta);
            self.log_likelihood = ll;
            self.log_posterior = log_posterior;
            self.report.accepted += 1;
        }
        Ok(accept)
    }

    /// Adds the current state of the chain to `sink` (weight 1).
    pub fn record(&self, sink: &mut SampleSink<'_, '_>) -> Result<(), Error> {
        sink.record(self.posterior.likelihood(), self.current, self.theta, 0.0)
    }

    /// The current `theta`.
    pub fn theta(&self) -> &[f32] {
        self.theta
    }

    /// The current log-likelihood.
    pub fn log_likelihood(&self) -> f32 {
        self.log_likelihood
    }

    /// The current log-posterior (the log-likelihood for a flat prior).
    pub fn log_posterior(&self) -> f32 {
        self.log_posterior
    }

    /// The counts so far.
    pub fn report(&self) -> WalkReport {
        self.report
    }

    /// The solution of the current state.
    pub fn current(&self) -> &W {
        self.current
    }

    /// Runs `burn_in` steps, then `num_samples` samples each `thinning` steps apart, each
    /// recorded into `sink`; every step is shown to `observer`.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        rng: &mut R,
        options: WalkOptions,
        num_samples: usize,
        sink: &mut SampleSink<'_, '_>,
        observer: &mut impl Observer<WalkIterate>,
    ) -> Result<WalkReport, Error> {
        sink.check_room(num_samples, self.theta.len())?;
        let thinning = options.thinning.max(1);
        let mut run_steps = |walk: &mut Self, rng: &mut R, n: u32| -> Result<(), Error> {
            for _ in 0..n {
                let accepted = walk.step(rng)?;
                observer.observe(&WalkIterate {
                    step: walk.report.steps,
                    accepted,
                    log_likelihood: walk.log_likelihood,
                    solves: walk.report.cost.solves,
                });
            }
            Ok(())
        };
        run_steps(self, rng, options.burn_in)?;
        for _ in 0..num_samples {
            run_steps(self, rng, thinning)?;
            self.record(sink)?;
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
    /// Gaussian around `theta*` with standard deviation `eps` per coordinate, truncated to the
    /// prior's box: each coordinate is drawn again until it falls inside its side (at most
    /// [`TRUNCATION_TRIES`] times, then clamped). The truncation's normalisers are the same
    /// for every point, so they cancel in the self-normalised weights; no point leaves the
    /// box, even with the MAP on a face of a high-dimensional box.
    TruncatedGaussian,
}

/// Draws of one coordinate of [`LocalProposal::TruncatedGaussian`] before it is clamped.
pub const TRUNCATION_TRIES: u32 = 64;

/// What the local sampler does with a point outside the prior's box.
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

impl LocalOptions {
    /// The firmware example's settings and the host CLI's proposal: uniform in a ball of
    /// radius 0.1, off-box points clamped into the box. (The CLI's default radius grows with
    /// the box and the dimension, `0.1 x widest side x sqrt(P)`; set `radius` for that.)
    pub const DEFAULT: LocalOptions = LocalOptions {
        radius: 0.1,
        proposal: LocalProposal::UniformBall,
        off_box: OffBox::Clamp,
    };
}

impl Default for LocalOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Counts of a local-sampler run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalReport {
    /// Points drawn.
    pub samples: u32,
    /// Points rejected for leaving the box.
    pub off_box: u32,
    /// What the sampler spent (one solve per point kept).
    pub cost: Cost,
}

/// The local sampler of Algorithm 2: points around the MAP `center`, each solved once near
/// the MAP's solution ([`Likelihood::solve_near`]: for the tabular MDP, policy iteration from
/// the MAP's greedy policy, value iteration from its values past 65,535 states), weighted by
/// `prior x likelihood / proposal` (self-normalised by the summary).
#[derive(Debug)]
pub struct LocalSampler<'p, 'w, L, P, W: ?Sized> {
    posterior: LogPosterior<'p, L, P>,
    center: &'w [f32],
    options: LocalOptions,
    near: &'w W,
    solution: &'w mut W,
    point: &'w mut [f32],
    report: LocalReport,
}

impl<'p, 'w, L, P, W> LocalSampler<'p, 'w, L, P, W>
where
    L: Likelihood<W>,
    P: Prior,
    W: ?Sized,
{
    /// Checks the centre (length `P`, finite), its solution `near`, the point buffer (length
    /// `P`), the solution buffer of the points and the radius (finite, `> 0`).
    pub fn new_checked(
        posterior: LogPosterior<'p, L, P>,
        center: &'w [f32],
        options: LocalOptions,
        near: &'w W,
        solution: &'w mut W,
        point: &'w mut [f32],
    ) -> Result<Self, Error> {
        let likelihood = posterior.likelihood();
        likelihood.check_solution(near)?;
        likelihood.check_solution(solution)?;
        let p = likelihood.num_params();
        check_len(Field::Theta, center, p)?;
        check_finite(Field::Theta, center)?;
        check_len(Field::Buffer, point, p)?;
        if !(options.radius.is_finite() && options.radius > 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: options.radius,
            });
        }
        Ok(LocalSampler {
            posterior,
            center,
            options,
            near,
            solution,
            point,
            report: LocalReport::default(),
        })
    }

    /// Draws one point and solves it; returns its unnormalised log weight
    /// `ln P(theta) + ln L(D) - ln q(theta)` (`-inf` for a point rejected off the box, which
    /// is not solved). [`point`](Self::point) and [`solution`](Self::solution) hold it after.
    pub fn step<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<f32, Error> {
        self.report.samples += 1;
        let p = self.point.len();
        // Draw a direction from P normals; its length decides the point.
        let mut norm2 = 0.0f32;
        for t in self.point.iter_mut() {
            let z = random::standard_normal(rng);
            *t = z;
            norm2 += z * z;
        }
        let mut log_proposal = 0.0f32;
        match self.options.proposal {
            LocalProposal::UniformBall => {
                // Radius eps * u^(1/P) makes the point uniform in the ball; the density is
                // constant, so it drops out of the normalised weights.
                let u = 1.0 - random::uniform01(rng);
                let r = self.options.radius * math::exp(math::ln(u) / p as f32);
                let scale = if norm2 > 0.0 {
                    r / math::sqrt(norm2)
                } else {
                    0.0
                };
                for (t, &c) in self.point.iter_mut().zip(self.center) {
                    *t = c + scale * *t;
                }
            }
            LocalProposal::Gaussian => {
                // ln q(theta) = -|z|^2 / 2 + const.
                log_proposal = -0.5 * norm2;
                for (t, &c) in self.point.iter_mut().zip(self.center) {
                    *t = c + self.options.radius * *t;
                }
            }
            LocalProposal::TruncatedGaussian => {
                let prior = self.posterior.prior();
                let mut z2 = 0.0f32;
                for (i, (t, &c)) in self.point.iter_mut().zip(self.center).enumerate() {
                    let (lo, hi) = prior.bounds(i);
                    let mut z = *t;
                    let mut tries = 1;
                    while !(lo..=hi).contains(&(c + self.options.radius * z))
                        && tries < TRUNCATION_TRIES
                    {
                        z = random::standard_normal(rng);
                        tries += 1;
                    }
                    // As `clamp(lo, hi)` (`lo <= hi`, checked), without its panic path.
                    *t = (c + self.options.radius * z).max(lo).min(hi);
                    z2 += z * z;
                }
                // ln q(theta) = -|z|^2 / 2 + const (the truncation's constants cancel).
                log_proposal = -0.5 * z2;
            }
        }
        let prior = self.posterior.prior();
        if !prior.contains(self.point) && self.options.off_box == OffBox::Reject {
            self.report.off_box += 1;
            return Ok(f32::NEG_INFINITY);
        }
        prior.project(self.point);
        self.report.cost +=
            self.posterior
                .likelihood()
                .solve_near(self.point, self.near, self.solution)?;
        let (ll, lp) = self.posterior.log_terms(self.point, self.solution)?;
        Ok(ll + lp - log_proposal)
    }

    /// Draws `num_samples` points, recording each into `sink` with its weight.
    pub fn run<R: Rng + ?Sized>(
        &mut self,
        rng: &mut R,
        num_samples: usize,
        sink: &mut SampleSink<'_, '_>,
    ) -> Result<LocalReport, Error> {
        sink.check_room(num_samples, self.point.len())?;
        for _ in 0..num_samples {
            let log_weight = self.step(rng)?;
            sink.record(
                self.posterior.likelihood(),
                self.solution,
                self.point,
                log_weight,
            )?;
        }
        Ok(self.report)
    }

    /// The last point drawn.
    pub fn point(&self) -> &[f32] {
        self.point
    }

    /// The solution of the last point solved.
    pub fn solution(&self) -> &W {
        self.solution
    }

    /// The counts so far.
    pub fn report(&self) -> LocalReport {
        self.report
    }
}
