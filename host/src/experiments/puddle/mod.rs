//! Section 4.2: the puddle world, a continuous MDP solved by fitted Q-iteration, and
//! Algorithm 1 over the two Gaussian bumps' parameters (Figure 5).
//!
//! The world is the unit square; N/S/E/W move 0.05 (plus optional Gaussian noise), clamped to
//! the square. The reward is the core's [`GaussianBumps`] model,
//! `r(x) = r_goal exp(-|x - mu_goal|^2 / alpha) + r_puddle exp(-|x - mu_puddle|^2 / alpha)`,
//! with `theta = [mu_goal, mu_puddle, r_goal, r_puddle]` (six numbers).
//!
//! The solver (`fqi.rs`): fitted Q-iteration on one fixed batch of `--batch` transitions
//! (`batch / 4` uniformly drawn states, each with all four actions), by default with a
//! Gaussian-kernel averager of the batch's targets, which makes every sweep a contraction;
//! `--regressor rbf` fits RBF features by ridge least squares instead. Each solve is
//! warm-started from the chain's current weights.
//!
//! The likelihood and the entropy criterion live on a grid of candidate states (cell centres
//! of a `--grid x --grid` lattice): the approximate `Q` at those points gives the Boltzmann
//! policy of each sample (the core's [`BoltzmannPolicy`] and [`PosteriorSummary`]), the
//! demonstration and the queries are indices into that grid, and the expert is the core's
//! [`PolicyExpert`] with the greedy policy of the true reward's approximate `Q`.
//!
//! `chains::FittedQ` is this model as an implementation of the core's [`Likelihood`], so
//! the chains are the core's PolicyWalk (through its posterior step
//! `active_irl_core::posterior::estimate_walk`, with a step of a twentieth of each
//! parameter's box side); nothing of the walk is written here. The chains run in parallel,
//! each with its own seeded generator, start and memory, and their summaries are merged in
//! chain order.
//!
//! When one move is one cell of the lattice (`--grid 20`), `world::Reference` solves the
//! deterministic world exactly on the lattice: the report gives how often the fitted
//! Q-iteration's greedy policy of the target agrees with it, and which queries fall in the
//! cells whose answers locate the goal or the puddle.
//!
//! [`BoltzmannPolicy`]: active_irl_core::boltzmann::BoltzmannPolicy
//! [`PosteriorSummary`]: active_irl_core::summary::PosteriorSummary
//! [`Likelihood`]: active_irl_core::Likelihood

mod chains;
mod fqi;
mod report;
mod world;

use active_irl_core::StateId;
use std::path::PathBuf;
use std::time::Instant;

use active_irl_core::active::{Expert, PolicyExpert};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{Cost, GaussianBumps, Likelihood, Pair};
use clap::Args;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::common::{
    at_least, check_gamma, create_out, entropy_queries, progress, random_queries, trial_seed,
};
use crate::errors::{CliError, Context};
use crate::flags::{check_eta, positive};
use chains::{ChainMemory, ChainRun, ChainWalk, FittedQ, FqiSolution, run_chain};
pub use fqi::Regressor;
use fqi::{Fqi, FqiSpec};
use world::Reference;
pub use world::{HI, LO, STEP, TRUE_THETA};

