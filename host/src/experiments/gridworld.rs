//! Section 4.3: random grid-worlds, Algorithm 2 against random queries (Figure 6).
//!
//! `--reward goal`: the reward is `delta_{x*}` for one random goal cell per trial. The goal is
//! a discrete parameter and the dynamics are fixed, so every cell's `Q*` is solved once per
//! grid (S solves in all) and the log-likelihood of each candidate goal is kept up to date
//! pair by pair. The MAP is the most likely cell (ties to the lowest index); the local sampler
//! draws `N` cells uniformly within Chebyshev distance `--neighbourhood` of the MAP cell and
//! weights them by their likelihood (self-normalised: the proposal is uniform).
//!
//! `--reward general`: `r in [0, 1]^S` with a uniform prior on the box (or `--prior gmrf` /
//! `gaussian` inside it, [`crate::priors`]); the learner of [`crate::learner`] over the
//! grid's file with the tabular model, the projected gradient MAP and the local sampler in
//! reward space (a uniform ball of radius `--radius`, clamped into the box).
//!
//! Both strategies use the same learner and, per trial, the same target and initial
//! demonstration; only the queries differ. The error at each demonstration size is the policy
//! error (FORMATS.md) of the MAP reward's greedy policy against the target's `Q*`.

use crate::solving::OptimalSolution;
use active_irl_core::StateId;
use std::path::{Path, PathBuf};
use std::time::Instant;

use active_irl_core::active::{BoltzmannExpert, Expert};
use active_irl_core::boltzmann::BoltzmannPolicy;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::worlds::World;
use active_irl_core::{Pair, Reward, random, solve};
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde_json::{Value, json};

use super::common::{
    DefaultTrials, GridFlags, GridMdp, TrialFlags, at_least, check_demo_sizes, check_gamma,
    create_out, entropy_queries_among, files_in, mean_and_stderr, plot_error, progress,
    random_queries, random_queries_among, seconds, trial_seed, unit_box_grid_prior, write_file,
    write_summary, write_svg,
};
use crate::criteria::{CriterionArgs, CriterionChoice, PacSettings, check_alpha, experiment_mask};
use crate::errors::{CliError, Context};
use crate::flags::{check_eta, check_eta_flag, positive};
use crate::io::MdpFile;
use crate::learner::{Algorithm, Learner, LearnerError, LearnerSettings};
use crate::metrics::ValueDifference;
use crate::model::ModelChoice;
use crate::priors::{PriorArgs, PriorSpec};
use crate::sampling::ProposalChoice;

/// The two reward families of section 4.3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GridReward {
    /// One goal cell: `r = delta_{x*}` (a parameterised reward).
    Goal,
    /// A general reward `r in [0, 1]^S`.
    General,
}

/// The default count of trials of `experiment gridworld`.
#[derive(Clone, Copy, Debug)]
pub struct GridworldTrials;

impl DefaultTrials for GridworldTrials {
    const TRIALS: &'static str = "50";
}

