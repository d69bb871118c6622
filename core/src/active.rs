//! The active-learning loop: Algorithm 1 (MCMC posterior) and Algorithm 2 (MAP, then the
//! local sampler), with any query [`Criterion`], as ask and tell.
//!
//! One iteration of the paper's loop is [`ActiveLearner::ask`]: the posterior step
//! ([`crate::posterior::estimate`]) on the demonstration so far, `Hbar` (eq. 11), the mean
//! policy (eq. 3), the learner's policy, and the query states chosen by the criterion; then
//! one [`ActiveLearner::tell`] per answer appends it to the demonstration. Between the two
//! the caller may wait as long as it likes (a button, a person, an async task), without the
//! learner blocking. [`ActiveLearner::step`] is the convenience that asks, gets the answers
//! from an [`Expert`] and tells, in one call, and shows each [`Iteration`] to an observer.
//!
//! All memory is borrowed from the caller ([`ActiveBuffers`]); the demonstration lives in a
//! fixed-capacity `heapless` vector.

use heapless::vec::VecView;
use rand_core::Rng;

use crate::boltzmann::BoltzmannPolicy;
use crate::error::{Error, Field, check_finite, check_len};
use crate::likelihood::{Cost, Likelihood, LikelihoodGradient, LogPosterior, Prior};
use crate::mdp::{Demonstration, Pair, StateId};
use crate::observe::Observer;
use crate::posterior::{self, Estimate, Inference, PosteriorBuffers, Sampling};
use crate::query::{Criterion, PosteriorView};
use crate::random;
use crate::solve;
use crate::summary::PosteriorSummary;

/// The oracle: answers a state with the action it would take there. It may fail (a timeout,
/// a broken link, a closed terminal) with its own error type, which reaches the caller of
/// [`ActiveLearner::step`] unchanged.
pub trait Expert {
    /// Why an answer failed.
    type Error;
    /// The action for `state`.
    fn answer(&mut self, state: StateId) -> Result<u8, Self::Error>;
}

impl<E: Expert + ?Sized> Expert for &mut E {
    type Error = E::Error;
    fn answer(&mut self, state: StateId) -> Result<u8, E::Error> {
        (**self).answer(state)
    }
}

#[cfg(feature = "embedded-hal-async")]
mod asynch;
#[cfg(feature = "embedded-hal-async")]
#[cfg_attr(docsrs, doc(cfg(feature = "embedded-hal-async")))]
pub use asynch::{AsyncExpert, AsyncStep};

/// One question of an iteration of [`ActiveLearner::step`]: the query it belongs to, the
/// pair within the query's trajectory, and the state to ask.
#[derive(Clone, Copy, Debug)]
struct Question {
    query: usize,
    step: usize,
    state: StateId,
}

/// A demonstration store of fixed capacity `N`.
pub type DemoStore<const N: usize> = heapless::Vec<Pair, N>;

/// Why [`ActiveLearner::step`] failed: the learner's own error, or the expert's.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum StepError<E> {
    /// The learner failed (bad input, a full demonstration store, ...).
    Learner(Error),
    /// The expert failed; its error as it gave it.
    Expert(E),
}

impl<E> From<Error> for StepError<E> {
    fn from(e: Error) -> Self {
        StepError::Learner(e)
    }
}

impl<E: core::fmt::Display> core::fmt::Display for StepError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::Learner(e) => e.fmt(f),
            StepError::Expert(e) => write!(f, "the expert: {e}"),
        }
    }
}

impl<E: core::fmt::Display + core::fmt::Debug> core::error::Error for StepError<E> {}

