//! The high-level learner: the paper's active loop (Algorithm 1 or 2) as `ask` and `tell`
//! over an MDP file, owning its memory on the heap.
//!
//! [`Learner::builder`] takes an [`MdpFile`] (or [`Learner::open`] a path), then a
//! demonstration, an algorithm, a criterion, a prior and the sampler's settings, each with
//! the `active` command's default ([`LearnerSettings`]); [`LearnerBuilder::build`] checks
//! them and sets up the core's [`ActiveLearner`](active_irl_core::active::ActiveLearner)
//! over the host's memory. Then each iteration:
//!
//! - [`Learner::ask`] runs the posterior step on the demonstration and returns the states
//!   to ask (a batch);
//! - [`Learner::tell`] records the answer to one of them; [`Learner::retract`] takes back the
//!   batch's last answer; the answer that completes the batch hands the batch to the core,
//!   in the order told, and returns the iteration's [`IterationReport`].
//!
//! [`Learner::policy`], [`Learner::theta`] and [`Learner::posterior`] read the learner's
//! state; [`Learner::estimate`] runs one posterior step over the whole demonstration
//! without asking, and [`Learner::finish`] is that step at the end of a session: the last
//! `ask` estimated before its batch was answered, so the final policy and `theta` are
//! those of `finish`, which has seen every answer. Errors are [`LearnerError`]s. [`estimate_posterior`] and
//! [`estimate_and_query`] run one seeded posterior step without a loop (the `posterior` and
//! `query` commands).
//!
//! ```no_run
//! use std::io::Write;
//!
//! use active_irl::learner::{Algorithm, Learner};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut learner = Learner::open("grid.mdp.json")?
//!     .algorithm(Algorithm::Local)
//!     .samples(50)
//!     .seed(1)
//!     .build()?;
//! let states = learner.ask()?.to_vec();
//! for state in states {
//!     learner.tell(state, 0)?;
//! }
//! // The estimate over every answer told (written through a fallible path: a closed pipe
//! // or a full disk is an error, not a panic).
//! writeln!(std::io::stdout(), "{:?}", learner.finish()?.policy)?;
//! # Ok(())
//! # }
//! ```

mod builder;
mod error;
mod one_step;
mod owned;
mod settings;

use active_irl_core::Likelihood;
use active_irl_core::Pair;
use active_irl_core::StateId;
use active_irl_core::posterior::Estimate;
use active_irl_core::query::next_state;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

pub use builder::LearnerBuilder;
use error::CoreContext;
pub use error::LearnerError;
pub use one_step::{estimate_and_query, estimate_posterior};
use owned::OwnedLearner;
pub use settings::{Algorithm, LearnerSettings, LoopSettings, loop_start};

use crate::io::MdpFile;

/// An active learner over an MDP file: the core's loop with its memory, the seeded random
/// generator and the open batch of questions.
pub struct Learner {
    owned: OwnedLearner,
    settings: LoopSettings,
    rng: Xoshiro256PlusPlus,
    num_states: usize,
    num_actions: usize,
    /// The answers of the open batch, in the order told.
    batch: Vec<Pair>,
    /// Whether the last `ask`'s batch still waits for answers.
    open: bool,
    /// The demonstration's length when the open batch was asked.
    before: usize,
    last: Option<Estimate>,
    estimate_solves: u64,
    /// The environment of trajectory queries: where the open trajectory is, and the
    /// generator of its moves.
    walk: Walk,
}

/// Where the open trajectory of a batch is (trajectory queries only): the state it waits
/// on, and the seeded generator of the environment's moves (its own stream, seeded from the
/// learner's seed, so that the learner's draws are those of single-state queries).
struct Walk {
    current: StateId,
    rng: Xoshiro256PlusPlus,
}

/// The constant that sets the environment's stream apart from the learner's.
const WALK_STREAM: u64 = 0x7472_616a_6563_746f;