/// Flags of `experiment gridworld`.
#[derive(Args, Debug, Clone)]
pub struct GridworldArgs {
    /// The reward family.
    #[arg(long, value_enum, default_value_t = GridReward::Goal)]
    pub reward: GridReward,
    /// The prior of the general reward (the goal reward's is uniform over the cells).
    #[command(flatten)]
    pub prior: PriorArgs,
    /// The criterion of the active arm (`active` in the outputs) for the general reward:
    /// `entropy` (the paper's), `information-gain`, `var`, `variance`, `random` or `fresh`;
    /// the goal reward's loop is the paper's entropy.
    #[arg(long, value_enum, default_value_t = CriterionChoice::Entropy)]
    pub strategy: CriterionChoice,
    /// The criterion's parameters.
    #[command(flatten)]
    pub criterion: CriterionArgs,
    /// The grid side (default: 15 for goal, 10 for general).
    #[arg(long)]
    pub size: Option<usize>,
    /// Posterior samples `N` per iteration (default: 15 for goal, 40 for general).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Queries per iteration (default: 10 for goal, 2 for general).
    #[arg(long)]
    pub queries_per_iter: Option<usize>,
    /// The trials and the run's seed.
    #[command(flatten)]
    pub run: TrialFlags<GridworldTrials>,
    /// The grid-world's slip and discount.
    #[command(flatten)]
    pub grid: GridFlags,
    /// The learner's `eta` (and the simulated expert's, unless `--expert-eta`).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 50.0)]
    pub eta: f32,
    /// The simulated expert's Boltzmann `eta` (default: `--eta`).
    #[arg(value_parser = crate::flags::f32_flag, long)]
    pub expert_eta: Option<f32>,
    /// Size of the initial demonstration (distinct random states).
    #[arg(long, default_value_t = 10)]
    pub initial: usize,
    /// The largest demonstration size (initial pairs plus answers).
    #[arg(long, default_value_t = 100)]
    pub max_pairs: usize,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// Goal reward: the local sampler's Chebyshev radius around the MAP cell.
    #[arg(long, default_value_t = 2)]
    pub neighbourhood: usize,
    /// General reward: the local sampler's ball radius (default `0.1 sqrt(S)`, so that each
    /// coordinate moves about a tenth of the box side).
    #[arg(value_parser = crate::flags::f32_flag, long)]
    pub radius: Option<f32>,
    /// The mean policy error whose demonstration size the summary compares.
    #[arg(long, default_value_t = 0.02)]
    pub threshold: f64,
    /// The output folder (default: results/gridworld-goal or results/gridworld-general).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The resolved settings.
#[derive(Clone, Debug)]
struct Settings {
    reward: GridReward,
    prior: PriorSpec,
    strategy: CriterionChoice,
    alpha: f32,
    pac: PacSettings,
    size: usize,
    samples: usize,
    queries: usize,
    trials: usize,
    seed: u64,
    slip: f32,
    gamma: f32,
    eta: f32,
    expert_eta: f32,
    initial: usize,
    max_pairs: usize,
    bins: usize,
    neighbourhood: usize,
    radius: f32,
    threshold: f64,
    out: PathBuf,
    excluded: Vec<bool>,
}

impl Settings {
    fn resolve(a: &GridworldArgs) -> Result<Self, CliError> {
        let goal = a.reward == GridReward::Goal;
        let size = a.size.unwrap_or(if goal { 15 } else { 10 });
        let s = size * size;
        let prior = a.prior.spec()?;
        if goal && prior != PriorSpec::Box {
            return Err(CliError::input(
                "--prior: the goal reward's prior is uniform over the cells; --prior is for --reward general",
            ));
        }
        if goal && a.strategy != CriterionChoice::Entropy {
            return Err(CliError::input(
                "--strategy: the goal reward's loop is the paper's entropy; --strategy is for --reward general",
            ));
        }
        let mut settings = Settings {
            reward: a.reward,
            prior,
            strategy: a.strategy,
            alpha: check_alpha(a.criterion.alpha)?,
            pac: a.criterion.pac(),
            size,
            samples: a.samples.unwrap_or(if goal { 15 } else { 40 }),
            queries: a.queries_per_iter.unwrap_or(if goal { 10 } else { 2 }),
            trials: a.run.trials,
            seed: a.run.seed,
            slip: a.grid.slip,
            gamma: a.grid.gamma,
            eta: a.eta,
            expert_eta: a.expert_eta.unwrap_or(a.eta),
            initial: a.initial,
            max_pairs: a.max_pairs,
            bins: a.bins,
            neighbourhood: a.neighbourhood,
            radius: a.radius.unwrap_or(0.1 * (s as f32).sqrt()),
            threshold: a.threshold,
            out: a.out.clone().unwrap_or_else(|| {
                PathBuf::from(if goal {
                    "results/gridworld-goal"
                } else {
                    "results/gridworld-general"
                })
            }),
            excluded: Vec::new(),
        };
        at_least("--size", size, 2)?;
        at_least("--trials", settings.trials, 1)?;
        at_least("--samples", settings.samples, 1)?;
        at_least("--queries-per-iter", settings.queries, 1)?;
        at_least("--initial", settings.initial, 1)?;
        at_least("--bins", settings.bins, 1)?;
        check_demo_sizes(s, settings.queries, settings.initial, settings.max_pairs)?;
        settings.excluded = experiment_mask(&a.criterion.exclude_states, s, settings.queries)?;
        check_eta(settings.eta)?;
        check_eta_flag("--expert-eta", settings.expert_eta)?;
        positive("--radius", settings.radius)?;
        check_gamma(settings.gamma)?;
        Ok(settings)
    }

