//! The active-learning loop: Algorithm 1 (MCMC posterior) and Algorithm 2 (MAP, then the
//! local sampler), with the entropy query criterion or the random baseline.
//!
//! One [`ActiveLearner::step`] is one iteration of the paper's loop: estimate the posterior
//! from the demonstration so far, compute `Hbar` (eq. 11), choose the query states, ask the
//! [`Expert`] and append its answers to the demonstration. An observer sees each iteration's
//! [`Iteration`] summary. All memory is borrowed from the caller ([`ActiveBuffers`]) and the
//! demonstration lives in a fixed-capacity `heapless` vector.

use heapless::vec::VecView;
use rand_core::Rng;

use crate::entropy::{PosteriorSummary, top_states};
use crate::error::{Error, Field, check_finite, check_len};
use crate::gradient::Problem;
use crate::map::{BoxPrior, MapOptions, MapState};
use crate::mdp::{Demonstration, Mdp, Pair};
use crate::model::RewardModel;
use crate::observe::Observer;
use crate::random;
use crate::sampler::{LocalOptions, PolicyWalk, WalkOptions, local_sampler};
use crate::solve;
use crate::workspace::WorkspaceMut;

/// The oracle: answers a state with the action it would take there. It may fail (a timeout,
/// a broken link), which ends the step with its error.
pub trait Expert {
    /// The action for `state`.
    fn answer(&mut self, state: u16) -> Result<u8, Error>;
}

impl<E: Expert + ?Sized> Expert for &mut E {
    fn answer(&mut self, state: u16) -> Result<u8, Error> {
        (**self).answer(state)
    }
}

/// A demonstration store of fixed capacity `N`.
pub type DemoStore<const N: usize> = heapless::Vec<Pair, N>;

/// How the posterior is estimated each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Inference {
    /// Algorithm 1: PolicyWalk MCMC, `samples` kept samples; the chain carries over from one
    /// iteration to the next.
    PolicyWalk {
        /// Grid step, burn-in and thinning.
        walk: WalkOptions,
        /// The number of kept samples `N`.
        samples: u32,
    },
    /// Algorithm 2: the MAP by gradient ascent (warm-started from the last iteration's), then
    /// `samples` points of the local sampler around it.
    Local {
        /// The gradient ascent's settings.
        map: MapOptions,
        /// The local sampler's settings.
        local: LocalOptions,
        /// The number of samples `N`.
        samples: u32,
    },
}

/// How the queries are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Strategy {
    /// The states of largest `Hbar` (eq. 11); ties at the cut are drawn uniformly (so a
    /// collapsed posterior, `Hbar = 0` everywhere, gives random queries rather than 0, 1, 2...).
    Entropy,
    /// Uniformly random distinct states: the baseline. With Algorithm 2 it skips the local
    /// sampler (its posterior summary is the MAP alone, `Hbar = 0`); with Algorithm 1 the
    /// chain still runs, since the learner's policy is the posterior mean's.
    Random,
}

/// Settings of the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ActiveSettings {
    /// The posterior estimate.
    pub inference: Inference,
    /// The query strategy.
    pub strategy: Strategy,
    /// Histogram bins `K` of the entropy criterion.
    pub bins: usize,
}

/// Caller memory of the loop. Lengths: `theta`, `grad`, `trial`, `proposal_theta`: `P`;
/// `policy_probs`, `mean_policy`: `S A`; `entropy`: `S`; `learned_policy`: `S`;
/// `queries`: the number of queries per iteration; `summary`: see
/// [`PosteriorSummary::required_len`].
#[derive(Debug)]
pub struct ActiveBuffers<'b> {
    /// The main workspace (its values are the warm start of every solve).
    pub ws: WorkspaceMut<'b>,
    /// The second workspace of PolicyWalk's proposals.
    pub proposal: WorkspaceMut<'b>,
    /// The current `theta`: the MAP (Algorithm 2) or the chain's state (Algorithm 1); set it
    /// to the start before the first step.
    pub theta: &'b mut [f32],
    /// The gradient (MAP).
    pub grad: &'b mut [f32],
    /// The line-search trial point (MAP) and the local sampler's point.
    pub trial: &'b mut [f32],
    /// The chain's proposal (Algorithm 1).
    pub proposal_theta: &'b mut [f32],
    /// The streaming posterior summary.
    pub summary: PosteriorSummary<'b>,
    /// One sample's Boltzmann policy.
    pub policy_probs: &'b mut [f32],
    /// The posterior mean policy `pi_D` of the last iteration.
    pub mean_policy: &'b mut [f32],
    /// `Hbar` of the last iteration.
    pub entropy: &'b mut [f32],
    /// The learner's policy after the last iteration: the MAP reward's greedy policy
    /// (Algorithm 2) or the greedy actions of `pi_D` (Algorithm 1).
    pub learned_policy: &'b mut [u8],
    /// The last iteration's queries.
    pub queries: &'b mut [u16],
}