/// Flags of `experiment puddle`.
#[derive(Args, Debug, Clone)]
pub struct PuddleArgs {
    /// The run's seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Iterations of Algorithm 1.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Posterior samples `N` per iteration (split among the chains).
    #[arg(long, default_value_t = 800)]
    pub samples: usize,
    /// Independent PolicyWalk-style chains run in parallel (each carries over).
    #[arg(long, default_value_t = 2)]
    pub chains: usize,
    /// Burn-in steps per chain and iteration.
    #[arg(long, default_value_t = 200)]
    pub burn_in: u32,
    /// Steps between kept samples.
    #[arg(long, default_value_t = 2)]
    pub thinning: u32,
    /// Queries per iteration.
    #[arg(long, default_value_t = 10)]
    pub queries_per_iter: usize,
    /// Size of the initial demonstration (random grid states); the default places both
    /// centres within about 0.07 of the target's after the first iteration, as the paper's
    /// Figure 5 shows its samples.
    #[arg(long, default_value_t = 30)]
    pub initial: usize,
    /// The transitions of the fitted Q-iteration batch (a multiple of 4).
    #[arg(long, default_value_t = 3200)]
    pub batch: usize,
    /// The fitted Q-iteration's regressor.
    #[arg(long, value_enum, default_value_t = Regressor::Kernel)]
    pub regressor: Regressor,
    /// The kernel regressor's bandwidth (the Gaussian's standard deviation).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.04)]
    pub bandwidth: f32,
    /// RBF centres per side (`--regressor rbf`).
    #[arg(long, default_value_t = 6)]
    pub rbf: usize,
    /// Candidate states per side (demonstration, likelihood and queries).
    #[arg(long, default_value_t = 20)]
    pub grid: usize,
    /// The standard deviation of the move noise (0: deterministic moves).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.01)]
    pub noise: f32,
    /// The bumps' fixed width `alpha`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.05)]
    pub alpha: f32,
    /// The discount.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.95)]
    pub gamma: f32,
    /// The learner's `eta`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 20.0)]
    pub eta: f32,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// The output folder.
    #[arg(long, default_value = "results/puddle")]
    pub out: PathBuf,
}

/// One iteration's record.
struct PuddleIteration {
    samples: Vec<[f32; 6]>,
    queries: Vec<StateId>,
    demo_before: Vec<Pair>,
    acceptance: f32,
    mean: [f64; 6],
    std: [f64; 6],
}

/// The resolved settings of `experiment puddle`: the flags, checked, and the candidate
/// states.
struct Settings<'a> {
    args: &'a PuddleArgs,
    /// The candidate states, `--grid` squared.
    states: usize,
}

impl<'a> Settings<'a> {
    /// Every flag check of `experiment puddle`.
    fn resolve(args: &'a PuddleArgs) -> Result<Self, CliError> {
        at_least("--iterations", args.iterations, 1)?;
        at_least("--chains", args.chains, 1)?;
        at_least("--samples", args.samples, args.chains)?;
        at_least("--queries-per-iter", args.queries_per_iter, 1)?;
        at_least("--initial", args.initial, 1)?;
        at_least("--batch", args.batch, 8)?;
        at_least("--rbf", args.rbf, 1)?;
        at_least("--grid", args.grid, 2)?;
        at_least("--bins", args.bins, 1)?;
        positive("--alpha", args.alpha)?;
        positive("--bandwidth", args.bandwidth)?;
        check_eta(args.eta)?;
        check_gamma(args.gamma)?;
        if !(args.noise.is_finite() && args.noise >= 0.0) {
            return Err(CliError::input("--noise: give a number >= 0"));
        }
        let s = args.grid * args.grid;
        if s > u16::MAX as usize || args.queries_per_iter > s || args.initial > s {
            return Err(CliError::input(
                "--grid, --queries-per-iter, --initial: too many states",
            ));
        }
        Ok(Settings { args, states: s })
    }

    /// What the batch and its regressor are built from.
    fn fqi_spec(&self) -> FqiSpec {
        let args = self.args;
        FqiSpec {
            regressor: args.regressor,
            batch: args.batch,
            bandwidth: args.bandwidth as f64,
            rbf: args.rbf,
            noise: args.noise,
            gamma: args.gamma as f64,
        }
    }
}

