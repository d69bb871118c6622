//! Section 4.3, cost: on a 100-state grid-world with a general reward, the MDP solves and the
//! wall time of one Algorithm 1 posterior estimate (a PolicyWalk chain) against one
//! Algorithm 2 iteration (the gradient MAP from a cold start, then `N` local samples).
//!
//! The paper reports about 12,000 MCMC samples (one MDP solve each) against about 50 gradient
//! steps and 20 samples (70 solves). The chain's length is a setting, not a measurement: the
//! default runs 2,000 burn-in steps and 2,000 samples 5 steps apart, 12,000 steps, the paper's
//! count. What is measured is what each step and each iteration costs here.

use crate::solving::OptimalSolution;
use std::path::PathBuf;
use std::time::Instant;

use active_irl_core::active::{BoltzmannExpert, Expert};
use active_irl_core::map::MapIterate;
use active_irl_core::posterior::{self, Inference, Sampling, StepObserver};
use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox, WalkOptions, WalkStep};
use active_irl_core::worlds::World;
use active_irl_core::{
    BoxPrior, Demonstration, LogPosterior, MapOptions, Pair, Reward, RewardKind, Tabular,
    TabularLikelihood, random,
};
use clap::Args;
use plotters::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{Value, json};

use super::common::{
    GridMdp, at_least, create_out, files_in, plot_error, progress, random_queries, seconds,
    trial_seed, write_summary, write_svg,
};
use crate::errors::{CliError, Context};
use crate::flags::{check_eta, positive};
use crate::memory::StepMemory;
use crate::starting_points::{jittered_start, snap_to_grid};

/// Flags of `experiment cost`.
#[derive(Args, Debug, Clone)]
pub struct CostArgs {
    /// The grid side (10: the paper's 100 states).
    #[arg(long, default_value_t = 10)]
    pub size: usize,
    /// The run's seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Repetitions (different targets and demonstrations), run one after the other so the
    /// timings do not compete for the cores. Thirty: one MAP's solves vary from trial to trial
    /// by about 13, so the mean of three was decided by a single trial.
    #[arg(long, default_value_t = 30)]
    pub trials: usize,
    /// The demonstration size (distinct random states answered by the expert).
    #[arg(long, default_value_t = 20)]
    pub demo_size: usize,
    /// The slip probability.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.1)]
    pub slip: f32,
    /// The discount.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.95)]
    pub gamma: f32,
    /// The expert's and the learner's `eta`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 50.0)]
    pub eta: f32,
    /// Algorithm 1: PolicyWalk's grid step on the `[0, 1]` box.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.05)]
    pub delta: f32,
    /// Algorithm 1: burn-in steps.
    #[arg(long, default_value_t = 2000)]
    pub burn_in: u32,
    /// Algorithm 1: kept samples.
    #[arg(long, default_value_t = 2000)]
    pub mcmc_samples: usize,
    /// Algorithm 1: steps between kept samples.
    #[arg(long, default_value_t = 5)]
    pub thinning: u32,
    /// Algorithm 2: local samples `N`.
    #[arg(long, default_value_t = 20)]
    pub samples: usize,
    /// Algorithm 2: the ball radius (default `0.1 sqrt(S)`).
    #[arg(value_parser = crate::flags::f32_flag, long)]
    pub radius: Option<f32>,
    /// The output folder.
    #[arg(long, default_value = "results/cost")]
    pub out: PathBuf,
}

/// The resolved settings of `experiment cost`.
struct Settings<'a> {
    args: &'a CostArgs,
    /// The local sampler's ball radius.
    radius: f32,
}

impl<'a> Settings<'a> {
    /// Every flag check and default resolution of `experiment cost`.
    fn resolve(args: &'a CostArgs) -> Result<Self, CliError> {
        at_least("--size", args.size, 2)?;
        at_least("--trials", args.trials, 1)?;
        at_least("--demo-size", args.demo_size, 1)?;
        at_least("--mcmc-samples", args.mcmc_samples, 1)?;
        at_least("--samples", args.samples, 1)?;
        positive("--delta", args.delta)?;
        check_eta(args.eta)?;
        // The world is checked before the radius.
        let s = GridMdp::new(args.size, args.slip, args.gamma)?
            .grid
            .num_states();
        let radius = positive("--radius", args.radius.unwrap_or(0.1 * (s as f32).sqrt()))?;
        Ok(Settings { args, radius })
    }
}

