//! The posterior step of the paper's two algorithms, shared by the `posterior` and `query`
//! commands (their common flags, [`PosteriorArgs`]) and open to library callers, and the MAP
//! ascent it starts from (also the `map` command's).
//!
//! [`estimate_posterior`] builds the reward model, the problem and the prior (`--prior`,
//! [`crate::priors`]; the uniform box by default) from an MDP file and a demonstration, then
//! runs either
//! - MCMC PolicyWalk (Algorithm 1), from a grid point (the box centre snapped to the
//!   `delta`-grid from the lower bounds, or a warm start snapped the same way), or
//! - the local sampler of Algorithm 2: the MAP by gradient ascent (from a seeded jitter
//!   around the box centre, or a warm start), then `N` points of the `--proposal` around it
//!   (uniform in a ball by default, off-box points clamped), warm-started from the MAP's
//!   workspace,
//!
//! and summarises the samples: mean reward, mean policy (eq. 3), its variance, and the entropy
//! criterion `Hbar` (eq. 11) with its argmax, the query.

use std::num::NonZeroUsize;

use active_irl_core::StateId;
use active_irl_core::map::{MapBuffers, pairs_len};
use active_irl_core::posterior::{self, Estimate, Inference, PosteriorBuffers, Sampling};
use active_irl_core::query::{
    Criterion, PosteriorView, question_scores, top_states, top_states_among,
};
use active_irl_core::sampler::{WalkOptions, WalkStep};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    Demonstration, Likelihood, LogPosterior, MapOptions, MapState, MapStatus, Pair, Prior,
    RewardKind, RewardModel, SolveOptions, TabularLikelihood, WorkspaceMut,
};
use clap::{Args, ValueEnum};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::criteria::{CriterionChoice, CriterionScratch, LeftOut, PacSettings, exclusion_mask};
use crate::errors::{CliError, Context};
use crate::flags::{
    SolveThreads, check_eta, check_tolerance, count_flag, default_threads, parse_bounds,
};
use crate::io::MdpFile;
use crate::memory::{HostWorkspace, StepMemory};
use crate::model::{ModelChoice, ModelInputs};
use crate::parallel::Threads;
use crate::priors::{PriorArgs, PriorSpec, PriorStorage};
use crate::sampling::{ProposalArgs, ProposalChoice, local_options};
use crate::solving::host_problem;
use crate::starting_points::{jittered_start, snap_to_grid};

/// How the posterior is sampled: `--algorithm 1` or `2` on the command line (`mcmc` and
/// `local` are accepted too).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Algorithm 1: PolicyWalk MCMC over the reward box.
    #[value(name = "1", alias = "mcmc")]
    Mcmc,
    /// Algorithm 2: the MAP by gradient ascent, then a fixed number of samples around it
    /// (`--proposal`).
    #[value(name = "2", alias = "local")]
    Local,
}

impl Method {
    /// `mcmc` or `local`.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Mcmc => "mcmc",
            Method::Local => "local",
        }
    }
}

/// The flags `posterior` and `query` share.
#[derive(Args, Debug, Clone)]
pub struct PosteriorArgs {
    /// The posterior step: 1 (PolicyWalk MCMC) or 2 (the MAP by gradient ascent plus the
    /// local sampler), the paper's Algorithms 1 and 2.
    #[arg(long, alias = "method", value_enum, default_value = "2")]
    pub algorithm: Method,
    /// The expert's confidence `eta >= 0`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub eta: f32,
    /// The box: `LO,HI` for every parameter, or `LO1,HI1,LO2,HI2,...` per parameter.
    #[arg(
        value_parser = crate::flags::f32_flag,
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,1"
    )]
    pub bounds: Vec<f32>,
    /// The number of posterior samples `N` (at least 1).
    #[arg(long, default_value_t = 100, allow_hyphen_values = true)]
    pub samples: i64,
    /// Seed of the sampler (and of the MAP's start for `--algorithm 2`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// MCMC grid step (default: a twentieth of the first parameter's box side).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub delta: Option<f32>,
    /// MCMC steps discarded before the first sample.
    #[arg(long, default_value_t = 500, allow_hyphen_values = true)]
    pub burn_in: i64,
    /// MCMC steps between two kept samples (at least 1).
    #[arg(long, default_value_t = 5, allow_hyphen_values = true)]
    pub thinning: i64,
    /// Radius of the local sampler's ball, or the Gaussian proposals' standard deviation per
    /// coordinate (default: a spread of a tenth of the widest box side per coordinate, the
    /// ball's radius times `sqrt(P)`).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    #[command(flatten)]
    pub proposal: ProposalArgs,
    /// The prior.
    #[command(flatten)]
    pub prior: PriorArgs,
    /// Histogram bins `K` of the entropy criterion (at least 1).
    #[arg(long, default_value_t = 10, allow_hyphen_values = true)]
    pub bins: i64,
    /// The reward model.
    #[arg(long, value_enum, default_value_t = ModelChoice::Tabular)]
    pub model: ModelChoice,
    /// The largest number of accepted gradient steps of the MAP (`--algorithm 2`).
    #[arg(long, default_value_t = 200, allow_hyphen_values = true)]
    pub max_iterations: i64,
    /// Value-iteration tolerance.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 1e-5, allow_hyphen_values = true)]
    pub tolerance: f32,
    /// The threads of the solves past 65,535 states.
    #[command(flatten)]
    pub threads: SolveThreads,
}