/// Caller memory of the loop. Lengths: `mean_policy`: `S A`; `entropy`, `scores`: `S`;
/// `queries`: the number of queries per iteration, `1..=S`; `posterior.map_policy`: `S` (the
/// learner's policy). The demonstration holds the initial pairs and receives the answers.
#[derive(Debug)]
pub struct ActiveBuffers<'b, W> {
    /// The posterior step's memory; its `theta` is the start (projected into the box for
    /// Algorithm 2, required inside it for Algorithm 1).
    pub posterior: PosteriorBuffers<'b, W>,
    /// The posterior mean policy `pi_D` of the last iteration.
    pub mean_policy: &'b mut [f32],
    /// `Hbar` of the last iteration.
    pub entropy: &'b mut [f32],
    /// The criterion's scores of the last iteration.
    pub scores: &'b mut [f32],
    /// The last iteration's queries.
    pub queries: &'b mut [StateId],
    /// The demonstration: the initial pairs, then every answer told.
    pub demonstration: &'b mut VecView<Pair>,
}

/// What an observer of [`ActiveLearner::step`] sees after each iteration (and what
/// [`ActiveLearner::last_iteration`] gives after an `ask` and its `tell`s).
#[derive(Clone, Copy, Debug)]
pub struct Iteration<'s> {
    /// Iterations so far (1 after the first).
    pub iteration: u32,
    /// `Hbar(x)` of this iteration's posterior.
    pub entropy: &'s [f32],
    /// The posterior mean policy `pi_D(x, a)` (eq. 3) of this iteration (`S A`).
    pub mean_policy: &'s [f32],
    /// The criterion's scores.
    pub scores: &'s [f32],
    /// The states queried.
    pub queries: &'s [StateId],
    /// The demonstration now (with the answers told so far).
    pub demonstration: &'s [Pair],
    /// `theta` after this iteration (the MAP, or the chain's state).
    pub theta: &'s [f32],
    /// The learner's policy: the MAP reward's greedy policy (Algorithm 2) or the greedy
    /// actions of `pi_D` (Algorithm 1).
    pub learned_policy: &'s [u8],
    /// The log-likelihood at `theta` of the demonstration before the answers.
    pub log_likelihood: f32,
    /// MDP solves this iteration.
    pub solves: u32,
    /// PolicyWalk's acceptance rate this iteration (0 for Algorithm 2).
    pub acceptance: f32,
    /// The posterior step's record (its cost by kind, the MAP's status, the samplers'
    /// counts).
    pub estimate: Estimate,
}

/// The active learner: a likelihood, a prior, a query criterion, the inference settings and
/// the caller's memory.
#[derive(Debug)]
pub struct ActiveLearner<'b, L, P, C, W> {
    likelihood: L,
    prior: P,
    criterion: C,
    inference: Inference,
    buffers: ActiveBuffers<'b, W>,
    iteration: u32,
    total_solves: u64,
    total_cost: Cost,
    last: Option<Estimate>,
    told: usize,
    excluded: &'b [bool],
    asked: usize,
    horizon: usize,
    trajectory_work: &'b mut [f32],
}

/// How many states the criteria never ask ([`ActiveLearner::left_out`]), by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LeftOut {
    /// States where no answer can inform the posterior
    /// ([`Likelihood::uninformative_state`]).
    pub uninformative: usize,
    /// States the caller excluded ([`ActiveLearner::exclude`]) that are not uninformative.
    pub excluded: usize,
}