/// The costs of one trial.
#[derive(Clone, Debug, Default)]
struct Costs {
    mcmc_steps: u32,
    mcmc_solves: u32,
    mcmc_full_solves: u32,
    mcmc_acceptance: f32,
    mcmc_seconds: f64,
    map_iterations: u32,
    map_solves: u32,
    map_status: &'static str,
    map_iterations_99: u32,
    map_solves_99: u32,
    map_log_likelihood: (f32, f32),
    local_solves: u32,
    alg2_seconds: f64,
}

/// The posterior of one trial: the tabular likelihood of its demonstration under the box
/// prior.
type TrialPosterior<'a> = LogPosterior<'a, TabularLikelihood<'a, Tabular>, BoxPrior<'a>>;

/// Trial `t`: a target reward, a demonstration of it, then one posterior estimate of each
/// algorithm.
fn trial(st: &Settings<'_>, grid: &GridMdp, t: u64) -> Result<Costs, CliError> {
    let args = st.args;
    let mdp = grid.mdp()?;
    let s = grid.grid.num_states();
    let mut setup = Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, t, 0));
    let target: Vec<f32> = (0..s).map(|_| random::uniform01(&mut setup)).collect();
    let states = random_queries(s, args.demo_size.min(s), &mut setup);
    let reward = Reward::state(&mdp, &target).context("target")?;
    let q = OptimalSolution::solve(&mdp, reward).context("target")?.q;
    let mut expert = BoltzmannExpert::new_checked(
        &q,
        4,
        args.eta,
        Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, t, 2)),
    )
    .context("expert")?;
    let mut pairs = Vec::new();
    for x in states {
        let action = expert.answer(x).context("expert")?;
        pairs.push(Pair { state: x, action });
    }
    let demo = Demonstration::new_checked(&mdp, &pairs).context("demo")?;
    let model = Tabular::new(RewardKind::State, s, 4);
    let problem = TabularLikelihood::new_checked(mdp, model, args.eta).context("problem")?;
    let prior = BoxPrior::uniform(0.0, 1.0).context("prior")?;
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).context("posterior")?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(args.seed, t, 1));
    let centre = jittered_start(&prior, s, &mut rng);
    let mut costs = Costs::default();
    algorithm1(st, posterior, &centre, &mut rng, &mut costs)?;
    algorithm2(st, posterior, &centre, &mut rng, &mut costs)?;
    Ok(costs)
}

/// Algorithm 1: one posterior estimate by PolicyWalk, from the centre on the walk's grid.
fn algorithm1(
    st: &Settings<'_>,
    posterior: TrialPosterior<'_>,
    centre: &[f32],
    rng: &mut Xoshiro256PlusPlus,
    costs: &mut Costs,
) -> Result<(), CliError> {
    let (args, s) = (st.args, centre.len());
    let (lo, hi) = (vec![0.0f32; s], vec![1.0f32; s]);
    let start = snap_to_grid(centre, &lo, &hi, args.delta);
    let mut memory = StepMemory::new(s, 4, s, 10, s);
    let mut buffers = memory.buffers(&start).context("buffers")?;
    let walk = WalkOptions {
        step: WalkStep::Uniform(args.delta),
        burn_in: args.burn_in,
        thinning: args.thinning.max(1),
    };
    let clock = Instant::now();
    let estimate = posterior::estimate_walk(
        posterior,
        walk,
        args.mcmc_samples as u32,
        &mut buffers,
        rng,
        &mut (),
    )
    .context("policywalk")?;
    costs.mcmc_seconds = seconds(clock);
    let report = estimate.walk.unwrap_or_default();
    costs.mcmc_steps = report.steps;
    costs.mcmc_solves = report.cost.solves;
    costs.mcmc_full_solves = report.full_solves;
    costs.mcmc_acceptance = report.acceptance();
    Ok(())
}

/// Algorithm 2: one iteration (the gradient MAP, then the local samples) from a cold start.
fn algorithm2(
    st: &Settings<'_>,
    posterior: TrialPosterior<'_>,
    centre: &[f32],
    rng: &mut Xoshiro256PlusPlus,
    costs: &mut Costs,
) -> Result<(), CliError> {
    let s = centre.len();
    let mut memory = StepMemory::new(s, 4, s, 10, s);
    let mut buffers = memory.buffers(centre).context("buffers")?;
    let inference = Inference::Local {
        map: MapOptions::DEFAULT,
        local: LocalOptions {
            radius: st.radius,
            proposal: LocalProposal::UniformBall,
            off_box: OffBox::Clamp,
        },
        samples: st.args.samples as u32,
    };
    let mut path = MapPath::default();
    let clock = Instant::now();
    let estimate = posterior::estimate(
        posterior,
        &inference,
        Sampling::Full,
        &mut buffers,
        rng,
        &mut path,
    )
    .context("algorithm 2")?;
    let mut hbar = vec![0.0f32; s];
    buffers.summary.mean_entropy(&mut hbar).context("entropy")?;
    costs.alg2_seconds = seconds(clock);
    let local = estimate.local.unwrap_or_default();
    costs.local_solves = local.cost.solves;
    costs.map_iterations = estimate.map_iterations;
    costs.map_solves = estimate.cost.solves - local.cost.solves;
    costs.map_status = estimate.map_status.map_or("none", |m| m.as_str());
    // The first step within 1% of the ascent's total gain in log-likelihood.
    let ll_end = estimate.log_likelihood;
    let near = path
        .steps
        .iter()
        .find(|&&(_, _, ll)| ll >= ll_end - 0.01 * (ll_end - path.start).abs())
        .map_or((0, 1), |&(i, sv, _)| (i, sv));
    costs.map_iterations_99 = near.0;
    costs.map_solves_99 = near.1;
    costs.map_log_likelihood = (path.start, ll_end);
    Ok(())
}

