//! [`LearnerBuilder`]: a learner's MDP file, demonstration and settings, with the command
//! line's defaults.

use std::num::NonZeroUsize;
use std::path::Path;

use active_irl_core::Pair;
use active_irl_core::RewardModel;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::Learner;
use super::error::{CoreContext, LearnerError};
use super::owned::{self, Parts};
use super::settings::{Algorithm, LearnerSettings, loop_start};
use crate::criteria::{CriterionChoice, CriterionScratch};
use crate::errors::CliError;
use crate::io::{self, MdpFile};
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::model::{ModelChoice, ModelInputs};
use crate::priors::{PriorSpec, PriorStorage};
use crate::sampling::ProposalChoice;

/// Sets up a [`Learner`]: start from [`Learner::builder`] (or [`Learner::open`]), change
/// what differs from the defaults ([`LearnerSettings::default`]), then
/// [`build`](Self::build).
#[derive(Clone, Debug)]
pub struct LearnerBuilder {
    file: MdpFile,
    demo: Vec<Pair>,
    settings: LearnerSettings,
    /// The start of `theta`; `None` for [`loop_start`]'s.
    start: Option<Vec<f32>>,
    /// Whether the memory keeps each iteration's posterior samples.
    keep_samples: bool,
}

impl LearnerBuilder {
    /// A learner of `file` with no demonstration and the default settings.
    pub fn new(file: MdpFile) -> Self {
        LearnerBuilder {
            file,
            demo: Vec::new(),
            settings: LearnerSettings::default(),
            start: None,
            keep_samples: false,
        }
    }

    /// Reads the MDP file at `path` ([`io::read_mdp`]).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LearnerError> {
        Ok(LearnerBuilder::new(io::read_mdp(path.as_ref())?))
    }

    /// The MDP file.
    pub fn file(&self) -> &MdpFile {
        &self.file
    }

    /// The initial demonstration.
    pub fn demo(mut self, pairs: impl Into<Vec<Pair>>) -> Self {
        self.demo = pairs.into();
        self
    }

    /// Reads the initial demonstration from a JSON or CSV file ([`io::read_demo`]).
    pub fn demo_file(self, path: impl AsRef<Path>) -> Result<Self, LearnerError> {
        let pairs = io::read_demo(path.as_ref(), &self.file)?;
        Ok(self.demo(pairs))
    }

    /// Every setting at once.
    pub fn settings(mut self, settings: LearnerSettings) -> Self {
        self.settings = settings;
        self
    }

    /// The posterior step (default: [`Algorithm::Local`]).
    pub fn algorithm(mut self, algorithm: Algorithm) -> Self {
        self.settings.algorithm = algorithm;
        self
    }

    /// The query criterion (default: the entropy).
    pub fn criterion(mut self, criterion: CriterionChoice) -> Self {
        self.settings.criterion = criterion;
        self
    }

    /// The value at risk's quantile (default 0.95).
    pub fn alpha(mut self, alpha: f32) -> Self {
        self.settings.alpha = alpha;
        self
    }

    /// The prior (default: uniform on the box).
    pub fn prior(mut self, prior: PriorSpec) -> Self {
        self.settings.prior = prior;
        self
    }

    /// The box: `[lo, hi]` for every parameter, or one pair per parameter (default `0, 1`).
    pub fn bounds(mut self, bounds: &[f32]) -> Self {
        self.settings.bounds = bounds.to_vec();
        self
    }

    /// The reward model (default: tabular).
    pub fn model(mut self, model: ModelChoice) -> Self {
        self.settings.model = model;
        self
    }

    /// The learner's confidence in the expert (default 5).
    pub fn eta(mut self, eta: f32) -> Self {
        self.settings.eta = eta;
        self
    }

    /// Posterior samples per iteration (default 100).
    pub fn samples(mut self, samples: u32) -> Self {
        self.settings.samples = samples;
        self
    }

    /// PolicyWalk's grid step (default: a twentieth of the first box side).
    pub fn delta(mut self, delta: f32) -> Self {
        self.settings.delta = Some(delta);
        self
    }

    /// PolicyWalk's burn-in steps (default 500).
    pub fn burn_in(mut self, burn_in: u32) -> Self {
        self.settings.burn_in = burn_in;
        self
    }

    /// PolicyWalk's steps between kept samples (default 5).
    pub fn thinning(mut self, thinning: u32) -> Self {
        self.settings.thinning = thinning;
        self
    }

    /// The local sampler's ball radius or Gaussian deviation (default: a tenth of the widest
    /// box side per coordinate).
    pub fn radius(mut self, radius: f32) -> Self {
        self.settings.radius = Some(radius);
        self
    }

    /// Histogram bins `K` of the entropy criterion (default 10).
    pub fn bins(mut self, bins: usize) -> Self {
        self.settings.bins = bins;
        self
    }

    /// The local sampler's proposal (default: the ball).
    pub fn proposal(mut self, proposal: ProposalChoice) -> Self {
        self.settings.proposal = proposal;
        self
    }

    /// Queries per iteration (default 1).
    pub fn queries(mut self, queries: usize) -> Self {
        self.settings.queries = queries;
        self
    }

    /// Trajectory queries of `horizon` pairs (default 1: single states): `ask` returns start
    /// states, and [`Learner::next_question`] the state each trajectory is in as the
    /// environment moves.
    pub fn horizon(mut self, horizon: usize) -> Self {
        self.settings.horizon = horizon;
        self
    }

    /// States never to ask (default: none; the uninformative states are never asked either).
    pub fn exclude_states(mut self, states: &[usize]) -> Self {
        self.settings.exclude_states = states.to_vec();
        self
    }

    /// The threads of the solves of an MDP past 65,535 states (the default: the number of
    /// cores); smaller MDPs solve on one, with the same bits everywhere. Past them the
    /// values agree with one thread's to the solve's tolerance: `1` for the same numbers on
    /// every machine.
    pub fn threads(mut self, threads: NonZeroUsize) -> Self {
        self.settings.threads = threads;
        self
    }

    /// The seed of every random choice (default 0).
    pub fn seed(mut self, seed: u64) -> Self {
        self.settings.seed = seed;
        self
    }

    /// The start of `theta` (default: [`loop_start`]'s, a seeded jitter around the box
    /// centre, snapped to PolicyWalk's grid for Algorithm 1). A start given here is taken
    /// as it is and draws nothing from the seeded generator; the core refuses one outside
    /// the box for Algorithm 1.
    pub fn start(mut self, theta: impl Into<Vec<f32>>) -> Self {
        self.start = Some(theta.into());
        self
    }

    /// Also keeps the parameters of each iteration's posterior samples
    /// ([`Learner::sample_thetas`]; default: not kept).
    pub fn keep_samples(mut self) -> Self {
        self.keep_samples = true;
        self
    }

    /// Checks the settings and the demonstration and builds the learner (its memory on the
    /// heap).
    pub fn build(self) -> Result<Learner, LearnerError> {
        let LearnerBuilder {
            file,
            demo,
            settings,
            start,
            keep_samples,
        } = self;
        let (s, a) = (file.num_states(), file.num_actions());
        check_demo(&demo, s, a)?;
        let (num_params, reward_len) = {
            let inputs = ModelInputs::new(&file, settings.model)?;
            let model = inputs.model()?;
            (model.num_params(), model.reward_len())
        };
        let loop_settings = settings.resolve(num_params, s)?;
        let storage = {
            let mdp = file.mdp().core("mdp")?;
            let (lo, hi) = (&loop_settings.lo, &loop_settings.hi);
            PriorStorage::for_file(&loop_settings.prior, lo, hi, &file, &mdp)?
        };
        storage.prior()?;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(loop_settings.seed);
        let start = match start {
            Some(theta) => theta,
            None => loop_start(&loop_settings, &mut rng)?,
        };
        let samples = loop_settings.inference.samples() as usize;
        let (bins, queries) = (loop_settings.bins, loop_settings.queries);
        let mut memory = LearnerMemory::new(s, a, num_params, bins, reward_len, queries);
        if loop_settings.strategy.needs_losses() {
            memory = memory.keep_losses(samples);
        }
        if loop_settings.strategy.needs_policies() {
            memory = memory.keep_policies(samples);
        }
        if keep_samples {
            memory = memory.keep_samples(samples);
        }
        let owned = owned::build(Parts {
            file,
            storage,
            memory,
            scratch: CriterionScratch::new(loop_settings.strategy, samples)
                .with_pac(&loop_settings.pac),
            demo: &demo,
            settings: &loop_settings,
            model: settings.model,
            start: &start,
        })?;
        Ok(Learner::from_parts(owned, loop_settings, rng, s, a))
    }
}