    /// The demonstration sizes at which the error is measured.
    fn sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.initial];
        while sizes[sizes.len() - 1] + self.queries <= self.max_pairs {
            sizes.push(sizes[sizes.len() - 1] + self.queries);
        }
        sizes
    }
}

/// The query strategies, as written in `curve.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Which {
    Active,
    Random,
}

impl Which {
    fn name(self) -> &'static str {
        match self {
            Which::Active => "active",
            Which::Random => "random",
        }
    }
}

/// One trial of one strategy: the error at each size, the solves, the queries.
struct TrialCurve {
    errors: Vec<f64>,
    /// The expected value difference of the learner's policy at the final size.
    final_evd: f64,
    solves: u64,
}

/// The per-trial target and initial demonstration (shared by both strategies).
struct TrialSetup {
    /// The goal cell (goal reward).
    goal: usize,
    /// The target reward (general reward).
    reward: Vec<f32>,
    /// The initial states.
    states: Vec<StateId>,
}

fn setup(settings: &Settings, trial: u64, num_states: usize) -> TrialSetup {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(settings.seed, trial, 0));
    let goal = random::below(&mut rng, num_states as u32) as usize;
    let reward = (0..num_states)
        .map(|_| random::uniform01(&mut rng))
        .collect();
    let states = random_queries(num_states, settings.initial, &mut rng);
    TrialSetup {
        goal,
        reward,
        states,
    }
}

/// One goal cell's `Q*`, greedy policy, Boltzmann policy and log-policy.
type GoalRow = (Vec<f32>, Vec<u8>, Vec<f32>, Vec<f32>);

/// Every goal cell's `Q*`, its greedy policy and the learner's Boltzmann policy and
/// log-policy (`S` solves, once per grid).
struct GoalTables {
    s: usize,
    q: Vec<f32>,
    greedy: Vec<u8>,
    probs: Vec<f32>,
    log_probs: Vec<f32>,
}

impl GoalTables {
    fn new(grid: &GridMdp, eta: f32) -> Result<Self, CliError> {
        let mdp = grid.mdp()?;
        let s = grid.grid.num_states();
        let sa = s * 4;
        let rows: Vec<Result<GoalRow, active_irl_core::Error>> = (0..s)
            .into_par_iter()
            .map(|g| {
                let mut r = vec![0.0f32; s];
                grid.grid.goal_reward(g, &mut r)?;
                let OptimalSolution {
                    q, policy: greedy, ..
                } = OptimalSolution::solve(&mdp, Reward::state(&mdp, &r)?)?;
                let policy = BoltzmannPolicy::new_checked(&q, 4, eta)?;
                let (mut probs, mut log_probs) = (vec![0.0; sa], vec![0.0; sa]);
                policy.write_probs(&mut probs)?;
                policy.write_log_probs(&mut log_probs)?;
                Ok((q, greedy, probs, log_probs))
            })
            .collect();
        let mut t = GoalTables {
            s,
            q: Vec::with_capacity(s * sa),
            greedy: Vec::with_capacity(s * s),
            probs: Vec::with_capacity(s * sa),
            log_probs: Vec::with_capacity(s * sa),
        };
        for row in rows {
            let (q, greedy, probs, log_probs) = row.context("goal tables")?;
            t.q.extend_from_slice(&q);
            t.greedy.extend_from_slice(&greedy);
            t.probs.extend_from_slice(&probs);
            t.log_probs.extend_from_slice(&log_probs);
        }
        Ok(t)
    }