/// The MAP's path: the start's log-likelihood, then `(step, solves, log-likelihood)` after
/// each accepted step.
#[derive(Default)]
struct MapPath {
    start: f32,
    steps: Vec<(u32, u32, f32)>,
}

impl StepObserver for MapPath {
    fn map_start(&mut self, it: &MapIterate) {
        self.start = it.log_likelihood;
    }
    fn map_step(&mut self, it: &MapIterate) {
        self.steps
            .push((it.iteration, it.solves, it.log_likelihood));
    }
}

/// Runs `experiment cost`.
pub fn run(args: &CostArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let grid = GridMdp::new(args.size, args.slip, args.gamma)?;
    create_out(&args.out)?;
    let bar = progress(args.trials as u64, "cost trials");
    let mut all = Vec::new();
    for t in 0..args.trials as u64 {
        all.push(trial(&st, &grid, t)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    report(&st, grid.grid.num_states(), &all, start)
}

/// The means over the trials.
struct Means {
    mcmc_solves: f64,
    mcmc_full: f64,
    mcmc_s: f64,
    map_it: f64,
    map_solves: f64,
    local: f64,
    alg2_solves: f64,
    alg2_s: f64,
    it99: f64,
    solves99: f64,
}

impl Means {
    fn new(all: &[Costs]) -> Self {
        let n = all.len() as f64;
        let mean = |f: &dyn Fn(&Costs) -> f64| all.iter().map(f).sum::<f64>() / n;
        let map_solves = mean(&|c| c.map_solves as f64);
        let local = mean(&|c| c.local_solves as f64);
        Means {
            mcmc_solves: mean(&|c| c.mcmc_solves as f64),
            mcmc_full: mean(&|c| c.mcmc_full_solves as f64),
            mcmc_s: mean(&|c| c.mcmc_seconds),
            map_it: mean(&|c| c.map_iterations as f64),
            map_solves,
            local,
            alg2_solves: map_solves + local,
            alg2_s: mean(&|c| c.alg2_seconds),
            it99: mean(&|c| c.map_iterations_99 as f64),
            solves99: mean(&|c| c.map_solves_99 as f64),
        }
    }
}

/// One trial's entry of `summary.json`.
fn trial_json(c: &Costs) -> Value {
    json!({
        "mcmc_steps": c.mcmc_steps, "mcmc_solves": c.mcmc_solves,
        "mcmc_full_solves": c.mcmc_full_solves, "mcmc_acceptance": c.mcmc_acceptance,
        "mcmc_seconds": c.mcmc_seconds, "map_iterations": c.map_iterations,
        "map_solves": c.map_solves, "local_solves": c.local_solves,
        "map_status": c.map_status, "map_log_likelihood_start_end": [c.map_log_likelihood.0, c.map_log_likelihood.1],
        "map_iterations_to_99_percent": c.map_iterations_99, "map_solves_to_99_percent": c.map_solves_99,
        "algorithm2_seconds": c.alg2_seconds,
    })
}

/// Writes the figure and `summary.json`, and returns the printed summary.
fn report(st: &Settings<'_>, s: usize, all: &[Costs], start: Instant) -> Result<String, CliError> {
    let args = st.args;
    let m = Means::new(all);
    let statuses: Vec<&str> = all.iter().map(|c| c.map_status).collect();
    let figure = "cost.svg";
    draw(&args.out.join(figure), m.mcmc_solves, m.alg2_solves)
        .map_err(|e| plot_error(figure, e))?;
    let wall = seconds(start);
    let summary = summary(st, s, all, &m, &statuses, wall, figure);
    write_summary(&args.out, &summary)?;
    Ok(format!(
        "cost (section 4.3): {s} states, {} trial(s)\n\
         Algorithm 1 (PolicyWalk, {} steps): {:.0} solves ({:.0} with a policy improvement), {:.3} s (paper: about 12,000 solves)\n\
         Algorithm 2 (one iteration): {:.1} gradient steps, {:.1} MAP solves + {:.0} samples = {:.1} solves, {:.4} s (paper: about 50 + 20 = 70); MAP {statuses:?}, within 1% of its gain after {:.1} steps ({:.1} solves with the samples)\n\
         ratio: {:.0}x the solves, {:.0}x the time\n\
         {wall:.2} s; wrote {}\n",
        args.trials,
        all[0].mcmc_steps,
        m.mcmc_solves,
        m.mcmc_full,
        m.mcmc_s,
        m.map_it,
        m.map_solves,
        m.local,
        m.alg2_solves,
        m.alg2_s,
        m.it99,
        m.solves99 + m.local,
        m.mcmc_solves / m.alg2_solves,
        m.mcmc_s / m.alg2_s,
        files_in(&args.out, &[figure, "summary.json"])
    ))
}

/// `summary.json`.
fn summary(
    st: &Settings<'_>,
    s: usize,
    all: &[Costs],
    m: &Means,
    statuses: &[&str],
    wall: f64,
    figure: &str,
) -> Value {
    let args = st.args;
    let total_solves: u64 = all
        .iter()
        .map(|c| (c.mcmc_solves + c.map_solves + c.local_solves) as u64)
        .sum();
    json!({
        "experiment": "cost",
        "settings": {
            "size": args.size, "states": s, "trials": args.trials, "demo_size": args.demo_size,
            "slip": args.slip, "gamma": args.gamma, "eta": args.eta, "delta": args.delta,
            "burn_in": args.burn_in, "mcmc_samples": args.mcmc_samples,
            "thinning": args.thinning, "samples": args.samples, "radius": st.radius,
        },
        "seeds": {"run": args.seed, "trial_setup": (0..args.trials as u64).map(|t| trial_seed(args.seed, t, 0)).collect::<Vec<_>>()},
        "algorithm1": {
            "steps": all[0].mcmc_steps,
            "solves": m.mcmc_solves, "full_solves": m.mcmc_full, "seconds": m.mcmc_s,
            "note": "a solve is warm policy iteration from the current policy: one policy evaluation, plus policy improvements when the current policy stops being greedy (full_solves)",
        },
        "algorithm2": {
            "gradient_steps": m.map_it, "map_solves": m.map_solves, "local_solves": m.local,
            "solves": m.alg2_solves, "seconds": m.alg2_s,
            "map_status": statuses,
            "gradient_steps_to_99_percent": m.it99,
            "solves_to_99_percent": m.solves99 + m.local,
            "note": "the ascent stops on the MapOptions defaults (200 steps, step tolerance 1e-5, log-likelihood tolerance 1e-4); *_to_99_percent is where it first came within 1% of its total log-likelihood gain",
        },
        "solve_ratio": m.mcmc_solves / m.alg2_solves,
        "time_ratio": m.mcmc_s / m.alg2_s,
        "per_trial": all.iter().map(trial_json).collect::<Vec<_>>(),
        "paper": {"algorithm1_solves": 12000, "algorithm2_gradient_steps": 50, "algorithm2_samples": 20, "algorithm2_solves": 70},
        "mdp_solves": total_solves,
        "wall_seconds": wall,
        "files": [figure, "summary.json"],
    })
}

/// A bar chart of the solves (log scale) of both methods.
fn draw(path: &std::path::Path, alg1: f64, alg2: f64) -> Result<(), Box<dyn std::error::Error>> {
    write_svg(path, (560, 400), |root| {
        root.fill(&WHITE)?;
        let top = alg1.max(12000.0) * 2.0;
        let mut chart = ChartBuilder::on(&root)
            .caption("MDP solves per posterior estimate", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0f64..4.0f64, (1.0f64..top).log_scale())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("solves (log scale)")
            .draw()?;
        let bars = [
            (0.3, alg1, BLUE.mix(1.0), "Alg. 1 (ours)"),
            (1.1, 12000.0, BLUE.mix(0.4), "Alg. 1 (paper)"),
            (2.1, alg2, RED.mix(1.0), "Alg. 2 (ours)"),
            (2.9, 70.0, RED.mix(0.4), "Alg. 2 (paper)"),
        ];
        for (x, v, color, label) in bars {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x, 1.0), (x + 0.7, v.max(1.0))],
                color.filled(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{label}: {v:.0}"),
                (x, v.max(1.0) * 1.3),
                ("sans-serif", 12),
            )))?;
        }
        root.present()?;
        Ok(())
    })
}