/// The largest `K` of the entropy histogram (the core's limit).
pub const MAX_BINS: usize = 1 << 16;

impl PosteriorArgs {
    /// Checks the counts and converts the flags into settings (the values that need the
    /// file, such as the bounds and the default step, are checked by [`estimate_posterior`]).
    pub fn settings(&self) -> Result<PosteriorSettings, CliError> {
        let max = u32::MAX as i64;
        Ok(PosteriorSettings {
            method: self.algorithm,
            eta: self.eta,
            bounds: self.bounds.clone(),
            model: self.model,
            samples: count_flag("--samples", self.samples, 1, max)? as usize,
            delta: self.delta,
            burn_in: count_flag("--burn-in", self.burn_in, 0, max)? as u32,
            thinning: count_flag("--thinning", self.thinning, 1, max)? as u32,
            radius: self.radius,
            proposal: self.proposal.proposal,
            prior: self.prior.spec()?,
            bins: count_flag("--bins", self.bins, 1, MAX_BINS as i64)? as usize,
            max_iterations: count_flag("--max-iterations", self.max_iterations, 1, max)? as u32,
            tolerance: self.tolerance,
            keep_samples: false,
            threads: self.threads.get()?,
        })
    }
}

/// What [`estimate_posterior`] needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct PosteriorSettings {
    /// The sampler.
    pub method: Method,
    /// `eta >= 0`.
    pub eta: f32,
    /// The box as given on the command line: `LO,HI` or one pair per parameter.
    pub bounds: Vec<f32>,
    /// The reward model.
    pub model: ModelChoice,
    /// `N >= 1`.
    pub samples: usize,
    /// MCMC grid step; `None` for `(HI - LO) / 20` of the first parameter.
    pub delta: Option<f32>,
    /// MCMC burn-in steps.
    pub burn_in: u32,
    /// MCMC thinning (at least 1).
    pub thinning: u32,
    /// Local-sampler radius (the ball's) or standard deviation (the Gaussians'); `None` for
    /// the default spread ([`crate::sampling::local_options`]).
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    pub proposal: ProposalChoice,
    /// The prior.
    pub prior: PriorSpec,
    /// `K >= 1`.
    pub bins: usize,
    /// MAP iteration limit (local).
    pub max_iterations: u32,
    /// Value-iteration tolerance.
    pub tolerance: f32,
    /// Whether the result keeps each sample's parameters and weight
    /// ([`PosteriorResult::sample_thetas`], [`PosteriorResult::sample_weights`]).
    pub keep_samples: bool,
    /// The threads of the solves past 65,535 states ([`Threads`]).
    pub threads: NonZeroUsize,
}

impl PosteriorSettings {
    /// The defaults of the command line for `eta`, `bounds`, `N` and a method.
    pub fn new(method: Method, eta: f32, bounds: &[f32], samples: usize) -> Self {
        PosteriorSettings {
            method,
            eta,
            bounds: bounds.to_vec(),
            model: ModelChoice::Tabular,
            samples,
            delta: None,
            burn_in: 500,
            thinning: 5,
            radius: None,
            proposal: ProposalChoice::Ball,
            prior: PriorSpec::Box,
            bins: 10,
            max_iterations: 200,
            tolerance: 1e-5,
            keep_samples: false,
            threads: default_threads(),
        }
    }