/// Runs `experiment puddle`.
pub fn run(args: &PuddleArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let s = st.states;
    create_out(&args.out)?;
    let positions = world::lattice(args.grid);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, 0, 0));
    let fqi = Fqi::new(&st.fqi_spec(), &positions, &mut rng);
    let model = GaussianBumps::new_checked(&fqi.origins, args.alpha).context("--alpha")?;
    let likelihood = FittedQ {
        fqi: &fqi,
        model,
        eta: args.eta,
        states: s,
    };
    // The expert: the greedy policy of the true reward's approximate Q on the grid.
    let mut truth = FqiSolution::new(fqi.rows(), s);
    let true_cost = likelihood
        .solve(&TRUE_THETA, &mut truth)
        .context("expert")?;
    let expert_policy = truth.policy.clone();
    let mut expert = PolicyExpert::new(&expert_policy);
    let mut demo: Vec<Pair> = Vec::new();
    for x in random_queries(s, args.initial, &mut rng) {
        let action = expert.answer(x).context("expert")?;
        demo.push(Pair { state: x, action });
    }
    let mut learning = Learning::new(&st, fqi.rows(), demo, expert, true_cost);
    let bar = progress(args.iterations as u64, "puddle iterations");
    let mut records = Vec::new();
    for _ in 0..args.iterations {
        records.push(learning.iteration(&st, &likelihood)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let reference = Reference::new(args.grid, args.alpha, args.gamma);
    report::report(
        &st,
        &report::Outcome {
            positions: &positions,
            expert: &expert_policy,
            records: &records,
            reference: reference.as_ref(),
            target_cost: true_cost,
            solves: learning.solves,
            sweeps: learning.sweeps,
        },
        start,
    )
}

/// Algorithm 1's state from iteration to iteration: the chains, the demonstration, the
/// expert, the query generator, the merged summary's memory and the solves so far.
struct Learning<'e> {
    chains: Vec<ChainMemory>,
    demo: Vec<Pair>,
    expert: PolicyExpert<'e>,
    query_rng: Xoshiro256PlusPlus,
    summary_buf: Vec<f32>,
    entropy: Vec<f32>,
    walk: ChainWalk,
    solves: u64,
    sweeps: u64,
}

impl<'e> Learning<'e> {
    /// The chains, each with its own seed and random start, solved cold; the solves of the
    /// expert's solution counted.
    fn new(
        st: &Settings<'_>,
        rows: usize,
        demo: Vec<Pair>,
        expert: PolicyExpert<'e>,
        true_cost: Cost,
    ) -> Self {
        let (args, s) = (st.args, st.states);
        let walk = ChainWalk {
            burn_in: args.burn_in,
            thinning: args.thinning,
            samples: args.samples / args.chains,
            bins: args.bins,
        };
        let chains = (0..args.chains)
            .map(|c| {
                let seed = trial_seed(args.seed, 1, c as u64);
                ChainMemory::new(seed, rows, s, walk.samples, args.bins)
            })
            .collect();
        Learning {
            chains,
            demo,
            expert,
            query_rng: Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, 2, 0)),
            summary_buf: vec![0.0f32; PosteriorSummary::required_len(s, 4, args.bins, 0)],
            entropy: vec![0.0f32; s],
            walk,
            solves: true_cost.solves as u64,
            sweeps: true_cost.value_sweeps,
        }
    }

    /// One iteration: the chains in parallel, their summaries merged in chain order, the
    /// queries of largest `Hbar` and the expert's answers.
    fn iteration(
        &mut self,
        st: &Settings<'_>,
        likelihood: &FittedQ<'_>,
    ) -> Result<PuddleIteration, CliError> {
        let (args, s) = (st.args, st.states);
        let (demo, walk) = (&self.demo, &self.walk);
        let runs: Vec<ChainRun> = self
            .chains
            .par_iter_mut()
            .map(|chain| run_chain(likelihood, chain, demo, walk))
            .collect::<Result<_, _>>()
            .context("policywalk")?;
        let mut summary = PosteriorSummary::new_checked(s, 4, args.bins, 0, &mut self.summary_buf)
            .context("summary")?;
        let mut samples = Vec::new();
        let (mut accepted, mut steps) = (0u32, 0u32);
        for r in &runs {
            summary.merge(&r.summary).context("summary")?;
            samples.extend_from_slice(&r.samples);
            self.solves += r.cost.solves as u64;
            self.sweeps += r.cost.value_sweeps;
            accepted += r.accepted;
            steps += r.steps;
        }
        summary.mean_entropy(&mut self.entropy).context("entropy")?;
        let queries = entropy_queries(&self.entropy, args.queries_per_iter, &mut self.query_rng);
        let demo_before = self.demo.clone();
        for &x in &queries {
            let action = self.expert.answer(x).context("expert")?;
            self.demo.push(Pair { state: x, action });
        }
        let (mean, std) = report::moments(&samples);
        Ok(PuddleIteration {
            samples,
            queries,
            demo_before,
            acceptance: accepted as f32 / steps.max(1) as f32,
            mean,
            std,
        })
    }
}