    fn q(&self, g: usize) -> &[f32] {
        &self.q[g * self.s * 4..(g + 1) * self.s * 4]
    }
}

/// One trial of the goal experiment with one strategy.
fn goal_trial(
    settings: &Settings,
    mdp: active_irl_core::Mdp<'_>,
    grid: &GridMdp,
    tables: &GoalTables,
    trial: u64,
    which: Which,
) -> Result<TrialCurve, active_irl_core::Error> {
    let (s, ex) = (tables.s, &settings.excluded);
    let sa = s * 4;
    let setup = setup(settings, trial, s);
    let q_true = tables.q(setup.goal);
    let mut expert = BoltzmannExpert::new_checked(
        q_true,
        4,
        settings.expert_eta,
        Xoshiro256PlusPlus::seed_from_u64(trial_seed(settings.seed, trial, 2)),
    )?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(settings.seed, trial, 1));
    let mut loglik = vec![0.0f32; s];
    let add = |loglik: &mut [f32], pair: Pair| {
        let row = pair.state as usize * 4 + pair.action as usize;
        for (c, l) in loglik.iter_mut().enumerate() {
            *l += tables.log_probs[c * sa + row];
        }
    };
    let mut demo_len = 0usize;
    for &x in &setup.states {
        let action = expert.answer(x)?;
        add(&mut loglik, Pair { state: x, action });
        demo_len += 1;
    }
    let mut summary_buf = vec![0.0f32; PosteriorSummary::required_len(s, 4, settings.bins, 0)];
    let mut entropy = vec![0.0f32; s];
    let mut errors = Vec::new();
    let final_evd = loop {
        let map = solve_argmax(&loglik);
        let greedy = &tables.greedy[map * s..(map + 1) * s];
        errors.push(solve::policy_error(q_true, 4, greedy)? as f64);
        if demo_len + settings.queries > settings.max_pairs {
            let mut r = vec![0.0f32; s];
            grid.grid.goal_reward(setup.goal, &mut r)?;
            break final_evd(&mdp, &r, greedy)?;
        }
        let queries = match which {
            Which::Random => random_queries_among(s, settings.queries, ex, &mut rng),
            Which::Active => {
                let near: Vec<usize> = (0..s)
                    .filter(|&c| {
                        grid.grid
                            .chebyshev(c, map)
                            .is_some_and(|d| d <= settings.neighbourhood)
                    })
                    .collect();
                let mut summary =
                    PosteriorSummary::new_checked(s, 4, settings.bins, 0, &mut summary_buf)?;
                for _ in 0..settings.samples {
                    let c = near[random::below(&mut rng, near.len() as u32) as usize];
                    summary.add_log_weighted(
                        &tables.probs[c * sa..(c + 1) * sa],
                        &[],
                        loglik[c],
                    )?;
                }
                summary.mean_entropy(&mut entropy)?;
                entropy_queries_among(&entropy, settings.queries, ex, &mut rng)
            }
        };
        for x in queries {
            let action = expert.answer(x)?;
            add(&mut loglik, Pair { state: x, action });
            demo_len += 1;
        }
    };
    Ok(TrialCurve {
        errors,
        final_evd,
        solves: 0,
    })
}

/// The expected value difference of `policy` under the state reward `reward`
/// ([`crate::metrics`]).
fn final_evd(
    mdp: &active_irl_core::Mdp<'_>,
    reward: &[f32],
    policy: &[u8],
) -> Result<f64, active_irl_core::Error> {
    let reward = Reward::state(mdp, reward)?;
    let optimal = OptimalSolution::solve(mdp, reward)?;
    ValueDifference::new(mdp, reward, &optimal)?.evd(mdp, reward, policy)
}

