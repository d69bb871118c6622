//! Section 4.2: the puddle world, a continuous MDP solved by fitted Q-iteration, and
//! Algorithm 1 over the two Gaussian bumps' parameters (Figure 5).
//!
//! The world is the unit square; N/S/E/W move 0.05 (plus optional Gaussian noise), clamped to
//! the square. The reward is the core's [`GaussianBumps`] model,
//! `r(x) = r_goal exp(-|x - mu_goal|^2 / alpha) + r_puddle exp(-|x - mu_puddle|^2 / alpha)`,
//! with `theta = [mu_goal, mu_puddle, r_goal, r_puddle]` (six numbers).
//!
//! The solver: fitted Q-iteration on one fixed batch of `--batch` transitions (`batch / 4`
//! uniformly drawn states, each with all four actions), with a linear regressor on Gaussian
//! radial basis features (a `--rbf x --rbf` grid plus a constant) fitted by ridge least
//! squares. Because the batch is fixed, the least-squares operator
//! `M = (Phi^T Phi + lambda I)^-1 Phi^T` is the same for every reward and every sweep: it is
//! factorised once, and a sweep is `W = M Y` and `Y = r + gamma max_b Phi'_a W_b`, a few small
//! matrix products. RBFs suit the smooth bump rewards and values, and the fixed linear
//! operator makes each solve cheap enough for MCMC. Each solve is warm-started from the
//! chain's current weights.
//!
//! The likelihood and the entropy criterion live on a grid of candidate states (cell centres
//! of a `--grid x --grid` lattice): the approximate `Q` at those points gives the Boltzmann
//! policy of each sample (the core's [`BoltzmannPolicy`] and [`PosteriorSummary`]), the
//! demonstration and the queries are indices into that grid, and the expert is the core's
//! [`PolicyExpert`] with the greedy policy of the true reward's approximate `Q`.
//!
//! [`FittedQ`] is this model as an implementation of the core's [`Likelihood`] trait, so the
//! chains are the core's PolicyWalk (through its posterior step
//! `active_irl_core::posterior::estimate_walk`, with a step of a twentieth of each
//! parameter's box side); nothing of the walk is written here. The chains run in parallel,
//! each with its own seeded generator and memory, and their summaries are merged in chain
//! order.

use std::path::{Path, PathBuf};
use std::time::Instant;

use active_irl_core::active::{Expert, PolicyExpert};
use active_irl_core::boltzmann::BoltzmannPolicy;
use active_irl_core::posterior::{self, PosteriorBuffers};
use active_irl_core::sampler::{WalkOptions, WalkStep};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoxPrior, Cost, Demonstration, Error as CoreError, Field, GaussianBumps, Likelihood,
    LogPosterior, Pair, RewardModel, random, solve,
};
use clap::Args;
use nalgebra::DMatrix;
use plotters::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde_json::{Value, json};

use super::common::{
    at_least, check_gamma, create_out, entropy_queries, files_in, plot_error, progress,
    random_queries, seconds, trial_seed, write_file, write_summary, write_svg,
};
use crate::errors::{CliError, Context};
use crate::flags::{check_eta, positive};

/// The true parameters: goal at (0.8, 0.8) worth 1, puddle at (0.45, 0.45) costing 1.
pub const TRUE_THETA: [f32; 6] = [0.8, 0.8, 0.45, 0.45, 1.0, -1.0];
/// The box prior: `mu` in the unit square, `r_goal in [0, 2]`, `r_puddle in [-2, 0]`.
pub const LO: [f32; 6] = [0.0, 0.0, 0.0, 0.0, 0.0, -2.0];
/// The upper corner of the box.
pub const HI: [f32; 6] = [1.0, 1.0, 1.0, 1.0, 2.0, 0.0];
/// The length of one move.
pub const STEP: f32 = 0.05;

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
    /// Size of the initial demonstration (random grid states).
    #[arg(long, default_value_t = 10)]
    pub initial: usize,
    /// The transitions of the fitted Q-iteration batch (a multiple of 4).
    #[arg(long, default_value_t = 3200)]
    pub batch: usize,
    /// RBF centres per side.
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
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.9)]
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