/// What an observer of the loop sees after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Iteration<'s> {
    /// Iterations so far (1 after the first).
    pub iteration: u32,
    /// `Hbar(x)` of this iteration's posterior.
    pub entropy: &'s [f32],
    /// The posterior mean policy `pi_D(x, a)` (eq. 3) of this iteration (`S A`).
    pub mean_policy: &'s [f32],
    /// The states queried.
    pub queries: &'s [u16],
    /// The demonstration after the answers.
    pub demonstration: &'s [Pair],
    /// `theta` after this iteration (the MAP, or the chain's state).
    pub theta: &'s [f32],
    /// The learner's policy (see [`ActiveBuffers::learned_policy`]).
    pub learned_policy: &'s [u8],
    /// The log-likelihood at `theta` of the demonstration before the answers.
    pub log_likelihood: f32,
    /// MDP solves this iteration.
    pub solves: u32,
    /// PolicyWalk's acceptance rate this iteration (0 for Algorithm 2).
    pub acceptance: f32,
}

/// The active learner: an MDP, a reward model, a prior, the expert's `eta` and the settings.
#[derive(Debug)]
pub struct ActiveLearner<'m, 'b, M> {
    mdp: Mdp<'m>,
    model: M,
    prior: BoxPrior<'m>,
    eta: f32,
    settings: ActiveSettings,
    buffers: ActiveBuffers<'b>,
    iteration: u32,
    total_solves: u64,
}

impl<'m, 'b, M: RewardModel> ActiveLearner<'m, 'b, M> {
    /// Checks every buffer against the MDP, the model and the settings. `buffers.theta` is the
    /// start: projected into the box (Algorithm 2) or required inside it (Algorithm 1).
    pub fn new_checked(
        mdp: Mdp<'m>,
        model: M,
        prior: BoxPrior<'m>,
        eta: f32,
        settings: ActiveSettings,
        buffers: ActiveBuffers<'b>,
    ) -> Result<Self, Error> {
        crate::likelihood::check_eta(eta)?;
        let (s, a, p) = (mdp.num_states(), mdp.num_actions(), model.num_params());
        prior.check_params(p)?;
        let expected = model.kind().len(s, a);
        if model.reward_len() != expected {
            return Err(Error::Shape {
                field: Field::Reward,
                expected,
                got: model.reward_len(),
            });
        }
        buffers.ws.check_dims(s, a)?;
        buffers.proposal.check_dims(s, a)?;
        for buffer in [
            &*buffers.theta,
            &*buffers.grad,
            &*buffers.trial,
            &*buffers.proposal_theta,
        ] {
            check_len(Field::Theta, buffer, p)?;
        }
        check_finite(Field::Theta, buffers.theta)?;
        check_len(Field::Buffer, buffers.policy_probs, s * a)?;
        check_len(Field::Buffer, buffers.mean_policy, s * a)?;
        check_len(Field::Buffer, buffers.entropy, s)?;
        check_len(Field::Policy, buffers.learned_policy, s)?;
        if buffers.queries.is_empty() || buffers.queries.len() > s {
            return Err(Error::Count {
                field: Field::Samples,
                min: 1,
                max: s,
                got: buffers.queries.len(),
            });
        }
        if buffers.summary.bins() != settings.bins {
            return Err(Error::Shape {
                field: Field::Bins,
                expected: settings.bins,
                got: buffers.summary.bins(),
            });
        }
        if let Inference::PolicyWalk { .. } = settings.inference {
            if !prior.contains(buffers.theta) {
                let (lo, hi) = prior.bounds(0);
                return Err(Error::Bounds { at: 0, lo, hi });
            }
        }
        Ok(ActiveLearner {
            mdp,
            model,
            prior,
            eta,
            settings,
            buffers,
            iteration: 0,
            total_solves: 0,
        })
    }

