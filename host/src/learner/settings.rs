//! The learner's settings: [`LearnerSettings`], plain values with the command line's defaults,
//! and their checked form [`LoopSettings`] (the core's inference settings, the box, the
//! prior), with the start of `theta` ([`loop_start`]).

use std::num::NonZeroUsize;

use active_irl_core::BoxPrior;
use active_irl_core::MapOptions;
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{WalkOptions, WalkStep};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::criteria::{
    CriterionChoice, DEFAULT_ALPHA, MAX_HORIZON, PacSettings, check_alpha, exclusion_mask,
};
use crate::errors::{CliError, Context};
use crate::estimation::Method;
use crate::flags::{check_eta, default_threads, parse_bounds, positive};
use crate::model::ModelChoice;
use crate::priors::PriorSpec;
use crate::sampling::{ProposalChoice, local_options};
use crate::starting_points::{jittered_start, snap_to_grid};

/// The posterior step of each iteration: [`Method::Mcmc`] is MCMC PolicyWalk (Algorithm 1),
/// [`Method::Local`] the MAP by gradient ascent plus the local sampler (Algorithm 2); the
/// same choice as every command's `--algorithm`.
pub type Algorithm = Method;

/// Everything a learner is set up with, as plain values; [`Default`] gives the `active`
/// command's defaults (Algorithm 2, the entropy criterion, the box `0,1`, `eta` 5, 100
/// samples, one query per iteration, seed 0).
#[derive(Clone, Debug, PartialEq)]
pub struct LearnerSettings {
    /// The posterior step.
    pub algorithm: Algorithm,
    /// The learner's confidence `eta >= 0` in the expert.
    pub eta: f32,
    /// The box prior: `LO,HI`, or one pair per parameter.
    pub bounds: Vec<f32>,
    /// The reward model.
    pub model: ModelChoice,
    /// The prior.
    pub prior: PriorSpec,
    /// The query criterion.
    pub criterion: CriterionChoice,
    /// The value at risk's quantile in `(0, 1]`.
    pub alpha: f32,
    /// Posterior samples `N` per iteration.
    pub samples: u32,
    /// PolicyWalk's grid step; `None` for a twentieth of the first box side.
    pub delta: Option<f32>,
    /// PolicyWalk's burn-in steps.
    pub burn_in: u32,
    /// PolicyWalk's steps between kept samples (0 counts as 1).
    pub thinning: u32,
    /// The local sampler's ball radius or Gaussian deviation; `None` for the default spread
    /// ([`crate::sampling::local_options`]).
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    pub proposal: ProposalChoice,
    /// Histogram bins `K` of the entropy criterion.
    pub bins: usize,
    /// Queries per iteration (distinct states).
    pub queries: usize,
    /// Seed of every random choice of the learner.
    pub seed: u64,
    /// States never asked (`--exclude-states`), besides the uninformative ones.
    pub exclude_states: Vec<usize>,
    /// PAC-EIG's regret threshold and start states (`--epsilon`, `--start-states`).
    pub pac: PacSettings,
    /// The pairs of each query: 1 for single-state queries, `H` for trajectories of `H`
    /// steps from each queried start state (`--query trajectory --horizon H`).
    pub horizon: usize,
    /// The threads of the solves of an MDP past 65,535 states (`--threads`; the default: the
    /// number of cores), their values to the solve's tolerance rather than bit for bit one
    /// thread's ([`crate::parallel::Threads`]).
    pub threads: NonZeroUsize,
}

impl Default for LearnerSettings {
    fn default() -> Self {
        LearnerSettings {
            algorithm: Algorithm::Local,
            eta: 5.0,
            bounds: vec![0.0, 1.0],
            model: ModelChoice::Tabular,
            prior: PriorSpec::Box,
            criterion: CriterionChoice::Entropy,
            alpha: DEFAULT_ALPHA,
            samples: 100,
            delta: None,
            burn_in: 500,
            thinning: 5,
            radius: None,
            proposal: ProposalChoice::Ball,
            bins: 10,
            queries: 1,
            seed: 0,
            exclude_states: Vec::new(),
            pac: PacSettings::default(),
            horizon: 1,
            threads: default_threads(),
        }
    }
}