/// Gaussian RBF features plus a constant.
struct Features {
    centres: Vec<[f64; 2]>,
    width2: f64,
}

impl Features {
    fn new(per_side: usize) -> Self {
        let h = 1.0 / per_side as f64;
        let centres = (0..per_side * per_side)
            .map(|i| {
                [
                    (i % per_side) as f64 * h + 0.5 * h,
                    (i / per_side) as f64 * h + 0.5 * h,
                ]
            })
            .collect();
        Features {
            centres,
            width2: h * h,
        }
    }

    fn len(&self) -> usize {
        self.centres.len() + 1
    }

    fn matrix(&self, points: &[[f32; 2]]) -> DMatrix<f64> {
        DMatrix::from_fn(points.len(), self.len(), |i, j| {
            if j == self.centres.len() {
                1.0
            } else {
                let (dx, dy) = (
                    points[i][0] as f64 - self.centres[j][0],
                    points[i][1] as f64 - self.centres[j][1],
                );
                (-(dx * dx + dy * dy) / (2.0 * self.width2)).exp()
            }
        })
    }
}

/// One move from `p` with action `a` (N, S, E, W) and noise, clamped to the square.
fn step<R: rand_core::Rng + ?Sized>(p: [f32; 2], a: usize, noise: f32, rng: &mut R) -> [f32; 2] {
    let (dx, dy) = match a {
        0 => (0.0, STEP),
        1 => (0.0, -STEP),
        2 => (STEP, 0.0),
        _ => (-STEP, 0.0),
    };
    let nx = noise * random::standard_normal(rng);
    let ny = noise * random::standard_normal(rng);
    [
        (p[0] + dx + nx).clamp(0.0, 1.0),
        (p[1] + dy + ny).clamp(0.0, 1.0),
    ]
}

/// Fitted Q-iteration on a fixed batch with a linear RBF regressor.
struct Fqi {
    gamma: f64,
    /// The batch's origin states (shared by the four actions).
    origins: Vec<[f32; 2]>,
    /// `M = (Phi^T Phi + lambda I)^-1 Phi^T` (features x batch states).
    solve: DMatrix<f64>,
    /// Per action: the features of the next states of that action's transitions.
    next: Vec<DMatrix<f64>>,
    /// The features of the candidate grid states.
    grid: DMatrix<f64>,
    tolerance: f64,
    max_sweeps: usize,
}

impl Fqi {
    fn new(args: &PuddleArgs, positions: &[[f32; 2]], rng: &mut Xoshiro256PlusPlus) -> Self {
        let n = args.batch / 4;
        let features = Features::new(args.rbf);
        let origins: Vec<[f32; 2]> = (0..n)
            .map(|_| [random::uniform01(rng), random::uniform01(rng)])
            .collect();
        let next: Vec<DMatrix<f64>> = (0..4)
            .map(|a| {
                let pts: Vec<[f32; 2]> = origins
                    .iter()
                    .map(|&p| step(p, a, args.noise, rng))
                    .collect();
                features.matrix(&pts)
            })
            .collect();
        let phi = features.matrix(&origins);
        let k = features.len();
        let gram = phi.transpose() * &phi + DMatrix::<f64>::identity(k, k) * 1e-3;
        let solve = gram
            .cholesky()
            .map(|c| c.solve(&phi.transpose()))
            .unwrap_or_else(|| DMatrix::zeros(k, n));
        Fqi {
            gamma: args.gamma as f64,
            origins,
            solve,
            next,
            grid: features.matrix(positions),
            tolerance: 1e-4,
            max_sweeps: 1000,
        }
    }

