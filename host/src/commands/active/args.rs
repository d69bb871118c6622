//! The flags of `active` and their conversion into the learner's settings.

use std::path::{Path, PathBuf};

use clap::ValueEnum;

use crate::criteria::{CriterionArgs, CriterionChoice};
use crate::errors::CliError;
use crate::flags::SolveThreads;
use crate::learner::{Algorithm, LearnerSettings};
use crate::model::ModelChoice;
use crate::priors::PriorArgs;
use crate::sampling::ProposalArgs;

/// Who answers the queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExpertKind {
    /// A person at the terminal.
    Human,
}

/// The query strategies: the criteria of [`crate::criteria`].
pub type StrategyChoice = CriterionChoice;

/// Flags of `active`.
#[derive(clap::Args, Debug, Clone)]
#[command(group(clap::ArgGroup::new("who").required(true).args(["target", "expert"])))]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The initial demonstration (JSON or CSV); none when absent.
    #[arg(long)]
    pub demo: Option<PathBuf>,
    /// The posterior step: 1 (PolicyWalk MCMC) or 2 (the MAP by gradient ascent plus the
    /// local sampler), the paper's Algorithms 1 and 2.
    #[arg(long, alias = "method", value_enum, default_value = "2")]
    pub algorithm: Algorithm,
    /// Iterations of the loop.
    #[arg(long, default_value_t = 5)]
    pub iterations: u32,
    /// Queries per iteration (distinct states).
    #[arg(long, default_value_t = 1)]
    pub queries_per_iter: usize,
    /// Seed of every random choice of the learner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The threads of the solves past 65,535 states.
    #[command(flatten)]
    pub threads: SolveThreads,
    /// Simulate the expert with this MDP file's reward (same states and actions).
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Ask a person instead.
    #[arg(long, value_enum)]
    pub expert: Option<ExpertKind>,
    /// The simulated expert draws from its Boltzmann policy with this `eta` (greedy when
    /// absent).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub expert_eta: Option<f32>,
    /// Where the answers go (CSV), appended one by one.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the session saved in `--out`.
    #[arg(long)]
    pub resume: bool,
    /// The learner's confidence in the expert.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub eta: f32,
    /// The box prior: `LO,HI`, or one pair per parameter.
    #[arg(
        value_parser = crate::flags::f32_flag,
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,1"
    )]
    pub bounds: Vec<f32>,
    /// The reward model.
    #[arg(long, value_enum, default_value_t = ModelChoice::Tabular)]
    pub model: ModelChoice,
    /// The prior.
    #[command(flatten)]
    pub prior: PriorArgs,
    /// The query criterion.
    #[arg(long, value_enum, default_value_t = StrategyChoice::Entropy)]
    pub strategy: StrategyChoice,
    /// The criterion's parameters.
    #[command(flatten)]
    pub criterion: CriterionArgs,
    /// Posterior samples `N` per iteration.
    #[arg(long, default_value_t = 100)]
    pub samples: u32,
    /// PolicyWalk's grid step (default: a twentieth of the first box side).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub delta: Option<f32>,
    /// PolicyWalk's burn-in steps.
    #[arg(long, default_value_t = 500)]
    pub burn_in: u32,
    /// PolicyWalk's steps between kept samples.
    #[arg(long, default_value_t = 5)]
    pub thinning: u32,
    /// The local sampler's ball radius, or the Gaussian proposals' standard deviation per
    /// coordinate (default: a tenth of the widest box side per coordinate, the ball's radius
    /// times `sqrt(P)`).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    #[command(flatten)]
    pub proposal: ProposalArgs,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
    /// Print one JSON object at the end instead of a line per iteration.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// The learner's settings of these flags (the prior's flags checked; the rest is checked
    /// by [`LearnerSettings::resolve`]).
    pub fn settings(&self) -> Result<LearnerSettings, CliError> {
        Ok(LearnerSettings {
            algorithm: self.algorithm,
            eta: self.eta,
            bounds: self.bounds.clone(),
            model: self.model,
            prior: self.prior.spec()?,
            criterion: self.strategy,
            alpha: self.criterion.alpha,
            pac: self.criterion.pac(),
            samples: self.samples,
            delta: self.delta,
            burn_in: self.burn_in,
            thinning: self.thinning,
            radius: self.radius,
            proposal: self.proposal.proposal,
            bins: self.bins,
            queries: self.queries_per_iter,
            seed: self.seed,
            exclude_states: self.criterion.exclude_states.clone(),
            horizon: self.criterion.horizon()?,
            threads: self.threads.get()?,
        })
    }
}

/// Checks `--out`: the answers are CSV, so a JSON name is refused.
pub(super) fn check_out(path: &Path) -> Result<(), CliError> {
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if json {
        return Err(CliError::input(format!(
            "--out {}: the answer file is CSV (`state,action` lines), not JSON; give a name \
             ending in .csv",
            path.display()
        )));
    }
    Ok(())
}