/// One completed iteration: its questions, the answers, and what the posterior step cost.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationReport {
    /// 1-based.
    pub iteration: u32,
    /// The states asked.
    pub queries: Vec<StateId>,
    /// The answers, in the order told.
    pub answers: Vec<u8>,
    /// The pairs of the demonstration the iteration's posterior step saw (the batch's
    /// answers not among them).
    pub demo_size: usize,
    /// MDP solves of the iteration's posterior step.
    pub solves: u32,
    /// The largest `Hbar` of the iteration's posterior.
    pub max_entropy: f32,
    /// PolicyWalk's acceptance (0 for Algorithm 2).
    pub acceptance: f32,
}

/// The summary of the last posterior step.
#[derive(Clone, Copy, Debug)]
pub struct Posterior<'l> {
    /// The posterior mean policy `pi_D(x, a)` (eq. 3), `S A` row-major.
    pub mean_policy: &'l [f32],
    /// `Hbar(x)` (eq. 11).
    pub entropy: &'l [f32],
    /// The criterion's scores of the last `ask` (empty before the first).
    pub scores: &'l [f32],
    /// The learner's policy.
    pub policy: &'l [u8],
    /// `theta` after the step (the MAP, or the chain's state).
    pub theta: &'l [f32],
    /// PolicyWalk's acceptance (MCMC only).
    pub acceptance: Option<f32>,
    /// The core's record of the step: its cost by kind, the MAP's status, the samplers'
    /// counts.
    pub estimate: Estimate,
    /// The log-likelihood at `theta` of the demonstration the step saw.
    pub log_likelihood: f32,
    /// MDP solves of the step.
    pub solves: u32,
}

/// Checks a state and an action against `S` and `A`.
fn check_pair(state: StateId, action: u8, s: usize, a: usize) -> Result<(), LearnerError> {
    if state as usize >= s {
        return Err(LearnerError::StateOutOfRange {
            state: state as usize,
            num_states: s,
        });
    }
    if action as usize >= a {
        return Err(LearnerError::ActionOutOfRange {
            action: action as usize,
            num_actions: a,
        });
    }
    Ok(())
}

impl Learner {
    /// A builder for a learner of `file`, with the command line's defaults.
    pub fn builder(file: MdpFile) -> LearnerBuilder {
        LearnerBuilder::new(file)
    }

    /// A builder for a learner of the MDP file at `path`.
    pub fn open(path: impl AsRef<std::path::Path>) -> Result<LearnerBuilder, LearnerError> {
        LearnerBuilder::open(path)
    }

    fn from_parts(
        owned: OwnedLearner,
        settings: LoopSettings,
        rng: Xoshiro256PlusPlus,
        num_states: usize,
        num_actions: usize,
    ) -> Self {
        let walk_seed = settings.seed ^ WALK_STREAM;
        Learner {
            owned,
            settings,
            rng,
            num_states,
            num_actions,
            batch: Vec::new(),
            open: false,
            before: 0,
            last: None,
            estimate_solves: 0,
            walk: Walk {
                current: 0,
                rng: Xoshiro256PlusPlus::seed_from_u64(walk_seed),
            },
        }
    }

    /// The next iteration's questions: the posterior step on the demonstration, then the
    /// criterion's choice of distinct states. Refused while the last batch has unanswered
    /// questions.
    pub fn ask(&mut self) -> Result<&[StateId], LearnerError> {
        if self.open {
            return Err(LearnerError::BatchOpen {
                unanswered: self.unanswered(),
            });
        }
        let rng = &mut self.rng;
        self.owned
            .with_learner_mut(|l| l.ask(rng).map(|_| ()))
            .core("active loop")?;
        let core = self.owned.borrow_learner();
        self.last = core.last_iteration().map(|it| it.estimate);
        self.before = core.demonstration().len();
        self.batch.clear();
        self.open = true;
        Ok(self.queries())
    }