    /// Solves for the weights (features x 4), warm-started from `w`; returns the sweeps.
    fn solve(&self, reward: &[f32], w: &mut DMatrix<f64>) -> usize {
        let n = self.origins.len();
        let mut y = DMatrix::<f64>::zeros(n, 4);
        let mut y_old = DMatrix::<f64>::from_element(n, 4, f64::INFINITY);
        for sweep in 1..=self.max_sweeps {
            for a in 0..4 {
                let q_next = &self.next[a] * &*w;
                for i in 0..n {
                    let best = (0..4).map(|b| q_next[(i, b)]).fold(f64::MIN, f64::max);
                    y[(i, a)] = reward[i] as f64 + self.gamma * best;
                }
            }
            *w = &self.solve * &y;
            let change = (&y - &y_old).amax();
            let scale = 1.0 + y.amax();
            if change <= self.tolerance * scale {
                return sweep;
            }
            std::mem::swap(&mut y, &mut y_old);
        }
        self.max_sweeps
    }

    /// `Q` at the candidate grid states (row-major `S x 4`, `f32`).
    fn grid_q(&self, w: &DMatrix<f64>) -> Vec<f32> {
        let q = &self.grid * w;
        let mut out = vec![0.0f32; q.nrows() * 4];
        for i in 0..q.nrows() {
            for a in 0..4 {
                out[i * 4 + a] = q[(i, a)] as f32;
            }
        }
        out
    }
}

/// One solution of the fitted-Q likelihood: the regressor's weights (features x 4), `Q` at
/// the candidate grid states (`S x 4`) and its greedy policy.
#[derive(Default)]
struct FqiSolution {
    w: DMatrix<f64>,
    q: Vec<f32>,
    policy: Vec<u8>,
}

impl FqiSolution {
    fn new(features: usize, states: usize) -> Self {
        FqiSolution {
            w: DMatrix::zeros(features, 4),
            q: vec![0.0; states * 4],
            policy: vec![0; states],
        }
    }
}

/// The puddle world's likelihood: fitted Q-iteration on the fixed batch for the reward of
/// the Gaussian bumps, and the Boltzmann expert on the candidate grid states. It implements
/// the core's [`Likelihood`], so the core's PolicyWalk runs on it unchanged.
struct FittedQ<'a> {
    fqi: &'a Fqi,
    model: GaussianBumps<'a>,
    eta: f32,
    states: usize,
}

impl Likelihood<FqiSolution> for FittedQ<'_> {
    fn num_params(&self) -> usize {
        6
    }

    fn num_states(&self) -> usize {
        self.states
    }

    fn num_actions(&self) -> usize {
        4
    }

    /// The summary keeps no reward (the bumps' parameters are kept as samples instead).
    fn reward_len(&self) -> usize {
        0
    }

    fn check_solution(&self, solution: &FqiSolution) -> Result<(), CoreError> {
        let rows = self.fqi.solve.nrows();
        for (field, expected, got) in [
            (Field::Values, rows * 4, solution.w.len()),
            (Field::Q, self.states * 4, solution.q.len()),
            (Field::Policy, self.states, solution.policy.len()),
        ] {
            if expected != got {
                return Err(CoreError::Shape {
                    field,
                    expected,
                    got,
                });
            }
        }
        Ok(())
    }

    /// Fitted Q-iteration warm-started from the solution's weights.
    fn solve(&self, theta: &[f32], solution: &mut FqiSolution) -> Result<Cost, CoreError> {
        self.check_solution(solution)?;
        if theta.len() != 6 {
            return Err(CoreError::Shape {
                field: Field::Theta,
                expected: 6,
                got: theta.len(),
            });
        }
        if let Some(at) = theta.iter().position(|t| !t.is_finite()) {
            return Err(CoreError::NotFinite {
                field: Field::Theta,
                at,
            });
        }
        let mut r = vec![0.0f32; self.fqi.origins.len()];
        self.model.reward(theta, &mut r);
        let sweeps = self.fqi.solve(&r, &mut solution.w);
        solution.q = self.fqi.grid_q(&solution.w);
        solve::greedy_policy(&solution.q, 4, &mut solution.policy)?;
        Ok(Cost {
            iteration_limits: u32::from(sweeps >= self.fqi.max_sweeps),
            ..Cost::value_iteration(sweeps as u32)
        })
    }

    /// From the weights of `near` (the chain's current state).
    fn solve_near(
        &self,
        theta: &[f32],
        near: &FqiSolution,
        solution: &mut FqiSolution,
    ) -> Result<Cost, CoreError> {
        self.check_solution(near)?;
        self.check_solution(solution)?;
        solution.w.copy_from(&near.w);
        self.solve(theta, solution)
    }

    fn log_likelihood(
        &self,
        solution: &FqiSolution,
        demo: &Demonstration<'_>,
    ) -> Result<f32, CoreError> {
        BoltzmannPolicy::new_checked(&solution.q, 4, self.eta)?.log_likelihood(demo)
    }

    fn write_policy(&self, solution: &FqiSolution, out: &mut [f32]) -> Result<(), CoreError> {
        BoltzmannPolicy::new_checked(&solution.q, 4, self.eta)?.write_probs(out)
    }

    fn reward<'s>(&self, _solution: &'s FqiSolution) -> &'s [f32] {
        &[]
    }

    fn greedy_policy<'s>(&self, solution: &'s FqiSolution) -> &'s [u8] {
        &solution.policy
    }
}