    fn check(&self) -> Result<SolveOptions, CliError> {
        check_eta(self.eta)?;
        let options = check_tolerance(self.tolerance)?;
        if self.samples == 0 || self.samples > u32::MAX as usize {
            return Err(CliError::input(format!(
                "--samples: {} is not in 1..={}",
                self.samples,
                u32::MAX
            )));
        }
        if self.bins == 0 || self.bins > MAX_BINS {
            return Err(CliError::input(format!(
                "--bins: {} is not in 1..={MAX_BINS}",
                self.bins
            )));
        }
        if self.thinning == 0 {
            return Err(CliError::input("--thinning: 0 is not in 1..=4294967295"));
        }
        if self.max_iterations == 0 {
            return Err(CliError::input(
                "--max-iterations: 0 is not in 1..=4294967295",
            ));
        }
        if self.method == Method::Mcmc {
            let steps = self.burn_in as u64 + self.samples as u64 * self.thinning as u64;
            if steps > u32::MAX as u64 {
                return Err(CliError::input(format!(
                    "--samples: burn-in + samples * thinning = {steps} steps, more than {}",
                    u32::MAX
                )));
            }
        }
        positive_flag("--delta", self.delta)?;
        positive_flag("--radius", self.radius)?;
        Ok(options)
    }
}

fn positive_flag(flag: &str, value: Option<f32>) -> Result<(), CliError> {
    match value {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(CliError::input(format!(
            "{flag}: {v} is not a finite number > 0"
        ))),
        _ => Ok(()),
    }
}

/// The summary of one posterior estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct PosteriorResult {
    /// The method that produced it.
    pub method: Method,
    /// `S`.
    pub num_states: usize,
    /// `A`.
    pub num_actions: usize,
    /// The kind of the model's reward (`State`: `mean_reward` has `S` numbers;
    /// `StateAction`: `S A`, row-major by state).
    pub reward_kind: RewardKind,
    /// The posterior mean of the reward vector.
    pub mean_reward: Vec<f32>,
    /// The mean policy `pi_D(x, a)` (eq. 3), `S A` row-major.
    pub mean_policy: Vec<f32>,
    /// The posterior variance of `pi(x, a)`, `S A` row-major.
    pub policy_variance: Vec<f32>,
    /// `Hbar(x)` (eq. 11), `S`.
    pub entropy: Vec<f32>,
    /// `argmax_x Hbar(x)`, ties to the lowest index.
    pub query: usize,
    /// The MAP `theta` (local), the centre of the ball; the warm start of the next MAP.
    pub map_theta: Option<Vec<f32>>,
    /// The chain's last `theta` (MCMC), or the MAP `theta` (local): a warm start for the
    /// next estimate.
    pub last_theta: Vec<f32>,
    /// The number of samples.
    pub samples: usize,
    /// MDP solves: the MAP's and the sampler's.
    pub solves: u32,
    /// Accepted proposals over steps, burn-in included (MCMC only).
    pub acceptance: Option<f32>,
    /// Each sample's parameters, row-major `N x P` (empty unless
    /// [`PosteriorSettings::keep_samples`]).
    pub sample_thetas: Vec<f32>,
    /// Each sample's normalised weight, `N` (equal for MCMC; empty unless
    /// [`PosteriorSettings::keep_samples`]).
    pub sample_weights: Vec<f32>,
}

impl PosteriorResult {
    /// The `q` distinct states with the largest `Hbar`, ties to the lowest index (at most
    /// `S`).
    pub fn top_states(&self, q: usize) -> Vec<usize> {
        let mut out = vec![0; q.min(self.entropy.len())];
        let n = top_states(&self.entropy, &mut out);
        out[..n].iter().map(|&x| x as usize).collect()
    }
}