/// Checks the demonstration's size and its pairs' states and actions.
fn check_demo(demo: &[Pair], num_states: usize, num_actions: usize) -> Result<(), LearnerError> {
    if demo.len() > DEMO_CAPACITY {
        return Err(LearnerError::Host(CliError::input(format!(
            "demonstration: {} pairs, more than the {DEMO_CAPACITY} the learner holds",
            demo.len()
        ))));
    }
    for pair in demo {
        super::check_pair(pair.state, pair.action, num_states, num_actions)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::MdpParts;

    /// Two states, two actions: action 0 stays, action 1 moves to the other state.
    fn two_states() -> MdpFile {
        let csr = (vec![1, 2, 3, 4], vec![0u32, 1, 1, 0], vec![1.0; 4]);
        let parts = MdpParts::new(0.9, vec!["stay".into(), "move".into()], 2, csr);
        MdpFile::from_parts("two states", parts).expect("file")
    }

    #[test]
    fn a_given_start_is_theta_and_kept_samples_fill_n_by_p() {
        let mut learner = Learner::builder(two_states())
            .demo(vec![Pair {
                state: 0,
                action: 1,
            }])
            .samples(7)
            .start([0.25, 0.75])
            .keep_samples()
            .build()
            .expect("learner");
        assert_eq!(learner.theta(), &[0.25, 0.75]);
        assert_eq!(learner.sample_thetas().len(), 14);
        learner.ask().expect("ask");
        let mut var = [0.0; 4];
        learner.policy_variance(&mut var).expect("variance");
        assert!(var.iter().all(|v| v.is_finite() && *v >= 0.0));
        let plain = Learner::builder(two_states()).build().expect("learner");
        assert!(plain.sample_thetas().is_empty());
    }

    #[test]
    fn a_start_of_the_wrong_length_is_refused() {
        let built = Learner::builder(two_states()).start([0.5]).build();
        assert!(built.is_err());
    }
}