    /// The first question of the open batch without an answer, if any. With trajectory
    /// queries: the state the open trajectory is in, or at the end of one the next start
    /// state (the starts in the order asked).
    pub fn next_question(&self) -> Option<StateId> {
        if !self.open {
            return None;
        }
        let h = self.horizon();
        if h > 1 {
            let told = self.batch.len();
            return if !told.is_multiple_of(h) {
                Some(self.walk.current)
            } else {
                self.queries().get(told / h).copied()
            };
        }
        let answered = |x: StateId| self.batch.iter().any(|p| p.state == x);
        self.queries().iter().copied().find(|&x| !answered(x))
    }

    /// The answers the open batch still waits for.
    fn unanswered(&self) -> usize {
        let pairs = self.queries().len().saturating_mul(self.horizon());
        pairs.saturating_sub(self.batch.len())
    }

    /// The pairs each query asks for: 1, or the trajectories' horizon (the core learner's,
    /// set from the settings when it was built).
    pub fn horizon(&self) -> usize {
        self.owned.borrow_learner().horizon()
    }

    /// With trajectory queries, moves the open trajectory on after the answer `pair`: the
    /// next state drawn from the MDP's transitions with the environment's generator.
    fn walk_on(&mut self, pair: Pair) {
        let core = self.owned.borrow_learner();
        let Some(transitions) = core.likelihood().transitions() else {
            return;
        };
        let (x, a) = (pair.state as usize, pair.action as usize);
        self.walk.current =
            next_state(&transitions, x, a, &mut self.walk.rng).unwrap_or(pair.state);
    }

    /// The expert takes `action` in `state`. In an open batch, `state` must be one of its
    /// unanswered questions; the answer that completes the batch tells the core every answer
    /// and returns the iteration's report. With no open batch, the pair joins the
    /// demonstration at once.
    pub fn tell(
        &mut self,
        state: StateId,
        action: u8,
    ) -> Result<Option<IterationReport>, LearnerError> {
        check_pair(state, action, self.num_states, self.num_actions)?;
        if !self.open {
            self.owned
                .with_learner_mut(|l| l.tell(state, action))
                .core("active loop")?;
            return Ok(None);
        }
        if !self.is_unanswered(state) {
            return Err(LearnerError::NotAsked { state });
        }
        let pair = Pair { state, action };
        self.batch.push(pair);
        let h = self.horizon();
        if h > 1 && !self.batch.len().is_multiple_of(h) {
            self.walk_on(pair);
        }
        if self.next_question().is_some() {
            return Ok(None);
        }
        self.commit().map(Some)
    }

    fn is_unanswered(&self, state: StateId) -> bool {
        if self.horizon() > 1 {
            return self.next_question() == Some(state);
        }
        self.queries().contains(&state) && !self.batch.iter().any(|p| p.state == state)
    }

    /// Tells the core the batch's answers and reports the iteration.
    fn commit(&mut self) -> Result<IterationReport, LearnerError> {
        let batch = std::mem::take(&mut self.batch);
        self.open = false;
        self.owned
            .with_learner_mut(|l| {
                batch
                    .iter()
                    .try_for_each(|pair| l.tell(pair.state, pair.action))
            })
            .core("active loop")?;
        let core = self.owned.borrow_learner();
        let Some(it) = core.last_iteration() else {
            return Err(LearnerError::NotEstimated);
        };
        let answers = it.demonstration.get(self.before..).unwrap_or_default();
        Ok(IterationReport {
            iteration: it.iteration,
            queries: it.queries.to_vec(),
            answers: answers.iter().map(|p| p.action).collect(),
            demo_size: self.before,
            solves: it.solves,
            max_entropy: it.entropy.iter().copied().fold(0.0, f32::max),
            acceptance: it.acceptance,
        })
    }

    /// Takes back the last answer of the open batch (its question is asked again) and
    /// returns it.
    pub fn retract(&mut self) -> Result<Pair, LearnerError> {
        if !self.open {
            return Err(LearnerError::NothingToRetract);
        }
        let pair = self.batch.pop().ok_or(LearnerError::NothingToRetract)?;
        // A trajectory goes back to the state of the answer taken back.
        self.walk.current = pair.state;
        Ok(pair)
    }