    /// One iteration: posterior, `Hbar`, queries, answers. The answers are appended to
    /// `demo`; when it is full the step fails with [`Error::Capacity`] before asking.
    pub fn step<R: Rng + ?Sized, E: Expert + ?Sized>(
        &mut self,
        demo: &mut VecView<Pair>,
        expert: &mut E,
        rng: &mut R,
        observer: &mut impl for<'s> Observer<Iteration<'s>>,
    ) -> Result<(), Error> {
        let q = self.buffers.queries.len();
        if demo.capacity() - demo.len() < q {
            return Err(Error::Capacity {
                field: Field::Samples,
                capacity: demo.capacity(),
            });
        }
        let (log_likelihood, solves, acceptance) = self.estimate_posterior(demo.as_slice(), rng)?;
        self.choose_queries(rng);
        for &state in self.buffers.queries.iter() {
            let action = expert.answer(state)?;
            if action as usize >= self.mdp.num_actions() {
                let limit = self.mdp.num_actions();
                return Err(Error::Index {
                    field: Field::DemoAction,
                    at: state as usize,
                    value: action as usize,
                    limit,
                });
            }
            // Capacity was checked above.
            let _ = demo.push(Pair { state, action });
        }
        self.iteration += 1;
        self.total_solves += solves as u64;
        let b = &self.buffers;
        observer.observe(&Iteration {
            iteration: self.iteration,
            entropy: b.entropy,
            mean_policy: b.mean_policy,
            queries: b.queries,
            demonstration: demo.as_slice(),
            theta: b.theta,
            learned_policy: b.learned_policy,
            log_likelihood,
            solves,
            acceptance,
        });
        Ok(())
    }

    /// Estimates the posterior of `pairs` into the summary, `entropy`, `mean_policy` and
    /// `learned_policy`; returns the log-likelihood at `theta`, the solves and the acceptance.
    pub fn estimate_posterior<R: Rng + ?Sized>(
        &mut self,
        pairs: &[Pair],
        rng: &mut R,
    ) -> Result<(f32, u32, f32), Error> {
        let demo = Demonstration::new_checked(&self.mdp, pairs)?;
        let problem = Problem::new_checked(self.mdp, &self.model, demo, self.eta)?;
        let b = &mut self.buffers;
        b.summary.clear();
        let (log_likelihood, solves, acceptance) = match self.settings.inference {
            Inference::Local {
                map,
                local,
                samples,
            } => {
                let mut state = MapState::new_checked(
                    &problem,
                    self.prior,
                    map,
                    b.ws.reborrow(),
                    b.theta,
                    b.grad,
                    b.trial,
                )?;
                state.run(&mut ())?;
                let (ll, map_solves) = (state.log_likelihood(), state.solves());
                b.learned_policy.copy_from_slice(state.workspace().policy);
                let sampler_solves = if self.settings.strategy == Strategy::Random {
                    // The random baseline does not look at the posterior: its summary is the
                    // MAP alone (Hbar = 0), which spends no sampler solves.
                    problem
                        .boltzmann(state.workspace())?
                        .write_probs(b.policy_probs)?;
                    let len = problem.model().reward_len();
                    b.summary
                        .add(b.policy_probs, &state.workspace().reward[..len])?;
                    0
                } else {
                    local_sampler(
                        &problem,
                        &self.prior,
                        b.theta,
                        local,
                        samples as usize,
                        rng,
                        &mut b.ws,
                        b.trial,
                        &mut b.summary,
                        b.policy_probs,
                        &mut [],
                        &mut [],
                    )?
                    .solves
                };
                (ll, map_solves + sampler_solves, 0.0)
            }
            Inference::PolicyWalk { walk, samples } => {
                let mut chain = PolicyWalk::new_checked(
                    &problem,
                    self.prior,
                    walk.delta,
                    b.ws.reborrow(),
                    b.proposal.reborrow(),
                    b.theta,
                    b.proposal_theta,
                )?;
                let report = chain.sample(
                    rng,
                    walk,
                    samples as usize,
                    &mut b.summary,
                    b.policy_probs,
                    &mut [],
                    &mut (),
                )?;
                let ll = chain.log_likelihood();
                // The chain may end in either buffer: keep its state as the next start.
                b.trial.copy_from_slice(chain.theta());
                b.theta.copy_from_slice(b.trial);
                (ll, report.solves, report.acceptance())
            }
        };
        b.summary.mean_entropy(b.entropy)?;
        b.summary.mean_policy(b.mean_policy)?;
        if let Inference::PolicyWalk { .. } = self.settings.inference {
            solve::greedy_policy(b.mean_policy, self.mdp.num_actions(), b.learned_policy)?;
        }
        Ok((log_likelihood, solves, acceptance))
    }