impl<'b, L, P, C, W> ActiveLearner<'b, L, P, C, W>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    C: Criterion,
{
    /// Checks every buffer against the likelihood, the prior and the settings, and the
    /// demonstration's pairs against the likelihood's states and actions.
    pub fn new_checked(
        likelihood: L,
        prior: P,
        criterion: C,
        inference: Inference,
        buffers: ActiveBuffers<'b, W>,
    ) -> Result<Self, Error> {
        let (s, a, p) = (
            likelihood.num_states(),
            likelihood.num_actions(),
            likelihood.num_params(),
        );
        prior.check_params(p)?;
        let pb = &buffers.posterior;
        likelihood.check_solution(&pb.solution)?;
        likelihood.check_solution(&pb.proposal)?;
        for buffer in [&*pb.theta, &*pb.grad, &*pb.trial, &*pb.proposal_theta] {
            check_len(Field::Theta, buffer, p)?;
        }
        check_finite(Field::Theta, pb.theta)?;
        check_len(Field::Policy, pb.map_policy, s)?;
        let n = inference.samples() as usize;
        if !pb.thetas.is_empty() {
            check_len(Field::Samples, pb.thetas, n.saturating_mul(p))?;
        }
        if !pb.log_weights.is_empty() {
            check_len(Field::Samples, pb.log_weights, n)?;
        }
        if !pb.value_losses.is_empty() {
            check_len(Field::Samples, pb.value_losses, n.saturating_mul(s))?;
        }
        check_loop_buffers(&buffers, s, a)?;
        Demonstration::with_dims(s, a, buffers.demonstration.as_slice())?;
        if let Inference::PolicyWalk { .. } = inference
            // `position` over the slice, not `theta[i]` over `0..p`: no bounds check to survive.
            && let Some(at) = pb.theta.iter().enumerate().position(|(i, &t)| {
                let (lo, hi) = prior.bounds(i);
                !(lo <= t && t <= hi)
            })
        {
            let (lo, hi) = prior.bounds(at);
            return Err(Error::Bounds { at, lo, hi });
        }
        Ok(ActiveLearner {
            likelihood,
            prior,
            criterion,
            inference,
            buffers,
            iteration: 0,
            total_solves: 0,
            total_cost: Cost::ZERO,
            last: None,
            told: 0,
            excluded: &[],
            asked: 0,
            horizon: 1,
            trajectory_work: &mut [],
        })
    }

    /// Never asks the states `x` with `excluded[x]` (`S` flags; empty: none). The criteria
    /// still score them; they are left out of the selection, as the uninformative states
    /// are, and an iteration asks fewer than the queries' length when fewer states are
    /// askable (none when none is).
    ///
    /// Errors: [`Error::Shape`] unless `excluded` is empty or has `S` flags.
    pub fn exclude(&mut self, excluded: &'b [bool]) -> Result<(), Error> {
        let s = self.likelihood.num_states();
        if !excluded.is_empty() {
            check_len(Field::Buffer, excluded, s)?;
        }
        self.excluded = excluded;
        Ok(())
    }

    /// Asks for trajectories of `horizon` pairs: each query is then a start state, from
    /// which the expert acts `horizon` times while the environment moves, and its score is
    /// the criterion's expected sum over the states the trajectory visits
    /// ([`crate::query::trajectory_scores`], the states moving by the posterior mean
    /// policy). `work` holds `2 S` numbers (empty for `horizon` 1, single-state queries).
    ///
    /// Errors: [`Error::Count`] (field `Option`) for `horizon` 0, or above 1 when the
    /// likelihood has no transitions; [`Error::Shape`] when `work` has the wrong length.
    pub fn query_trajectories(&mut self, horizon: usize, work: &'b mut [f32]) -> Result<(), Error> {
        let max = if self.likelihood.transitions().is_some() {
            usize::MAX
        } else {
            1
        };
        if !(1..=max).contains(&horizon) {
            return Err(Error::Count {
                field: Field::Option,
                min: 1,
                max,
                got: horizon,
            });
        }
        if horizon > 1 {
            let s = self.likelihood.num_states();
            check_len(Field::Buffer, work, s.saturating_mul(2))?;
        }
        self.horizon = horizon;
        self.trajectory_work = work;
        Ok(())
    }

    /// The pairs each query asks for: 1, or the trajectories' horizon.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Whether a criterion may ask state `x`: it is neither uninformative nor excluded.
    pub fn is_askable(&self, x: usize) -> bool {
        askable(&self.likelihood, self.excluded, x)
    }

    /// How many states are never asked, and why.
    pub fn left_out(&self) -> LeftOut {
        let s = self.likelihood.num_states();
        let l = &self.likelihood;
        let uninformative = if l.num_uninformative_states() == 0 {
            0
        } else {
            (0..s).filter(|&x| l.uninformative_state(x)).count()
        };
        let excluded = self
            .excluded
            .iter()
            .enumerate()
            .filter(|&(x, &e)| e && !l.uninformative_state(x))
            .count();
        LeftOut {
            uninformative,
            excluded,
        }
    }