/// Estimates the posterior of `file`'s reward given `pairs` with `settings.method`, drawing
/// from `rng`. `warm_theta` (length `P`) replaces the default start: the MAP's start for
/// the local method (Algorithm 2's warm start from the previous MAP), the chain's start
/// (snapped to the grid and into the box) for MCMC.
pub fn estimate_posterior(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &PosteriorSettings,
    rng: &mut Xoshiro256PlusPlus,
    warm_theta: Option<&[f32]>,
) -> Result<PosteriorResult, CliError> {
    estimate(file, pairs, settings, rng, warm_theta, None).map(|(result, _)| result)
}

/// What a query criterion asks of the posterior: the criterion, the value at risk's `alpha`,
/// the number of distinct states to ask and the states never to ask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryRequest<'a> {
    /// The criterion.
    pub criterion: CriterionChoice,
    /// The value at risk's quantile in `(0, 1]`.
    pub alpha: f32,
    /// How many distinct states (`1..=S`; fewer are asked when fewer are askable).
    pub count: usize,
    /// States never asked (`--exclude-states`), besides the uninformative ones.
    pub excluded: &'a [usize],
    /// PAC-EIG's settings (read by `pac-eig` only).
    pub pac: &'a PacSettings,
    /// The pairs of each query: 1 for states, `H` for trajectories from the chosen start
    /// states (the scores are then the trajectories':
    /// [`active_irl_core::query::trajectory_scores`] over the posterior mean policy).
    pub horizon: usize,
}

/// A criterion's choice.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryResult {
    /// The criterion's score of every state (the larger, the more worth asking).
    pub scores: Vec<f32>,
    /// The states asked, distinct.
    pub states: Vec<usize>,
    /// How many states were never asked, and why.
    pub left_out: LeftOut,
    /// The learner's policy the criterion saw: the MAP's greedy policy (`--algorithm 2`) or
    /// the greedy policy of the posterior mean policy (`--algorithm 1`).
    pub learned_policy: Vec<u8>,
}

/// [`estimate_posterior`], then `request`'s criterion on the posterior: the scores of the
/// core's criterion, and the `count` states of largest score (ties to the lowest index, as
/// [`PosteriorResult::top_states`]) or, for `random` and `fresh`, the core's seeded draw
/// from `rng` after the estimate. For `var` the value losses are those of the learner's
/// policy: the MAP's, kept by the local sampler for each sample with its weight; with MCMC
/// the chain's samples are solved again once the posterior mean policy (and its greedy
/// policy) is known, each with an equal weight.
pub fn estimate_and_query(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &PosteriorSettings,
    rng: &mut Xoshiro256PlusPlus,
    request: QueryRequest<'_>,
) -> Result<(PosteriorResult, QueryResult), CliError> {
    let (result, query) = estimate(file, pairs, settings, rng, None, Some(request))?;
    match query {
        Some(query) => Ok((result, query)),
        None => Err(CliError::failure("query: no criterion was run")),
    }
}