/// One chain's memory, kept from iteration to iteration (its state and warm starts).
struct ChainMemory {
    current: FqiSolution,
    proposal: FqiSolution,
    theta: [f32; 6],
    proposal_theta: [f32; 6],
    summary: Vec<f32>,
    thetas: Vec<f32>,
    rng: Xoshiro256PlusPlus,
}

/// What one chain gives back from one iteration.
struct ChainRun<'c> {
    summary: PosteriorSummary<'c>,
    samples: Vec<[f32; 6]>,
    cost: Cost,
    accepted: u32,
    steps: u32,
}

/// Runs one chain for one iteration with the core's posterior step (PolicyWalk with a step
/// of a twentieth of each parameter's box side): burn-in, then `samples` samples
/// `thinning` apart.
fn run_chain<'c>(
    likelihood: &FittedQ<'_>,
    chain: &'c mut ChainMemory,
    demo: &[Pair],
    args: &PuddleArgs,
    samples: usize,
) -> Result<ChainRun<'c>, CoreError> {
    let prior = BoxPrior::per_parameter(&LO, &HI)?;
    let demo = Demonstration::with_dims(likelihood.states, 4, demo)?;
    let posterior = LogPosterior::new_checked(likelihood, &prior, demo)?;
    let walk = WalkOptions {
        step: WalkStep::BoxFraction(1.0 / 20.0),
        burn_in: args.burn_in,
        thinning: args.thinning.max(1),
    };
    let summary =
        PosteriorSummary::new_checked(likelihood.states, 4, args.bins, 0, &mut chain.summary)?;
    let mut buffers = PosteriorBuffers::new(
        std::mem::take(&mut chain.current),
        std::mem::take(&mut chain.proposal),
        &mut chain.theta,
        &mut chain.proposal_theta,
        summary,
    )
    .with_thetas(&mut chain.thetas);
    let estimate = posterior::estimate_walk(
        posterior,
        walk,
        samples as u32,
        &mut buffers,
        &mut chain.rng,
        &mut (),
    );
    chain.current = buffers.solution;
    chain.proposal = buffers.proposal;
    let estimate = estimate?;
    let report = estimate.walk.unwrap_or_default();
    let thetas: &[f32] = buffers.thetas;
    Ok(ChainRun {
        summary: buffers.summary,
        samples: thetas
            .chunks_exact(6)
            .map(|t| core::array::from_fn(|i| t[i]))
            .collect(),
        cost: estimate.cost,
        accepted: report.accepted,
        steps: report.steps,
    })
}

/// One iteration's record.
struct PuddleIteration {
    samples: Vec<[f32; 6]>,
    queries: Vec<u16>,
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