    /// The posterior step on the demonstration so far, then `Hbar`, the mean policy and the
    /// learner's policy (no queries are chosen).
    pub fn estimate<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<Estimate, Error> {
        self.posterior_step(rng, false)
    }

    /// [`ActiveLearner::estimate`]; with `for_criterion`, when the criterion reads value
    /// differences, the samples' one-step losses are turned into them (with the scores'
    /// buffer as scratch, written after by `ask`) against the policy they were recorded
    /// with, before Algorithm 1's learner policy is updated to the new mean's greedy one.
    fn posterior_step<R: Rng + ?Sized>(
        &mut self,
        rng: &mut R,
        for_criterion: bool,
    ) -> Result<Estimate, Error> {
        let (s, a) = (self.likelihood.num_states(), self.likelihood.num_actions());
        let b = &mut self.buffers;
        let demo = Demonstration::with_dims(s, a, b.demonstration.as_slice())?;
        let target = LogPosterior::new_checked(&self.likelihood, &self.prior, demo)?;
        let sampling = if self.criterion.uses_posterior() {
            Sampling::Full
        } else {
            Sampling::MapOnly
        };
        let estimate = posterior::estimate(
            target,
            &self.inference,
            sampling,
            &mut b.posterior,
            rng,
            &mut (),
        )?;
        let turn = for_criterion && self.criterion.reads_value_differences();
        if turn && !b.posterior.value_losses.is_empty() {
            let pb = &mut b.posterior;
            self.likelihood
                .value_differences(pb.map_policy, pb.value_losses, b.scores)?;
        }
        let summary = &b.posterior.summary;
        summary.mean_entropy(b.entropy)?;
        summary.mean_policy(b.mean_policy)?;
        if let Inference::PolicyWalk { .. } = self.inference {
            solve::greedy_policy(b.mean_policy, a, b.posterior.map_policy)?;
        }
        Ok(estimate)
    }

    /// One iteration's question: the posterior step, then the criterion's choice of the
    /// query states (distinct). Fails with [`Error::Capacity`], before any work, when the
    /// demonstration has no room left for their answers.
    pub fn ask<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<&[StateId], Error> {
        let demo = &self.buffers.demonstration;
        let pairs = self.buffers.queries.len().saturating_mul(self.horizon);
        if demo.capacity() - demo.len() < pairs {
            return Err(Error::Capacity {
                field: Field::Samples,
                capacity: demo.capacity(),
            });
        }
        let estimate = self.posterior_step(rng, true)?;
        let b = &mut self.buffers;
        let view = PosteriorView {
            summary: &b.posterior.summary,
            entropy: b.entropy,
            mean_policy: b.mean_policy,
            learned_policy: b.posterior.map_policy,
            demonstration: b.demonstration.as_slice(),
            log_weights: b.posterior.log_weights,
            value_losses: b.posterior.value_losses,
            sample_policies: b.posterior.sample_policies,
        };
        self.criterion.scores(&view, b.scores)?;
        let l = &self.likelihood;
        let work = &mut *self.trajectory_work;
        crate::query::question_scores(l, b.mean_policy, self.horizon, b.scores, work)?;
        let excluded = self.excluded;
        let asked =
            self.criterion
                .select_among(b.scores, |x| askable(l, excluded, x), b.queries, rng)?;
        self.asked = asked;
        self.iteration += 1;
        self.total_solves += estimate.cost.solves as u64;
        self.total_cost += estimate.cost;
        self.last = Some(estimate);
        self.told = 0;
        Ok(self.queries())
    }