fn estimate(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &PosteriorSettings,
    rng: &mut Xoshiro256PlusPlus,
    warm_theta: Option<&[f32]>,
    request: Option<QueryRequest<'_>>,
) -> Result<(PosteriorResult, Option<QueryResult>), CliError> {
    let options = settings.check()?;
    let inputs = ModelInputs::new(file, settings.model)?;
    let model = inputs.model()?;
    let mdp = file.mdp().context("mdp")?;
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, pairs).context("demo")?;
    let p = model.num_params();
    let reward_kind = model.kind();
    let reward_len = model.reward_len();
    let (lo, hi) = parse_bounds(&settings.bounds, p)?;
    let storage = PriorStorage::for_file(&settings.prior, &lo, &hi, file, &mdp)?;
    let prior = storage.prior()?;
    check_warm_start(warm_theta, p)?;
    let threads = Threads(settings.threads);
    let problem = host_problem(mdp, model, settings.eta, options)?.with_values_solver(&threads);
    let (inference, start) = inference_and_start(settings, (&lo, &hi), &prior, rng, warm_theta)?;
    check_count(request, s)?;

    let n = settings.samples;
    let local = settings.method == Method::Local;
    let mut kept = KeptSamples::new(request, local, (s, a, n, p));
    kept.keep_samples(settings.keep_samples, local, (n, p));
    let mut memory = StepMemory::new(s, a, p, settings.bins, reward_len);
    let mut buffers = memory
        .buffers_with(&start, &mut kept.map_policy, &mut kept.thetas)
        .context("--bins")?;
    buffers.log_weights = &mut kept.log_weights;
    buffers.value_losses = &mut kept.value_losses;
    buffers.sample_policies = &mut kept.sample_policies;
    let target = LogPosterior::new_checked(&problem, &prior, demo).context("demo")?;
    let what = if local { "local sampler" } else { "mcmc" };
    let estimate = posterior::estimate(
        target,
        &inference,
        Sampling::Full,
        &mut buffers,
        rng,
        &mut (),
    )
    .context(what)?;
    let last_theta = buffers.theta.to_vec();
    let means = SummaryMeans::of(&buffers.summary, s, a, reward_len)?;
    let mut query = [0; 1];
    top_states(&means.entropy, &mut query);
    let chosen = request
        .map(|r| {
            let asked = Asked {
                problem: &problem,
                buffers: &buffers,
                means: &means,
                pairs,
                local,
                num_params: p,
                samples: n,
            };
            asked.choose(r, rng)
        })
        .transpose()?;
    let mut result = means.into_result(
        settings,
        (s, a),
        reward_kind,
        query[0],
        last_theta,
        &estimate,
    );
    if settings.keep_samples {
        result.sample_thetas = buffers.thetas.to_vec();
        result.sample_weights = normalised_weights(&buffers.log_weights[..], n);
    }
    Ok((result, chosen))
}

/// The posterior step's settings and start: PolicyWalk's ([`walk_and_start`]), or the local
/// sampler's from the warm start or a seeded jitter around the box centre.
fn inference_and_start(
    settings: &PosteriorSettings,
    (lo, hi): (&[f32], &[f32]),
    prior: &impl Prior,
    rng: &mut Xoshiro256PlusPlus,
    warm_theta: Option<&[f32]>,
) -> Result<(Inference, Vec<f32>), CliError> {
    if settings.method == Method::Mcmc {
        return walk_and_start(settings, lo, hi, warm_theta);
    }
    let local = local_options(settings.proposal, settings.radius, lo, hi)?;
    let start = match warm_theta {
        Some(w) => w.to_vec(),
        None => jittered_start(prior, lo.len(), rng),
    };
    let inference = Inference::Local {
        map: map_options(settings.max_iterations),
        local,
        samples: settings.samples as u32,
    };
    Ok((inference, start))
}

/// Checks a query's `--count` against `S`.
fn check_count(request: Option<QueryRequest<'_>>, s: usize) -> Result<(), CliError> {
    match request {
        Some(r) if !(1..=s).contains(&r.count) => Err(CliError::input(format!(
            "--count: {} is not in 1..={s}",
            r.count
        ))),
        _ => Ok(()),
    }
}

/// What the value at risk needs: the learner's policy, and each sample's log weight and
/// value losses (the local sampler's, kept as it samples), or the chain's samples; all empty
/// for the other criteria.
struct KeptSamples {
    map_policy: Vec<u8>,
    log_weights: Vec<f32>,
    value_losses: Vec<f32>,
    thetas: Vec<f32>,
    sample_policies: Vec<f32>,
}

impl KeptSamples {
    /// For `N` samples of `P` parameters over `S` states and `A` actions, what the
    /// request's criterion reads (the value losses, the sample policies), from the local
    /// sampler (`local`) or the chain.
    fn new(
        request: Option<QueryRequest<'_>>,
        local: bool,
        (s, a, n, p): (usize, usize, usize, usize),
    ) -> Self {
        let var = request.is_some_and(|r| r.criterion.needs_losses());
        let policies = request.is_some_and(|r| r.criterion.needs_policies());
        KeptSamples {
            map_policy: vec![0u8; if var && local { s } else { 0 }],
            log_weights: vec![0.0f32; if var && local { n } else { 0 }],
            value_losses: vec![0.0f32; if var && local { n * s } else { 0 }],
            thetas: vec![0.0f32; if var && !local { n * p } else { 0 }],
            sample_policies: vec![0.0f32; if policies { n * s * a } else { 0 }],
        }
    }