    /// The candidate states: the cell centres of the `--grid x --grid` lattice.
    fn positions(&self) -> Vec<[f32; 2]> {
        let grid = self.args.grid;
        let h = 1.0 / grid as f32;
        (0..self.states)
            .map(|i| [((i % grid) as f32 + 0.5) * h, ((i / grid) as f32 + 0.5) * h])
            .collect()
    }
}

/// Runs `experiment puddle`.
pub fn run(args: &PuddleArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let s = st.states;
    create_out(&args.out)?;
    let positions = st.positions();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, 0, 0));
    let fqi = Fqi::new(args, &positions, &mut rng);
    let model = GaussianBumps::new_checked(&fqi.origins, args.alpha).context("--alpha")?;
    let likelihood = FittedQ {
        fqi: &fqi,
        model,
        eta: args.eta,
        states: s,
    };
    // The expert: the greedy policy of the true reward's approximate Q on the grid.
    let mut truth = FqiSolution::new(fqi.solve.nrows(), s);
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
    let mut learning = Learning::new(&st, fqi.solve.nrows(), demo, expert, true_cost);
    let bar = progress(args.iterations as u64, "puddle iterations");
    let mut records = Vec::new();
    for _ in 0..args.iterations {
        records.push(learning.iteration(&st, &likelihood)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let totals = (learning.solves, learning.sweeps);
    report(&st, &positions, &expert_policy, &records, totals, start)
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
    per_chain: usize,
    solves: u64,
    sweeps: u64,
}

impl<'e> Learning<'e> {
    /// Chains at the box centre, solved cold, each with its own seed; the solves of the
    /// expert's solution counted.
    fn new(
        st: &Settings<'_>,
        features: usize,
        demo: Vec<Pair>,
        expert: PolicyExpert<'e>,
        true_cost: Cost,
    ) -> Self {
        let (args, s) = (st.args, st.states);
        let centre: [f32; 6] = core::array::from_fn(|i| 0.5 * (LO[i] + HI[i]));
        let per_chain = args.samples / args.chains;
        let summary_len = PosteriorSummary::required_len(s, 4, args.bins, 0);
        let chains = (0..args.chains)
            .map(|c| ChainMemory {
                current: FqiSolution::new(features, s),
                proposal: FqiSolution::new(features, s),
                theta: centre,
                proposal_theta: centre,
                summary: vec![0.0; summary_len],
                thetas: vec![0.0; per_chain * 6],
                rng: Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, 1, c as u64)),
            })
            .collect();
        Learning {
            chains,
            demo,
            expert,
            query_rng: Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, 2, 0)),
            summary_buf: vec![0.0f32; summary_len],
            entropy: vec![0.0f32; s],
            per_chain,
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
        let (demo, per_chain) = (&self.demo, self.per_chain);
        let runs: Vec<ChainRun> = self
            .chains
            .par_iter_mut()
            .map(|chain| run_chain(likelihood, chain, demo, args, per_chain))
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
        let (mean, std) = moments(&samples);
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