    /// Records an answer: the expert takes `action` in `state` (usually one of the queries
    /// of the last [`ask`](Self::ask), but any state may be told).
    pub fn tell(&mut self, state: StateId, action: u8) -> Result<(), Error> {
        let (s, a) = (self.likelihood.num_states(), self.likelihood.num_actions());
        if state as usize >= s {
            return Err(Error::Index {
                field: Field::DemoState,
                at: state as usize,
                value: state as usize,
                limit: s,
            });
        }
        if action as usize >= a {
            return Err(Error::Index {
                field: Field::DemoAction,
                at: state as usize,
                value: action as usize,
                limit: a,
            });
        }
        let demo = &mut self.buffers.demonstration;
        let capacity = demo.capacity();
        demo.push(Pair { state, action })
            .map_err(|_| Error::Capacity {
                field: Field::Samples,
                capacity,
            })
    }

    /// One whole iteration: [`ask`](Self::ask), the expert's answer to each query,
    /// [`tell`](Self::tell), then `observer` sees the [`Iteration`]. With trajectory queries
    /// ([`query_trajectories`](Self::query_trajectories)) the expert answers at each query
    /// and then at each state the environment moves to ([`crate::query::next_state`], drawn
    /// with `rng`), `horizon` pairs a query. The expert's error is
    /// returned as [`StepError::Expert`]; the answers given before it are kept.
    pub fn step<R, E, O>(
        &mut self,
        expert: &mut E,
        rng: &mut R,
        observer: &mut O,
    ) -> Result<(), StepError<E::Error>>
    where
        R: Rng + ?Sized,
        E: Expert + ?Sized,
        O: for<'s> Observer<Iteration<'s>> + ?Sized,
    {
        let mut question = self.first_question(rng)?;
        while let Some(q) = question {
            let action = expert.answer(q.state).map_err(StepError::Expert)?;
            question = self.answered(q, action, rng)?;
        }
        self.show_last(observer)
    }

    /// `step`'s start: [`ask`](Self::ask), then the first question of the iteration.
    fn first_question<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<Option<Question>, Error> {
        self.ask(rng)?;
        Ok(self.query_question(0))
    }

    /// The question that starts query `i` of the last `ask` (`None` past the last).
    fn query_question(&self, i: usize) -> Option<Question> {
        if i >= self.asked {
            return None;
        }
        // `tell` cannot change the queries, but the compiler cannot see that: `get`.
        let &state = self.buffers.queries.get(i)?;
        Some(Question {
            query: i,
            step: 0,
            state,
        })
    }

    /// Tells `action` as the answer to `question`, then gives the next question: the state
    /// the environment moves to within a trajectory query ([`crate::query::next_state`],
    /// drawn with `rng`), else the next query's start.
    fn answered<R: Rng + ?Sized>(
        &mut self,
        question: Question,
        action: u8,
        rng: &mut R,
    ) -> Result<Option<Question>, Error> {
        let state = question.state;
        self.tell(state, action)?;
        if question.step + 1 < self.horizon {
            let moved = self
                .likelihood
                .transitions()
                .and_then(|t| crate::query::next_state(&t, state as usize, action as usize, rng));
            return Ok(Some(Question {
                step: question.step + 1,
                state: moved.unwrap_or(state),
                ..question
            }));
        }
        Ok(self.query_question(question.query + 1))
    }

    /// `step`'s end: `observer` sees the last iteration.
    fn show_last<O, X>(&self, observer: &mut O) -> Result<(), StepError<X>>
    where
        O: for<'s> Observer<Iteration<'s>> + ?Sized,
    {
        if let Some(iteration) = self.last_iteration() {
            observer.observe(&iteration);
        }
        Ok(())
    }