    /// With `keep`, each sample's parameters and (the local sampler's) log weight too.
    fn keep_samples(&mut self, keep: bool, local: bool, (n, p): (usize, usize)) {
        if keep {
            self.thetas.resize(n * p, 0.0);
            if local {
                self.log_weights.resize(n, 0.0);
            }
        }
    }
}

/// The weights of `n` samples from their unnormalised log weights (equal weights when
/// there are none: PolicyWalk's samples).
fn normalised_weights(log_weights: &[f32], n: usize) -> Vec<f32> {
    if log_weights.len() != n || n == 0 {
        return vec![1.0 / n.max(1) as f32; n];
    }
    let top = log_weights
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max);
    let raw: Vec<f64> = log_weights
        .iter()
        .map(|&w| f64::from(w - top).exp())
        .collect();
    let total: f64 = raw.iter().sum();
    raw.iter().map(|&w| (w / total) as f32).collect()
}

/// Checks a warm start: `P` finite values.
fn check_warm_start(warm_theta: Option<&[f32]>, p: usize) -> Result<(), CliError> {
    let Some(w) = warm_theta else {
        return Ok(());
    };
    if w.len() != p {
        return Err(CliError::input(format!(
            "warm start: {} values, but the model has {p} parameters",
            w.len()
        )));
    }
    if let Some(at) = w.iter().position(|t| !t.is_finite()) {
        return Err(CliError::input(format!(
            "warm start[{at}]: not a finite number"
        )));
    }
    Ok(())
}

/// PolicyWalk's settings and start: the warm start or the box centre, snapped to the
/// `delta`-grid.
fn walk_and_start(
    settings: &PosteriorSettings,
    lo: &[f32],
    hi: &[f32],
    warm_theta: Option<&[f32]>,
) -> Result<(Inference, Vec<f32>), CliError> {
    let delta = match settings.delta {
        Some(d) => d,
        None => {
            let d = (hi[0] - lo[0]) / 20.0;
            if !(d.is_finite() && d > 0.0) {
                return Err(CliError::input(
                    "--delta: the default (HI - LO) / 20 of a flat box is 0; give --delta",
                ));
            }
            d
        }
    };
    let start: Vec<f32> = match warm_theta {
        Some(w) => w.to_vec(),
        None => lo.iter().zip(hi).map(|(l, h)| 0.5 * (l + h)).collect(),
    };
    let walk = WalkOptions {
        step: WalkStep::Uniform(delta),
        burn_in: settings.burn_in,
        thinning: settings.thinning,
    };
    let samples = settings.samples as u32;
    let inference = Inference::PolicyWalk { walk, samples };
    Ok((inference, snap_to_grid(&start, lo, hi, delta)))
}

/// The posterior summary's means: reward, policy, the policy's variance and `Hbar`.
struct SummaryMeans {
    mean_reward: Vec<f32>,
    mean_policy: Vec<f32>,
    policy_variance: Vec<f32>,
    entropy: Vec<f32>,
}

impl SummaryMeans {
    fn of(
        summary: &PosteriorSummary<'_>,
        s: usize,
        a: usize,
        reward_len: usize,
    ) -> Result<Self, CliError> {
        let mut means = SummaryMeans {
            mean_reward: vec![0.0f32; reward_len],
            mean_policy: vec![0.0f32; s * a],
            policy_variance: vec![0.0f32; s * a],
            entropy: vec![0.0f32; s],
        };
        let what = "posterior summary";
        summary.mean_reward(&mut means.mean_reward).context(what)?;
        summary.mean_policy(&mut means.mean_policy).context(what)?;
        summary
            .policy_variance(&mut means.policy_variance)
            .context(what)?;
        summary.mean_entropy(&mut means.entropy).context(what)?;
        Ok(means)
    }

    /// The result of a step of `settings.method` over `S` states and `A` actions.
    fn into_result(
        self,
        settings: &PosteriorSettings,
        (num_states, num_actions): (usize, usize),
        reward_kind: RewardKind,
        query: StateId,
        last_theta: Vec<f32>,
        estimate: &Estimate,
    ) -> PosteriorResult {
        PosteriorResult {
            method: settings.method,
            num_states,
            num_actions,
            reward_kind,
            mean_reward: self.mean_reward,
            mean_policy: self.mean_policy,
            policy_variance: self.policy_variance,
            entropy: self.entropy,
            query: query as usize,
            map_theta: (settings.method == Method::Local).then(|| last_theta.clone()),
            last_theta,
            samples: settings.samples,
            solves: estimate.cost.solves,
            acceptance: estimate.walk.map(|w| w.acceptance()),
            sample_thetas: Vec::new(),
            sample_weights: Vec::new(),
        }
    }
}