    /// One posterior step over the whole demonstration, without asking (with no pairs, the
    /// posterior is the prior's); refused while a batch is open.
    pub fn estimate(&mut self) -> Result<Posterior<'_>, LearnerError> {
        if self.open {
            return Err(LearnerError::BatchOpen {
                unanswered: self.unanswered(),
            });
        }
        let rng = &mut self.rng;
        let estimate = self
            .owned
            .with_learner_mut(|l| l.estimate(rng))
            .core("active loop")?;
        self.estimate_solves += u64::from(estimate.cost.solves);
        self.last = Some(estimate);
        self.posterior()
    }

    /// The final estimate of a session: one posterior step over the whole demonstration,
    /// every answer told (the same step as [`Learner::estimate`]). An iteration's policy is
    /// that of its `ask`, made before its answers were told; after the last batch, call this
    /// for the estimate that has learned them. Refused while a batch is open.
    pub fn finish(&mut self) -> Result<Posterior<'_>, LearnerError> {
        self.estimate()
    }

    /// The summary of the last posterior step (of `ask`, `estimate` or `finish`).
    pub fn posterior(&self) -> Result<Posterior<'_>, LearnerError> {
        let estimate = self.last.ok_or(LearnerError::NotEstimated)?;
        let core = self.owned.borrow_learner();
        Ok(Posterior {
            mean_policy: core.mean_policy(),
            entropy: core.entropy(),
            scores: core
                .last_iteration()
                .map(|it| it.scores)
                .unwrap_or_default(),
            policy: core.learned_policy(),
            theta: core.theta(),
            acceptance: estimate.walk.map(|w| w.acceptance()),
            estimate,
            log_likelihood: estimate.log_likelihood,
            solves: estimate.cost.solves,
        })
    }

    /// The learner's policy after the last posterior step (the MAP reward's greedy policy
    /// for Algorithm 2, the greedy actions of the mean policy for Algorithm 1).
    pub fn policy(&self) -> &[u8] {
        self.owned.borrow_learner().learned_policy()
    }

    /// The current `theta` (the MAP, or the chain's state).
    pub fn theta(&self) -> &[f32] {
        self.owned.borrow_learner().theta()
    }

    /// The parameters of the last posterior step's samples, `N P` row-major (empty unless
    /// the builder's [`keep_samples`](LearnerBuilder::keep_samples)).
    pub fn sample_thetas(&self) -> &[f32] {
        self.owned.borrow_learner().sample_thetas()
    }

    /// The posterior variance of the policy, `Var[pi(x, a)]` over the last posterior step's
    /// samples, into `out` (`S A` numbers).
    pub fn policy_variance(&self, out: &mut [f32]) -> Result<(), LearnerError> {
        self.owned
            .borrow_learner()
            .summary()
            .policy_variance(out)
            .core("policy variance")
    }

    /// How many states the criterion never asks, and why.
    pub fn left_out(&self) -> crate::criteria::LeftOut {
        crate::criteria::LeftOut::of(self.owned.borrow_learner().left_out())
    }

    /// The last `ask`'s questions (fewer than the queries per iteration when fewer states
    /// are askable).
    pub fn queries(&self) -> &[StateId] {
        self.owned.borrow_learner().queries()
    }

    /// The answers given to the open batch so far.
    pub fn batch(&self) -> &[Pair] {
        &self.batch
    }

    /// The demonstration the core has: the initial pairs and the completed batches'
    /// answers.
    pub fn demonstration(&self) -> &[Pair] {
        self.owned.borrow_learner().demonstration()
    }

    /// Iterations asked so far.
    pub fn iteration(&self) -> u32 {
        self.owned.borrow_learner().iteration()
    }

    /// MDP solves of every posterior step (the iterations' and `estimate`'s).
    pub fn solves(&self) -> u64 {
        self.owned.borrow_learner().total_solves() + self.estimate_solves
    }

    /// The MDP file.
    pub fn file(&self) -> &MdpFile {
        self.owned.borrow_file()
    }

    /// The checked settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }
}