    /// The last iteration (after its `ask`, with the answers told since), or `None` before
    /// the first.
    pub fn last_iteration(&self) -> Option<Iteration<'_>> {
        let estimate = self.last?;
        let b = &self.buffers;
        Some(Iteration {
            iteration: self.iteration,
            entropy: b.entropy,
            mean_policy: b.mean_policy,
            scores: b.scores,
            queries: self.queries(),
            demonstration: b.demonstration.as_slice(),
            theta: b.posterior.theta,
            learned_policy: b.posterior.map_policy,
            log_likelihood: estimate.log_likelihood,
            solves: estimate.cost.solves,
            acceptance: estimate.acceptance(),
            estimate,
        })
    }

    /// Iterations asked so far.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// MDP solves over all iterations.
    pub fn total_solves(&self) -> u64 {
        self.total_solves
    }

    /// Everything spent over all iterations, by kind.
    pub fn total_cost(&self) -> Cost {
        self.total_cost
    }

    /// The current `theta` (the MAP, or the chain's state).
    pub fn theta(&self) -> &[f32] {
        self.buffers.posterior.theta
    }

    /// The learner's policy after the last estimate.
    pub fn learned_policy(&self) -> &[u8] {
        self.buffers.posterior.map_policy
    }

    /// `Hbar` of the last estimate.
    pub fn entropy(&self) -> &[f32] {
        self.buffers.entropy
    }

    /// The mean policy `pi_D` of the last estimate.
    pub fn mean_policy(&self) -> &[f32] {
        self.buffers.mean_policy
    }

    /// The last queries (fewer than the queries buffer's length when fewer states were
    /// askable; empty before the first `ask`).
    pub fn queries(&self) -> &[StateId] {
        self.buffers.queries.get(..self.asked).unwrap_or_default()
    }

    /// The demonstration.
    pub fn demonstration(&self) -> &[Pair] {
        self.buffers.demonstration.as_slice()
    }

    /// The streamed summary of the last estimate's samples.
    pub fn summary(&self) -> &PosteriorSummary<'b> {
        &self.buffers.posterior.summary
    }

    /// The last estimate's samples' parameters (`N x P`), when the buffer was given.
    pub fn sample_thetas(&self) -> &[f32] {
        self.buffers.posterior.thetas
    }

    /// The likelihood.
    pub fn likelihood(&self) -> &L {
        &self.likelihood
    }

    /// The prior.
    pub fn prior(&self) -> &P {
        &self.prior
    }

    /// The main solution (the MAP's, or the chain's first buffer).
    pub fn solution(&self) -> &W {
        &self.buffers.posterior.solution
    }
}

/// Whether state `x` may be asked: not uninformative under `likelihood`, not `excluded`.
/// The loop's own buffers against `S` and `A`: the summary's dimensions, the mean policy,
/// `Hbar`, the scores and the queries (`1..=S`).
fn check_loop_buffers<W>(buffers: &ActiveBuffers<'_, W>, s: usize, a: usize) -> Result<(), Error> {
    let summary = &buffers.posterior.summary;
    for (field, expected, got) in [
        (Field::NumStates, s, summary.num_states()),
        (Field::NumActions, a, summary.num_actions()),
    ] {
        if got != expected {
            return Err(Error::Shape {
                field,
                expected,
                got,
            });
        }
    }
    check_len(Field::Buffer, buffers.mean_policy, s.saturating_mul(a))?;
    check_len(Field::Buffer, buffers.entropy, s)?;
    check_len(Field::Buffer, buffers.scores, s)?;
    if buffers.queries.is_empty() || buffers.queries.len() > s {
        return Err(Error::Count {
            field: Field::Samples,
            min: 1,
            max: s,
            got: buffers.queries.len(),
        });
    }
    Ok(())
}