/// What a query criterion reads after the posterior step.
struct Asked<'a, 'b, M: RewardModel> {
    problem: &'a TabularLikelihood<'a, M>,
    buffers: &'a PosteriorBuffers<'b, WorkspaceMut<'b>>,
    means: &'a SummaryMeans,
    pairs: &'a [Pair],
    local: bool,
    num_params: usize,
    samples: usize,
}

impl<M: RewardModel> Asked<'_, '_, M> {
    /// The learner's policy: the MAP's greedy policy (Algorithm 2), the greedy policy of the
    /// posterior mean (Algorithm 1).
    fn learned_policy(&self) -> Result<Vec<u8>, CliError> {
        let (s, a) = (self.means.entropy.len(), self.problem.mdp().num_actions());
        let mut learned = vec![0u8; s];
        if self.local {
            let solution = &self.buffers.solution;
            learned.copy_from_slice(Likelihood::greedy_policy(self.problem, solution));
        } else {
            active_irl_core::solve::greedy_policy(&self.means.mean_policy, a, &mut learned)
                .context("posterior summary")?;
        }
        Ok(learned)
    }

    /// `request`'s criterion: its scores and its states.
    fn choose(
        &self,
        r: QueryRequest<'_>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<QueryResult, CliError> {
        let learned = self.learned_policy()?;
        let b = self.buffers;
        r.pac.check(self.means.entropy.len())?;
        let mut scratch = CriterionScratch::new(r.criterion, self.samples).with_pac(r.pac);
        let mut strategy = scratch.strategy(r.criterion, r.alpha)?;
        let name = r.criterion.as_str();
        let mut losses = self.value_losses(r.criterion, &learned)?;
        if strategy.reads_value_differences() && !losses.is_empty() {
            let mut values = vec![0.0f32; learned.len()];
            Likelihood::value_differences(self.problem, &learned, &mut losses, &mut values)
                .context(name)?;
        }
        let view = PosteriorView {
            summary: &b.summary,
            entropy: &self.means.entropy,
            mean_policy: &self.means.mean_policy,
            learned_policy: &learned,
            demonstration: self.pairs,
            // The weights the value at risk kept (the criteria read equal weights otherwise,
            // whether or not the caller keeps the samples).
            log_weights: if r.criterion.needs_losses() {
                &b.log_weights[..]
            } else {
                &[]
            },
            value_losses: &losses,
            sample_policies: &b.sample_policies[..],
        };
        let s = self.means.entropy.len();
        let mut scores = vec![0.0f32; s];
        strategy.scores(&view, &mut scores).context(name)?;
        let excluded = exclusion_mask(r.excluded, s)?;
        let problem = self.problem;
        let uninformative =
            |x| problem.num_uninformative_states() > 0 && problem.uninformative_state(x);
        let mut work = vec![0.0f32; if r.horizon > 1 { 2 * s } else { 0 }];
        let policy = &self.means.mean_policy;
        question_scores(problem, policy, r.horizon, &mut scores, &mut work).context("--horizon")?;
        let askable = |x| excluded.get(x) != Some(&true) && !uninformative(x);
        let mut picked = vec![0; r.count];
        let asked = match r.criterion {
            CriterionChoice::Random | CriterionChoice::Fresh => strategy
                .select_among(&scores, askable, &mut picked, rng)
                .context(name)?,
            _ => top_states_among(&scores, askable, &mut picked),
        };
        Ok(QueryResult {
            scores,
            states: picked[..asked].iter().map(|&x| x as usize).collect(),
            left_out: LeftOut::count(problem, &excluded),
            learned_policy: learned,
        })
    }
}