/// The learner's settings after validation.
#[derive(Clone, Debug)]
pub struct LoopSettings {
    /// The posterior step.
    pub inference: Inference,
    /// The query criterion.
    pub strategy: CriterionChoice,
    /// The value at risk's quantile.
    pub alpha: f32,
    /// The prior.
    pub prior: PriorSpec,
    /// Histogram bins `K` of the entropy criterion.
    pub bins: usize,
    /// The learner's `eta`.
    pub eta: f32,
    /// Lower bounds per parameter.
    pub lo: Vec<f32>,
    /// Upper bounds per parameter.
    pub hi: Vec<f32>,
    /// Queries per iteration.
    pub queries: usize,
    /// The seed.
    pub seed: u64,
    /// `excluded[x]`: state `x` is never asked (empty: none is excluded).
    pub excluded: Vec<bool>,
    /// PAC-EIG's settings, checked.
    pub pac: PacSettings,
    /// The pairs of each query (1, or the trajectories' horizon).
    pub horizon: usize,
    /// The threads of the solves past 65,535 states.
    pub threads: NonZeroUsize,
}

impl LearnerSettings {
    /// Checks the settings for a model of `P` parameters over `S` states; errors name the
    /// settings as the `active` command's flags.
    pub fn resolve(&self, num_params: usize, num_states: usize) -> Result<LoopSettings, CliError> {
        check_eta(self.eta)?;
        let (lo, hi) = parse_bounds(&self.bounds, num_params)?;
        if self.queries == 0 || self.queries > num_states {
            return Err(CliError::input(format!(
                "--queries-per-iter: give 1 to {num_states}"
            )));
        }
        if self.samples == 0 {
            return Err(CliError::input("--samples: give at least 1"));
        }
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(CliError::input(format!(
                "--horizon: {} is outside 1 to {MAX_HORIZON}",
                self.horizon
            )));
        }
        if self.bins == 0 || self.bins > 1 << 16 {
            return Err(CliError::input("--bins: give 1 to 65536"));
        }
        let inference = self.inference(&lo, &hi)?;
        let alpha = check_alpha(self.alpha)?;
        self.pac.check(num_states)?;
        self.prior.check_dims(num_params, num_states)?;
        Ok(LoopSettings {
            inference,
            strategy: self.criterion,
            alpha,
            prior: self.prior.clone(),
            bins: self.bins,
            eta: self.eta,
            lo,
            hi,
            queries: self.queries,
            seed: self.seed,
            excluded: exclusion_mask(&self.exclude_states, num_states)?,
            pac: self.pac.clone(),
            horizon: self.horizon,
            threads: self.threads,
        })
    }

    /// The core's inference settings on the box `lo..hi`.
    fn inference(&self, lo: &[f32], hi: &[f32]) -> Result<Inference, CliError> {
        Ok(match self.algorithm {
            Algorithm::Mcmc => {
                let delta = positive("--delta", self.delta.unwrap_or((hi[0] - lo[0]) / 20.0))?;
                Inference::PolicyWalk {
                    walk: WalkOptions {
                        step: WalkStep::Uniform(delta),
                        burn_in: self.burn_in,
                        thinning: self.thinning.max(1),
                    },
                    samples: self.samples,
                }
            }
            Algorithm::Local => Inference::Local {
                map: MapOptions::DEFAULT,
                local: local_options(self.proposal, self.radius, lo, hi)?,
                samples: self.samples,
            },
        })
    }
}

/// The start of the learner's `theta`: a seeded jitter around the box centre (Algorithm 2),
/// or the box centre snapped to PolicyWalk's grid (Algorithm 1).
pub fn loop_start(
    settings: &LoopSettings,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Vec<f32>, CliError> {
    let prior = BoxPrior::per_parameter(&settings.lo, &settings.hi).context("--bounds")?;
    let centre = jittered_start(&prior, settings.lo.len(), rng);
    Ok(match settings.inference {
        Inference::PolicyWalk { walk, .. } => {
            let delta = walk.step.delta(&prior, 0);
            snap_to_grid(&centre, &settings.lo, &settings.hi, delta)
        }
        Inference::Local { .. } => centre,
    })
}
