//! The MAP reward of a demonstration (the `map` command, and the Python module's
//! `Mdp.map_estimate`): projected gradient ascent on the log-posterior from a seeded jitter
//! around the box centre, for the tabular, linear or quadratic model and any prior.

use std::num::NonZeroUsize;

use active_irl_core::{Demonstration, LogPosterior, Pair, RewardModel};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::errors::{CliError, Context};
use crate::estimation::ascend;
use crate::flags::{check_eta, check_tolerance, parse_bounds};
use crate::io::MdpFile;
use crate::model::{ModelChoice, ModelInputs};
use crate::parallel::Threads;
use crate::priors::{PriorSpec, PriorStorage};
use crate::solving::host_problem;
use crate::starting_points::jittered_start;

/// What the ascent is set up with (the `map` command's flags).
#[derive(Clone, Debug, PartialEq)]
pub struct MapSettings {
    /// The expert's confidence `eta >= 0`.
    pub eta: f32,
    /// The box: `LO,HI` for every parameter, or one pair per parameter.
    pub bounds: Vec<f32>,
    /// The reward model.
    pub model: ModelChoice,
    /// The prior.
    pub prior: PriorSpec,
    /// Seed of the start's jitter.
    pub seed: u64,
    /// The largest number of accepted gradient steps.
    pub max_iterations: u32,
    /// Value-iteration tolerance.
    pub tolerance: f32,
    /// The threads of the solves of an MDP past 65,535 states ([`Threads`]).
    pub threads: NonZeroUsize,
}

/// The MAP and what its ascent reported.
#[derive(Clone, Debug, PartialEq)]
pub struct MapEstimate {
    /// The MAP reward (`S` numbers, or `S A` for a state-action reward).
    pub reward: Vec<f32>,
    /// The MAP parameters.
    pub theta: Vec<f32>,
    /// The MAP reward's greedy policy.
    pub policy: Vec<u8>,
    /// The log-likelihood of the demonstration at the MAP.
    pub log_likelihood: f32,
    /// Accepted steps.
    pub iterations: u32,
    /// MDP solves.
    pub solves: u32,
    /// `converged`, `stalled` or `iteration_limit`.
    pub status: &'static str,
}

/// The MAP of `file`'s reward given `pairs`.
pub fn map_estimate(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &MapSettings,
) -> Result<MapEstimate, CliError> {
    check_eta(settings.eta)?;
    let options = check_tolerance(settings.tolerance)?;
    let mdp = file.mdp().context("mdp")?;
    let inputs = ModelInputs::new(file, settings.model)?;
    let model = inputs.model()?;
    let demo = Demonstration::new_checked(&mdp, pairs).context("demo")?;
    let p = model.num_params();
    let (lo, hi) = parse_bounds(&settings.bounds, p)?;
    let storage = PriorStorage::for_file(&settings.prior, &lo, &hi, file, &mdp)?;
    let prior = storage.prior()?;
    let threads = Threads(settings.threads);
    let problem = host_problem(mdp, model, settings.eta, options)?.with_values_solver(&threads);
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).context("demo")?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(settings.seed);
    let mut theta = jittered_start(&prior, p, &mut rng);
    let ascent = ascend(posterior, settings.max_iterations, &mut theta)?;
    Ok(MapEstimate {
        reward: ascent.reward,
        theta,
        policy: ascent.policy,
        log_likelihood: ascent.log_likelihood,
        iterations: ascent.iterations,
        solves: ascent.solves,
        status: ascent.status.as_str(),
    })
}