impl<M: RewardModel> Asked<'_, '_, M> {
    /// Each sample's one-step value losses of `learned` for a criterion that reads them (the
    /// local sampler's, kept as it sampled, or the chain's samples solved again); empty for
    /// the others.
    fn value_losses(
        &self,
        criterion: CriterionChoice,
        learned: &[u8],
    ) -> Result<Vec<f32>, CliError> {
        if !criterion.needs_losses() {
            return Ok(Vec::new());
        }
        if self.local {
            return Ok(self.buffers.value_losses.to_vec());
        }
        chain_value_losses(
            self.problem,
            &self.buffers.thetas[..],
            learned,
            self.num_params,
        )
    }
}

/// Each kept sample `theta` (rows of `P` in `thetas`) solved again: its value loss of
/// `policy`, `max_a Q(x, a) - Q(x, policy(x))`, row-major `N x S` (all 0 for a model without
/// `Q`).
fn chain_value_losses<M: RewardModel>(
    problem: &TabularLikelihood<'_, M>,
    thetas: &[f32],
    policy: &[u8],
    p: usize,
) -> Result<Vec<f32>, CliError> {
    let (s, a) = (problem.mdp().num_states(), problem.mdp().num_actions());
    let mut host = HostWorkspace::new(s, a);
    let mut ws = host.try_view().context("workspace")?;
    let mut losses = vec![0.0f32; (thetas.len() / p.max(1)) * s];
    for (theta, row) in thetas
        .chunks_exact(p.max(1))
        .zip(losses.chunks_exact_mut(s))
    {
        problem.solve(theta, &mut ws).context("var")?;
        if let Some(q) = Likelihood::q_values(problem, &ws) {
            for ((loss, &action), q_x) in row.iter_mut().zip(policy).zip(q.chunks_exact(a)) {
                let best = q_x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                *loss = best - q_x.get(action as usize).copied().unwrap_or(best);
            }
        }
    }
    Ok(losses)
}

/// The MAP options of the host: the core's defaults with `max_iterations` accepted steps.
pub fn map_options(max_iterations: u32) -> MapOptions {
    MapOptions {
        max_iterations: max_iterations.max(1),
        ..MapOptions::DEFAULT
    }
}

/// How a MAP ascent ended.
pub struct Ascent {
    /// Why it stopped.
    pub status: MapStatus,
    /// The log-likelihood at the MAP.
    pub log_likelihood: f32,
    /// Accepted gradient steps.
    pub iterations: u32,
    /// MDP solves spent.
    pub solves: u32,
    /// The reward at the MAP.
    pub reward: Vec<f32>,
    /// The greedy policy at the MAP.
    pub policy: Vec<u8>,
}

/// The MAP by gradient ascent from `theta` (updated in place) with the default options and
/// `max_iterations` steps, in cold workspaces.
pub fn ascend<M: RewardModel, P: Prior>(
    posterior: LogPosterior<'_, TabularLikelihood<'_, M>, P>,
    max_iterations: u32,
    theta: &mut [f32],
) -> Result<Ascent, CliError> {
    let p = theta.len();
    let problem = posterior.likelihood();
    let (s, a) = (problem.mdp().num_states(), problem.mdp().num_actions());
    let (mut host, mut spare) = (HostWorkspace::new(s, a), HostWorkspace::new(s, a));
    let (mut ws, mut spare) = (
        host.try_view().context("workspace")?,
        spare.try_view().context("workspace")?,
    );
    let options = map_options(max_iterations);
    let (mut grad, mut trial) = (vec![0.0; p], vec![0.0; p]);
    let mut pairs = vec![0.0; pairs_len(p, options.memory as usize)];
    let buffers = MapBuffers {
        solution: &mut ws,
        spare: &mut spare,
        theta,
        grad: &mut grad,
        trial: &mut trial,
        pairs: &mut pairs,
    };
    let mut state = MapState::new_checked(posterior, options, buffers).context("map")?;
    // No step at all with a limit of 0: the start, solved, is the answer.
    let status = if max_iterations == 0 {
        MapStatus::IterationLimit
    } else {
        state.run(&mut ()).context("map")?
    };
    let solution = state.solution();
    Ok(Ascent {
        status,
        log_likelihood: state.log_likelihood(),
        iterations: state.iterations(),
        solves: state.solves(),
        reward: Likelihood::reward(problem, solution).to_vec(),
        policy: solution.policy().to_vec(),
    })
}