/// The mean and the standard deviation of each parameter over the samples.
fn moments(samples: &[[f32; 6]]) -> ([f64; 6], [f64; 6]) {
    let n = samples.len() as f64;
    let mean: [f64; 6] =
        core::array::from_fn(|i| samples.iter().map(|t| t[i] as f64).sum::<f64>() / n);
    let std: [f64; 6] = core::array::from_fn(|i| {
        (samples
            .iter()
            .map(|t| (t[i] as f64 - mean[i]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    });
    (mean, std)
}

/// `samples.csv`: every iteration's samples.
fn samples_csv(records: &[PuddleIteration]) -> String {
    let mut csv = String::from(
        "iteration,sample,mu_goal_x,mu_goal_y,mu_puddle_x,mu_puddle_y,r_goal,r_puddle\n",
    );
    for (i, rec) in records.iter().enumerate() {
        for (j, t) in rec.samples.iter().enumerate() {
            csv.push_str(&format!(
                "{},{j},{},{},{},{},{},{}\n",
                i + 1,
                t[0],
                t[1],
                t[2],
                t[3],
                t[4],
                t[5]
            ));
        }
    }
    csv
}

/// `queries.csv`: every iteration's queries, where they are and the expert's answers.
fn queries_csv(records: &[PuddleIteration], positions: &[[f32; 2]], expert: &[u8]) -> String {
    let mut qcsv = String::from("iteration,state,x,y,action\n");
    for (i, rec) in records.iter().enumerate() {
        for &x in &rec.queries {
            let p = positions[x as usize];
            qcsv.push_str(&format!(
                "{},{x},{:.4},{:.4},{}\n",
                i + 1,
                p[0],
                p[1],
                ["N", "S", "E", "W"][expert[x as usize] as usize]
            ));
        }
    }
    qcsv
}

/// The distance of the mean centre at `a` (0: the goal, 2: the puddle) from the true one.
fn centre_error(m: &[f64; 6], a: usize) -> f64 {
    ((m[a] - TRUE_THETA[a] as f64).powi(2) + (m[a + 1] - TRUE_THETA[a + 1] as f64).powi(2)).sqrt()
}

/// The files of a run.
const FILES: [&str; 4] = ["samples.csv", "queries.csv", FIGURE, "summary.json"];

/// The figure's file.
const FIGURE: &str = "figure5.svg";

/// Writes `samples.csv`, `queries.csv`, the figure and `summary.json`, and returns the
/// printed summary.
fn report(
    st: &Settings<'_>,
    positions: &[[f32; 2]],
    expert: &[u8],
    records: &[PuddleIteration],
    (solves, sweeps): (u64, u64),
    start: Instant,
) -> Result<String, CliError> {
    let args = st.args;
    write_file(&args.out, "samples.csv", &samples_csv(records))?;
    write_file(
        &args.out,
        "queries.csv",
        &queries_csv(records, positions, expert),
    )?;
    draw(&args.out.join(FIGURE), records, positions).map_err(|e| plot_error(FIGURE, e))?;
    let wall = seconds(start);
    write_summary(&args.out, &summary(st, records, (solves, sweeps), wall))?;
    let mut text = format!(
        "puddle world (section 4.2): fitted Q-iteration on {} transitions, {} RBFs; Algorithm 1 with N = {}, {} queries per iteration\n",
        args.batch,
        args.rbf * args.rbf + 1,
        args.samples,
        args.queries_per_iter
    );
    for (i, r) in records.iter().enumerate() {
        text.push_str(&format!(
            "iteration {}: mean mu_goal ({:.2}, {:.2}) [true (0.80, 0.80)], mu_puddle ({:.2}, {:.2}) [true (0.45, 0.45)], r_goal {:.2}, r_puddle {:.2}; acceptance {:.2}\n",
            i + 1,
            r.mean[0],
            r.mean[1],
            r.mean[2],
            r.mean[3],
            r.mean[4],
            r.mean[5],
            r.acceptance
        ));
    }
    text.push_str(&format!(
        "{solves} FQI solves ({sweeps} sweeps), {wall:.2} s; wrote {}\n",
        files_in(&args.out, &FILES)
    ));
    Ok(text)
}

/// `summary.json`.
fn summary(
    st: &Settings<'_>,
    records: &[PuddleIteration],
    (solves, sweeps): (u64, u64),
    wall: f64,
) -> Value {
    let args = st.args;
    let iterations: Vec<_> = records
        .iter()
        .enumerate()
        .map(|(i, r)| {
            json!({
                "iteration": i + 1,
                "demo_size": r.demo_before.len(),
                "posterior_mean": r.mean,
                "posterior_std": r.std,
                "goal_centre_error": centre_error(&r.mean, 0),
                "puddle_centre_error": centre_error(&r.mean, 2),
                "acceptance": r.acceptance,
                "queries": r.queries,
            })
        })
        .collect();
    let last = &records[records.len() - 1];
    json!({
        "experiment": "puddle",
        "settings": {
            "iterations": args.iterations, "samples": args.samples, "chains": args.chains,
            "burn_in": args.burn_in, "thinning": args.thinning,
            "queries_per_iter": args.queries_per_iter, "initial": args.initial,
            "batch": args.batch, "rbf": args.rbf, "grid": args.grid, "noise": args.noise,
            "alpha": args.alpha, "gamma": args.gamma, "eta": args.eta, "bins": args.bins,
            "true_theta": TRUE_THETA, "box_lo": LO, "box_hi": HI, "step": STEP,
            "regressor": "Gaussian RBFs on a rbf x rbf grid (width = spacing) plus a constant, ridge least squares (lambda 1e-3), one weight vector per action",
        },
        "seeds": {"run": args.seed, "batch_and_demo": trial_seed(args.seed, 0, 0),
                  "chains": (0..args.chains).map(|c| trial_seed(args.seed, 1, c as u64)).collect::<Vec<_>>(),
                  "queries": trial_seed(args.seed, 2, 0)},
        "iterations": iterations,
        "final_goal_centre_error": centre_error(&last.mean, 0),
        "final_puddle_centre_error": centre_error(&last.mean, 2),
        "paper": {"claim": "after the first iteration the samples already spread around the true parameters; queries go around the goal and the puddle"},
        "mdp_solves": solves,
        "fqi_sweeps": sweeps,
        "wall_seconds": wall,
        "files": FILES,
    })
}

/// Figure 5: for the first and the last iteration, the posterior samples of both centres
/// against the targets, the demonstration and the queried states.
fn draw(
    path: &Path,
    records: &[PuddleIteration],
    positions: &[[f32; 2]],
) -> Result<(), Box<dyn std::error::Error>> {
    let shown: Vec<usize> = if records.len() > 1 {
        vec![0, records.len() - 1]
    } else {
        vec![0]
    };
    write_svg(path, (480 * shown.len() as u32, 500), |root| {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, shown.len()));
        for (panel, &i) in panels.iter().zip(&shown) {
            let rec = &records[i];
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("iteration {}", i + 1), ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(36)
                .build_cartesian_2d(0.0f32..1.0f32, 0.0f32..1.0f32)?;
            chart.configure_mesh().x_desc("x").y_desc("y").draw()?;
            chart
                .draw_series(
                    rec.samples
                        .iter()
                        .map(|t| Circle::new((t[0], t[1]), 2, BLUE.mix(0.3).filled())),
                )?
                .label("mu_goal samples")
                .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
            chart
                .draw_series(
                    rec.samples
                        .iter()
                        .map(|t| Circle::new((t[2], t[3]), 2, RED.mix(0.3).filled())),
                )?
                .label("mu_puddle samples")
                .legend(|(x, y)| Circle::new((x + 8, y), 3, RED.filled()));
            chart
                .draw_series(rec.demo_before.iter().map(|p| {
                    let q = positions[p.state as usize];
                    TriangleMarker::new((q[0], q[1]), 5, BLACK.mix(0.5).filled())
                }))?
                .label("demonstration")
                .legend(|(x, y)| TriangleMarker::new((x + 8, y), 5, BLACK.mix(0.5).filled()));
            chart
                .draw_series(rec.queries.iter().map(|&x| {
                    let q = positions[x as usize];
                    Cross::new((q[0], q[1]), 6, GREEN.stroke_width(2))
                }))?
                .label("queries")
                .legend(|(x, y)| Cross::new((x + 8, y), 5, GREEN.stroke_width(2)));
            chart
                .draw_series(
                    [
                        (TRUE_THETA[0], TRUE_THETA[1], BLUE),
                        (TRUE_THETA[2], TRUE_THETA[3], RED),
                    ]
                    .map(|(x, y, c)| Circle::new((x, y), 8, c.stroke_width(3))),
                )?
                .label("targets")
                .legend(|(x, y)| Circle::new((x + 8, y), 5, BLACK.stroke_width(2)));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
        Ok(())
    })
}