fn askable<L: Likelihood<W>, W>(likelihood: &L, excluded: &[bool], x: usize) -> bool {
    !excluded.get(x).copied().unwrap_or(false)
        && (likelihood.num_uninformative_states() == 0 || !likelihood.uninformative_state(x))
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
    type Error = Error;
    fn answer(&mut self, state: StateId) -> Result<u8, Error> {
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
    policy: BoltzmannPolicy<'a>,
    rng: R,
}

impl<'a, R: Rng> BoltzmannExpert<'a, R> {
    /// The Boltzmann policy of `q` (`S x A`) with `eta`, drawing from `rng`.
    pub fn new_checked(q: &'a [f32], num_actions: usize, eta: f32, rng: R) -> Result<Self, Error> {
        Ok(BoltzmannExpert {
            policy: BoltzmannPolicy::new_checked(q, num_actions, eta)?,
            rng,
        })
    }
}

impl<R: Rng> Expert for BoltzmannExpert<'_, R> {
    type Error = Error;
    fn answer(&mut self, state: StateId) -> Result<u8, Error> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// An expert behind `&mut` (how `ActiveLearner::step` borrows one) answers as itself.
    #[test]
    fn an_expert_behind_a_mutable_reference_answers_as_itself() {
        fn ask<E: Expert>(mut expert: E, state: StateId) -> Result<u8, E::Error> {
            expert.answer(state)
        }
        let policy = [2u8, 1, 3, 0];
        let mut expert = PolicyExpert::new(&policy);
        for (x, &a) in policy.iter().enumerate() {
            assert_eq!(ask(&mut expert, x as StateId), Ok(a));
        }
        assert!(ask(&mut expert, 4).is_err());
    }

    /// `BoltzmannExpert` answers each state from that state's Boltzmann policy: over 20,000
    /// seeded answers per state (the states asked in turn), the counts of each action match
    /// `exp(eta Q(x, a)) / sum_b exp(eta Q(x, b))`, computed here in `f64` from the table,
    /// within the chi-square test's 1e-6 quantile (2 degrees of freedom per state: 27.6).
    /// The rows differ (a different best action per state, one near-uniform row, one
    /// near-deterministic), so answering every state from state 0's policy, or drawing from
    /// an unnormalised or shifted cumulative sum, fails by orders of magnitude.
    #[test]
    fn boltzmann_expert_draws_each_states_own_policy() {
        let q = [
            0.0f32, 0.5, 1.0, // state 0: the last action is best
            1.0, 0.2, 0.0, // state 1: the first
            0.1, 0.0, 0.05, // state 2: nearly uniform
            -1.0, 2.0, -1.0, // state 3: nearly deterministic
        ];
        let (s, a, eta) = (4usize, 3usize, 2.0f32);
        let mut expert =
            BoltzmannExpert::new_checked(&q, a, eta, Xoshiro256PlusPlus::seed_from_u64(10))
                .unwrap();
        let n = 20_000u32;
        let mut counts = [[0u32; 3]; 4];
        for _ in 0..n {
            for (x, row) in counts.iter_mut().enumerate() {
                let b = expert.answer(x as StateId).unwrap() as usize;
                row[b] += 1;
            }
        }
        // The 1e-6 upper quantile of chi-square with 2 degrees of freedom: -2 ln 1e-6.
        let critical = -2.0 * libm::log(1e-6);
        for x in 0..s {
            let row = &q[x * a..(x + 1) * a];
            let m = row.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v as f64));
            let w: [f64; 3] = core::array::from_fn(|b| libm::exp(eta as f64 * (row[b] as f64 - m)));
            let total: f64 = w.iter().sum();
            let mut stat = 0.0;
            for b in 0..a {
                let expected = n as f64 * w[b] / total;
                let d = counts[x][b] as f64 - expected;
                stat += d * d / expected;
            }
            assert!(
                stat <= critical,
                "state {x}: counts {:?} vs probabilities {:?}: chi-square {stat} > {critical}",
                counts[x],
                w.map(|v| v / total)
            );
        }
        // An out-of-range state is an error, not a panic.
        assert!(expert.answer(4).is_err());
    }

    /// `PolicyExpert` answers from its policy, and an out-of-range state is an error.
    #[test]
    fn policy_expert_answers_its_policy() {
        let policy = [2u8, 0, 1];
        let mut expert = PolicyExpert::new(&policy);
        for (x, &b) in policy.iter().enumerate() {
            assert_eq!(expert.answer(x as StateId), Ok(b));
        }
        assert!(expert.answer(3).is_err());
    }
}