    /// Fills `queries` by the strategy from the current `entropy`.
    fn choose_queries<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let b = &mut self.buffers;
        let q = b.queries.len();
        match self.settings.strategy {
            Strategy::Random => random_distinct(b.entropy.len(), b.queries, 0, rng),
            Strategy::Entropy => {
                top_states(b.entropy, b.queries);
                let cut = b.entropy[b.queries[q - 1] as usize];
                // The states strictly above the cut are certain; the slots left are drawn
                // uniformly among the states tied at the cut.
                let sure = b.entropy.iter().filter(|&&h| h > cut).count().min(q);
                let tied = b.entropy.iter().filter(|&&h| h == cut).count();
                if tied > q - sure {
                    let (entropy, queries) = (&*b.entropy, &mut *b.queries);
                    fill_from_ties(entropy, cut, tied, queries, sure, rng);
                }
            }
        }
    }

    /// Iterations so far.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// MDP solves over all iterations.
    pub fn total_solves(&self) -> u64 {
        self.total_solves
    }

    /// The buffers (the last iteration's entropy, queries, policies, theta).
    pub fn buffers(&self) -> &ActiveBuffers<'b> {
        &self.buffers
    }

    /// The MDP.
    pub fn mdp(&self) -> &Mdp<'m> {
        &self.mdp
    }
}

/// Writes distinct uniformly drawn states of `0..num_states` into `out[from..]`, avoiding
/// those already in `out[..from]`.
fn random_distinct<R: Rng + ?Sized>(num_states: usize, out: &mut [u16], from: usize, rng: &mut R) {
    for i in from..out.len() {
        loop {
            let x = random::below(rng, num_states as u32) as u16;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

/// Fills `out[from..]` with distinct states drawn uniformly among the `tied` states whose
/// entropy equals `cut`.
fn fill_from_ties<R: Rng + ?Sized>(
    entropy: &[f32],
    cut: f32,
    tied: usize,
    out: &mut [u16],
    from: usize,
    rng: &mut R,
) {
    for i in from..out.len() {
        loop {
            let j = random::below(rng, tied as u32) as usize;
            let x = entropy
                .iter()
                .enumerate()
                .filter(|&(_, &h)| h == cut)
                .nth(j)
                .map_or(0, |(x, _)| x) as u16;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

/// An expert that answers from a fixed policy (for example the greedy policy of the true
/// reward): the simulated optimal teacher.
#[derive(Clone, Copy, Debug)]
pub struct PolicyExpert<'a> {
    policy: &'a [u8],
}

impl<'a> PolicyExpert<'a> {
    /// Wraps a policy.
    pub fn new(policy: &'a [u8]) -> Self {
        PolicyExpert { policy }
    }
}

impl Expert for PolicyExpert<'_> {
    fn answer(&mut self, state: u16) -> Result<u8, Error> {
        self.policy
            .get(state as usize)
            .copied()
            .ok_or(Error::Index {
                field: Field::DemoState,
                at: 0,
                value: state as usize,
                limit: self.policy.len(),
            })
    }
}

/// An expert that draws its answer from the Boltzmann policy of a `Q` table (a noisy
/// teacher with confidence `eta`), with its own seeded generator.
#[derive(Debug)]
pub struct BoltzmannExpert<'a, R> {
    policy: crate::likelihood::BoltzmannPolicy<'a>,
    rng: R,
}

impl<'a, R: Rng> BoltzmannExpert<'a, R> {
    /// The Boltzmann policy of `q` (`S x A`) with `eta`, drawing from `rng`.
    pub fn new_checked(q: &'a [f32], num_actions: usize, eta: f32, rng: R) -> Result<Self, Error> {
        Ok(BoltzmannExpert {
            policy: crate::likelihood::BoltzmannPolicy::new_checked(q, num_actions, eta)?,
            rng,
        })
    }
}

impl<R: Rng> Expert for BoltzmannExpert<'_, R> {
    fn answer(&mut self, state: u16) -> Result<u8, Error> {
        let x = state as usize;
        let u = random::uniform01(&mut self.rng);
        let mut acc = 0.0f32;
        let a_n = self.policy.num_actions();
        for a in 0..a_n {
            acc += crate::math::exp(self.policy.log_prob(x, a).ok_or(Error::Index {
                field: Field::DemoState,
                at: 0,
                value: x,
                limit: self.policy.num_states(),
            })?);
            if u < acc {
                return Ok(a as u8);
            }
        }
        Ok((a_n - 1) as u8)
    }
}