/// The first index of the largest value (NaN never wins).
fn solve_argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate().skip(1) {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// The learner's settings of the general-reward experiment: Algorithm 2 (the projected
/// MAP and the local sampler in a uniform ball of `--radius`) with `criterion` on the box
/// `[0, 1]^S`, every random draw seeded with `seed`.
fn learner_settings(settings: &Settings, criterion: CriterionChoice, seed: u64) -> LearnerSettings {
    LearnerSettings {
        algorithm: Algorithm::Local,
        eta: settings.eta,
        bounds: vec![0.0, 1.0],
        model: ModelChoice::Tabular,
        prior: settings.prior.clone(),
        criterion,
        alpha: settings.alpha,
        samples: settings.samples as u32,
        radius: Some(settings.radius),
        proposal: ProposalChoice::Ball,
        bins: settings.bins,
        queries: settings.queries,
        seed,
        exclude_states: (0..settings.excluded.len())
            .filter(|&x| settings.excluded[x])
            .collect(),
        pac: settings.pac.clone(),
        ..LearnerSettings::default()
    }
}

/// One trial of the general-reward experiment with one strategy (the learner of
/// [`crate::learner`] over the grid's file).
fn general_trial(
    settings: &Settings,
    (mdp, file): (active_irl_core::Mdp<'_>, &MdpFile),
    trial: u64,
    which: Which,
) -> Result<TrialCurve, CliError> {
    let what = "gridworld trial";
    let within = |e: LearnerError| e.within(what);
    let s = file.num_states();
    let setup = setup(settings, trial, s);
    // The target's Q*.
    let q_true = OptimalSolution::solve(&mdp, Reward::state(&mdp, &setup.reward).context(what)?)
        .context(what)?
        .q;
    let mut expert = BoltzmannExpert::new_checked(
        &q_true,
        4,
        settings.expert_eta,
        Xoshiro256PlusPlus::seed_from_u64(trial_seed(settings.seed, trial, 2)),
    )
    .context(what)?;
    let demo = setup
        .states
        .iter()
        .map(|&state| {
            Ok(Pair {
                state,
                action: expert.answer(state)?,
            })
        })
        .collect::<Result<Vec<Pair>, active_irl_core::Error>>()
        .context(what)?;
    let choice = match which {
        Which::Active => settings.strategy,
        Which::Random => CriterionChoice::Random,
    };
    let seed = trial_seed(settings.seed, trial, 1);
    let mut learner = Learner::builder(file.clone())
        .demo(demo)
        .settings(learner_settings(settings, choice, seed))
        .build()
        .map_err(within)?;
    let mut errors = Vec::new();
    while learner.demonstration().len() + settings.queries <= settings.max_pairs {
        let queries = learner.ask().map_err(within)?.to_vec();
        for state in queries {
            let action = expert.answer(state).context(what)?;
            learner.tell(state, action).map_err(within)?;
        }
        let error = solve::policy_error(&q_true, 4, learner.policy()).unwrap_or(f32::NAN);
        errors.push(error as f64);
    }
    // The error at the final size.
    learner.estimate().map_err(within)?;
    errors.push(solve::policy_error(&q_true, 4, learner.policy()).context(what)? as f64);
    let final_evd = final_evd(&mdp, &setup.reward, learner.policy()).context(what)?;
    Ok(TrialCurve {
        errors,
        final_evd,
        solves: learner.solves(),
    })
}

/// One row of the curve.
struct CurvePoint {
    which: Which,
    size: usize,
    mean: f64,
    stderr: f64,
    trials: usize,
}

/// The smallest demonstration size whose mean error is at most `threshold`.
fn pairs_to_reach(points: &[CurvePoint], which: Which, threshold: f64) -> Option<usize> {
    points
        .iter()
        .filter(|p| p.which == which)
        .find(|p| p.mean <= threshold)
        .map(|p| p.size)
}

/// Runs `experiment gridworld`.
/// The outcome of every trial: the jobs `(trial, strategy)` and their curves, in job order,
/// and the solves of the goal tables.
struct Outcome {
    jobs: Vec<(u64, Which)>,
    results: Vec<TrialCurve>,
    table_solves: u64,
}

impl Outcome {
    /// The curves of strategy `which`, by trial.
    fn of(&self, which: Which) -> impl Iterator<Item = (u64, &TrialCurve)> {
        self.jobs
            .iter()
            .zip(&self.results)
            .filter(move |((_, w), _)| *w == which)
            .map(|((t, _), r)| (*t, r))
    }
}

/// Runs `experiment gridworld`.
pub fn run(args: &GridworldArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let grid = GridMdp::new(st.size, st.slip, st.gamma)?;
    create_out(&st.out)?;
    let outcome = run_trials(&st, &grid)?;
    report(&st, grid.grid.num_states(), &outcome, start)
}

/// Runs every trial with both strategies, in parallel.
fn run_trials(st: &Settings, grid: &GridMdp) -> Result<Outcome, CliError> {
    let s = grid.grid.num_states();
    let goal = st.reward == GridReward::Goal;
    let mdp = grid.mdp()?;
    let tables = if goal {
        Some(GoalTables::new(grid, st.eta)?)
    } else {
        None
    };
    // The prior's flags, checked before any trial.
    unit_box_grid_prior(&st.prior, st.size)?.prior()?;
    let file = grid.file()?;
    let jobs: Vec<(u64, Which)> = (0..st.trials as u64)
        .flat_map(|t| [(t, Which::Active), (t, Which::Random)])
        .collect();
    let bar = progress(jobs.len() as u64, "gridworld trials");
    let results: Vec<Result<TrialCurve, CliError>> = jobs
        .par_iter()
        .map(|&(t, which)| {
            let r = match &tables {
                Some(tables) => {
                    goal_trial(st, mdp, grid, tables, t, which).context("gridworld trial")
                }
                None => general_trial(st, (mdp, &file), t, which),
            };
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let results: Vec<TrialCurve> = results.into_iter().collect::<Result<_, _>>()?;
    Ok(Outcome {
        jobs,
        results,
        table_solves: if goal { s as u64 } else { 0 },
    })
}

/// The mean curve of each strategy, and `trials.csv`.
fn curve_points(outcome: &Outcome, sizes: &[usize]) -> (Vec<CurvePoint>, String) {
    let mut points = Vec::new();
    let mut per_trial = String::from("strategy,trial,demo_size,error\n");
    for which in [Which::Active, Which::Random] {
        for (i, &size) in sizes.iter().enumerate() {
            let errs: Vec<f64> = outcome
                .of(which)
                .filter_map(|(_, r)| r.errors.get(i).copied())
                .collect();
            let (mean, stderr) = mean_and_stderr(&errs);
            points.push(CurvePoint {
                which,
                size,
                mean,
                stderr,
                trials: errs.len(),
            });
        }
        for (t, r) in outcome.of(which) {
            for (i, e) in r.errors.iter().enumerate() {
                per_trial.push_str(&format!("{},{t},{},{e}\n", which.name(), sizes[i]));
            }
        }
    }
    (points, per_trial)
}

/// `curve.csv`.
fn curve_csv(points: &[CurvePoint]) -> String {
    let mut csv = String::from("strategy,demo_size,mean_error,std_error,trials\n");
    for p in points {
        csv.push_str(&format!(
            "{},{},{:.6},{:.6},{}\n",
            p.which.name(),
            p.size,
            p.mean,
            p.stderr,
            p.trials
        ));
    }
    csv
}

/// What the summary and the printed lines report.
struct Findings {
    active_n: Option<usize>,
    random_n: Option<usize>,
    ratio: Option<f64>,
    active_final: f64,
    random_final: f64,
    active_evd: f64,
    random_evd: f64,
    active_matches: Option<usize>,
    solves: u64,
}

impl Findings {
    fn new(st: &Settings, points: &[CurvePoint], outcome: &Outcome) -> Self {
        let active_n = pairs_to_reach(points, Which::Active, st.threshold);
        let random_n = pairs_to_reach(points, Which::Random, st.threshold);
        let ratio = match (active_n, random_n) {
            (Some(a), Some(r)) => Some(a as f64 / r as f64),
            _ => None,
        };
        // The random baseline's final error, and the size at which active learning matches it.
        let last = |w: Which| {
            points
                .iter()
                .rfind(|p| p.which == w)
                .map(|p| p.mean)
                .unwrap_or(f64::NAN)
        };
        let random_final = last(Which::Random);
        let mean_evd = |w: Which| {
            let v: Vec<f64> = outcome.of(w).map(|(_, r)| r.final_evd).collect();
            mean_and_stderr(&v).0
        };
        Findings {
            active_n,
            random_n,
            ratio,
            active_final: last(Which::Active),
            random_final,
            active_evd: mean_evd(Which::Active),
            random_evd: mean_evd(Which::Random),
            active_matches: pairs_to_reach(points, Which::Active, random_final),
            solves: outcome.table_solves + outcome.results.iter().map(|r| r.solves).sum::<u64>(),
        }
    }
}

/// Writes `curve.csv`, `trials.csv`, the figure and `summary.json`, and returns the printed
/// summary.
fn report(st: &Settings, s: usize, outcome: &Outcome, start: Instant) -> Result<String, CliError> {
    let goal = st.reward == GridReward::Goal;
    let sizes = st.sizes();
    let (points, per_trial) = curve_points(outcome, &sizes);
    write_file(&st.out, "curve.csv", &curve_csv(&points))?;
    write_file(&st.out, "trials.csv", &per_trial)?;
    let figure_name = if goal {
        "figure6-goal.svg"
    } else {
        "figure6-general.svg"
    };
    draw_curve(&st.out.join(figure_name), &points, st).map_err(|e| plot_error(figure_name, e))?;
    let findings = Findings::new(st, &points, outcome);
    let wall = seconds(start);
    let files = ["curve.csv", "trials.csv", figure_name, "summary.json"];
    write_summary(&st.out, &summary(st, s, &findings, wall, &files))?;
    let mut text = printed_curves(st, &points, &sizes);
    text.push_str(&printed_findings(st, &sizes, &findings));
    text.push_str(&format!(
        "{} MDP solves, {wall:.2} s; wrote {}\n",
        findings.solves,
        files_in(&st.out, &files)
    ));
    Ok(text)
}

/// `summary.json`.
fn summary(st: &Settings, s: usize, f: &Findings, wall: f64, files: &[&str]) -> Value {
    let goal = st.reward == GridReward::Goal;
    let seeds: Vec<u64> = (0..st.trials as u64)
        .map(|t| trial_seed(st.seed, t, 0))
        .collect();
    json!({
        "experiment": if goal { "gridworld-goal" } else { "gridworld-general" },
        "settings": {
            "reward": if goal { "goal" } else { "general" },
            "prior": st.prior,
            "strategy": if goal { "entropy" } else { st.strategy.as_str() },
            "alpha": st.alpha,
            "size": st.size, "states": s, "samples": st.samples,
            "queries_per_iter": st.queries, "trials": st.trials, "seed": st.seed,
            "slip": st.slip, "gamma": st.gamma, "eta": st.eta, "expert_eta": st.expert_eta,
            "initial": st.initial, "max_pairs": st.max_pairs, "bins": st.bins,
            "neighbourhood": if goal { json!(st.neighbourhood) } else { Value::Null },
            "radius": if goal { Value::Null } else { json!(st.radius) },
            "threshold": st.threshold,
        },
        "seeds": {"run": st.seed, "trial_setup": seeds,
                  "rule": "trial t: setup seed trial_seed(run, t, 0), learner trial_seed(run, t, 1), expert trial_seed(run, t, 2)"},
        "pairs_to_reach_threshold": {"active": f.active_n, "random": f.random_n, "ratio": f.ratio},
        "final_error": {"active": f.active_final, "random": f.random_final},
        "final_evd": {"active": f.active_evd, "random": f.random_evd,
                      "what": "mean over the trials of the expected value difference at the final size: V* - V of the learner's greedy policy under the true reward, averaged over a uniform start"},
        "active_pairs_to_match_random_final": f.active_matches,
        "paper": if goal {
            json!({"claim": "active reaches the random baseline's error with about 1/3 of the samples", "ratio": 1.0 / 3.0})
        } else {
            json!({"claim": "no apparent advantage for active sampling"})
        },
        "mdp_solves": f.solves,
        "goal_table_solves": if goal { s as u64 } else { 0 },
        "wall_seconds": wall,
        "files": files,
    })
}

/// The printed heading and each strategy's curve (at most about a dozen sizes).
fn printed_curves(st: &Settings, points: &[CurvePoint], sizes: &[usize]) -> String {
    let goal = st.reward == GridReward::Goal;
    let mut text = format!(
        "gridworld {} (section 4.3): {}x{}, N = {}, {} queries per iteration, {} trials\n",
        if goal { "goal" } else { "general" },
        st.size,
        st.size,
        st.samples,
        st.queries,
        st.trials
    );
    if !goal && (st.strategy != CriterionChoice::Entropy || st.prior != PriorSpec::Box) {
        text.push_str(&format!(
            "active: --strategy {}, prior {}\n",
            st.strategy.as_str(),
            st.prior.label()
        ));
    }
    for which in [Which::Active, Which::Random] {
        // At most about a dozen sizes on the line; curve.csv has them all.
        let stride = sizes.len().div_ceil(12).max(1);
        let row: Vec<String> = points
            .iter()
            .filter(|p| p.which == which)
            .enumerate()
            .filter(|(i, _)| i % stride == 0 || *i == sizes.len() - 1)
            .map(|(_, p)| format!("{}:{:.3}", p.size, p.mean))
            .collect();
        text.push_str(&format!("{:>6}: {}\n", which.name(), row.join(" ")));
    }
    text
}

/// The printed comparison of the strategies.
fn printed_findings(st: &Settings, sizes: &[usize], f: &Findings) -> String {
    let show = |n: Option<usize>| n.map_or(format!("> {}", st.max_pairs), |n| n.to_string());
    let last_size = sizes[sizes.len() - 1];
    let mut text = format!(
        "pairs to reach a mean policy error of {}: active {}, random {}, ratio {} (paper: about 1/3 for the goal reward, no advantage for the general reward)\n",
        st.threshold,
        show(f.active_n),
        show(f.random_n),
        f.ratio.map_or("n/a".into(), |r| format!("{r:.2}"))
    );
    text.push_str(&format!(
        "active reaches the random baseline's final error ({:.4} at {last_size} pairs) with {} pairs\n",
        f.random_final,
        show(f.active_matches)
    ));
    text.push_str(&format!(
        "expected value difference at {last_size} pairs: active {:.4}, random {:.4}\n",
        f.active_evd, f.random_evd
    ));
    text
}

/// Figure 6: mean policy error against demonstration size, with standard-error bars.
fn draw_curve(
    path: &Path,
    points: &[CurvePoint],
    st: &Settings,
) -> Result<(), Box<dyn std::error::Error>> {
    write_svg(path, (720, 480), |root| {
        root.fill(&WHITE)?;
        let top = points
            .iter()
            .map(|p| p.mean + p.stderr)
            .fold(0.05f64, f64::max)
            * 1.05;
        let (lo, hi) = (st.initial as f64, st.max_pairs as f64);
        let title = match st.reward {
            GridReward::Goal => format!(
                "{0}x{0} grid-world, goal reward (N = {1})",
                st.size, st.samples
            ),
            GridReward::General => format!(
                "{0}x{0} grid-world, general reward (N = {1})",
                st.size, st.samples
            ),
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(lo - 2.0..hi + 2.0, 0.0f64..top)?;
        chart
            .configure_mesh()
            .x_desc("demonstration size")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_desc("policy error")
            .draw()?;
        for (which, color) in [(Which::Active, BLUE), (Which::Random, RED)] {
            let pts: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.which == which)
                .map(|p| (p.size as f64, p.mean))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(format!("{} ({} trials)", which.name(), st.trials))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            for p in points.iter().filter(|p| p.which == which) {
                let x = p.size as f64;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, p.mean - p.stderr), (x, p.mean + p.stderr)],
                    color.stroke_width(1),
                )))?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                vec![(lo, st.threshold), (hi, st.threshold)],
                BLACK.mix(0.4),
            ))?
            .label(format!("error {}", st.threshold))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.4)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    })
}
