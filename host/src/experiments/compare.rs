//! Beyond the paper: every query criterion on the same trials (`experiment compare`), and the
//! join of a sharded run (`experiment merge`).
//!
//! Each trial draws a target reward on a `--size` grid (`smooth`: 2-3 Gaussian bumps rescaled
//! to `[0, 1]`; `general`: uniform per state, the paper's; `goal`: one goal cell), an initial
//! demonstration of `--initial` distinct random states answered by the expert, a learner seed
//! and an expert seed. Every criterion runs on that trial from the same target, the same
//! initial demonstration, the same start `theta` and the same generator seeds; only the
//! queries differ. The learner is the core's `ActiveLearner` with the tabular state model on
//! `[0, 1]^S`, the chosen prior (`--prior box|gmrf|gaussian`), the projected MAP (warm-started
//! across iterations) and `N` points of the local sampler (`--proposal`, `--spread` per
//! coordinate). The expert is the Boltzmann policy of the target's `Q*` at `--expert-eta`
//! (default `--eta`, 50) drawing from the trial's expert seed, or the target's greedy policy
//! with `--expert greedy`.
//!
//! At every demonstration size the learner's policy (the MAP reward's greedy policy) is
//! scored by the policy error (FORMATS.md) and the expected value difference under the true
//! reward ([`crate::metrics`]). The outputs: `curve.csv`
//! (`criterion,demo_size,mean_error,std_error,mean_evd,trials`), `trials.csv` (every trial's
//! numbers), `summary.json` (the pairs each criterion needs to reach each `--thresholds`
//! error, against random with paired-bootstrap intervals), `compare.svg` (one curve per
//! criterion, error and EVD).
//!
//! `--shard K/N` runs the trials `t` with `t mod N = K` and writes only
//! `shard-K-of-N.json`; `experiment merge` joins the shards into exactly the files of one
//! run (the trials are independent and each has its own seeds, so where a trial runs does not
//! change it; `summary.json` holds no wall time for that reason).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use active_irl_core::active::{
    ActiveLearner, BoltzmannExpert, DemoStore, Expert, Iteration, PolicyExpert, StepError,
};
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{LocalOptions, OffBox};
use active_irl_core::{
    MapOptions, Mdp, Pair, Prior, Reward, RewardKind, Tabular, TabularLikelihood, random,
};
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use super::common::{
    GridMdp, at_least, create_out, files_in, mean_and_stderr, plot_error, progress, random_queries,
    seconds, trial_seed, write_file, write_summary, write_svg,
};
use crate::criteria::{CriterionArgs, CriterionChoice, CriterionScratch, check_alpha};
use crate::errors::{CliError, Context};
use crate::flags::check_eta;
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::metrics::ValueDifference;
use crate::priors::{GraphSource, HostPrior, PriorArgs, PriorSpec, PriorStorage};
use crate::rewards::{smooth_reward, uniform_reward};
use crate::sampling::{ProposalChoice, radius_of};
use crate::solving::OptimalSolution;
use crate::starting_points::jittered_start;

/// The local sampler's spread per coordinate when `--spread` is not given (chosen by
/// measurement: `docs/RESULTS.md`, "Beyond the paper").
pub const DEFAULT_SPREAD: f32 = 0.03;

/// The shard file's format tag.
const SHARD_FORMAT: &str = "active-irl/compare-shard-v1";

/// The worlds of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WorldChoice {
    /// A square grid-world with N/S/E/W moves that slip.
    Gridworld,
}

/// The target rewards.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetReward {
    /// A sum of 2-3 Gaussian bumps, rescaled to `[0, 1]`.
    Smooth,
    /// Uniform in `[0, 1)` per state (the paper's general reward).
    General,
    /// 1 at one random goal cell, 0 elsewhere.
    Goal,
}

impl TargetReward {
    fn as_str(self) -> &'static str {
        match self {
            TargetReward::Smooth => "smooth",
            TargetReward::General => "general",
            TargetReward::Goal => "goal",
        }
    }
}

/// Who answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExpertChoice {
    /// Draws from the Boltzmann policy of the target's `Q*` at `--expert-eta`.
    Boltzmann,
    /// The target's greedy policy.
    Greedy,
}

/// Flags of `experiment compare`.
#[derive(Args, Debug, Clone)]
pub struct CompareArgs {
    /// The world.
    #[arg(long, value_enum, default_value_t = WorldChoice::Gridworld)]
    pub world: WorldChoice,
    /// The grid side.
    #[arg(long, default_value_t = 10)]
    pub size: usize,
    /// The target rewards.
    #[arg(long, value_enum, default_value_t = TargetReward::Smooth)]
    pub reward: TargetReward,
    /// The learner's prior.
    #[command(flatten)]
    pub prior: PriorArgs,
    /// The criteria to compare (comma-separated).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "entropy,information-gain,var,variance,random,fresh"
    )]
    pub criteria: Vec<CriterionChoice>,
    /// The criteria's parameters.
    #[command(flatten)]
    pub criterion: CriterionArgs,
    /// Independent trials (one seed each, run in parallel).
    #[arg(long, default_value_t = 40)]
    pub trials: usize,
    /// The run's seed; trial seeds are derived from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The probability that a move slips to one of the other three.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.1)]
    pub slip: f32,
    /// The discount.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.95)]
    pub gamma: f32,
    /// The learner's `eta`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 50.0)]
    pub eta: f32,
    /// The simulated expert.
    #[arg(long, value_enum, default_value_t = ExpertChoice::Boltzmann)]
    pub expert: ExpertChoice,
    /// The Boltzmann expert's `eta` (default: `--eta`).
    #[arg(value_parser = crate::flags::f32_flag, long)]
    pub expert_eta: Option<f32>,
    /// Size of the initial demonstration (distinct random states).
    #[arg(long, default_value_t = 10)]
    pub initial: usize,
    /// Queries per iteration.
    #[arg(long, default_value_t = 2)]
    pub queries_per_iter: usize,
    /// Posterior samples `N` per iteration.
    #[arg(long, default_value_t = 40)]
    pub samples: usize,
    /// The largest demonstration size (initial pairs plus answers).
    #[arg(long, default_value_t = 150)]
    pub max_pairs: usize,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// The local sampler's proposal.
    #[arg(long, value_enum, default_value_t = ProposalChoice::TruncatedGaussian)]
    pub proposal: ProposalChoice,
    /// The local sampler's spread per coordinate: the Gaussian's standard deviation, or the
    /// ball's radius over `sqrt(S)` (default 0.03).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub spread: Option<f32>,
    /// The mean policy errors whose demonstration sizes the summary compares.
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.2,0.15,0.1")]
    pub thresholds: Vec<f64>,
    /// Paired-bootstrap resamples of the trials for the intervals.
    #[arg(long, default_value_t = 2000)]
    pub bootstrap: usize,
    /// Run only the trials `t` with `t mod N = K` (`K/N`) and write `shard-K-of-N.json`.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// The output folder (default: results/compare-REWARD-PRIOR).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Flags of `experiment merge`.
#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// The shard files (`shard-K-of-N.json`), all `N` of one run.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The output folder (default: the first shard's folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One shard of a run: the trials `t` with `t mod count = index`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// `K`.
    pub index: usize,
    /// `N`.
    pub count: usize,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| format!("{text:?}: give K/N"))?;
    let index: usize = k
        .trim()
        .parse()
        .map_err(|_| format!("{k:?} is not a count"))?;
    let count: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("{n:?} is not a count"))?;
    if count == 0 || index >= count {
        return Err(format!("{text}: give 0 <= K < N"));
    }
    Ok(Shard { index, count })
}

/// The resolved settings: everything the numbers depend on (written into every shard and
/// into `summary.json`; a merge checks that its shards agree on them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Settings {
    world: WorldChoice,
    size: usize,
    states: usize,
    reward: TargetReward,
    prior: PriorSpec,
    criteria: Vec<CriterionChoice>,
    alpha: f32,
    trials: usize,
    seed: u64,
    slip: f32,
    gamma: f32,
    eta: f32,
    expert: ExpertChoice,
    expert_eta: f32,
    initial: usize,
    queries_per_iter: usize,
    samples: usize,
    max_pairs: usize,
    bins: usize,
    proposal: ProposalChoice,
    spread: f32,
    thresholds: Vec<f64>,
    bootstrap: usize,
}

impl Settings {
    fn resolve(a: &CompareArgs) -> Result<Self, CliError> {
        let s = a.size * a.size;
        let st = Settings {
            world: a.world,
            size: a.size,
            states: s,
            reward: a.reward,
            prior: a.prior.spec()?,
            criteria: a.criteria.clone(),
            alpha: check_alpha(a.criterion.alpha)?,
            trials: a.trials,
            seed: a.seed,
            slip: a.slip,
            gamma: a.gamma,
            eta: a.eta,
            expert: a.expert,
            expert_eta: a.expert_eta.unwrap_or(a.eta),
            initial: a.initial,
            queries_per_iter: a.queries_per_iter,
            samples: a.samples,
            max_pairs: a.max_pairs,
            bins: a.bins,
            proposal: a.proposal,
            spread: a.spread.unwrap_or(DEFAULT_SPREAD),
            thresholds: a.thresholds.clone(),
            bootstrap: a.bootstrap,
        };
        at_least("--size", st.size, 2)?;
        at_least("--trials", st.trials, 1)?;
        at_least("--samples", st.samples, 1)?;
        at_least("--queries-per-iter", st.queries_per_iter, 1)?;
        at_least("--initial", st.initial, 1)?;
        at_least("--bins", st.bins, 1)?;
        if s > u16::MAX as usize {
            return Err(CliError::input("--size: at most 255"));
        }
        if st.queries_per_iter > s || st.initial > s {
            return Err(CliError::input(format!(
                "--queries-per-iter and --initial: at most the {s} states"
            )));
        }
        if st.max_pairs < st.initial || st.max_pairs > DEMO_CAPACITY {
            return Err(CliError::input(format!(
                "--max-pairs: give {} to {DEMO_CAPACITY}",
                st.initial
            )));
        }
        let mut seen = BTreeSet::new();
        if let Some(c) = st.criteria.iter().find(|c| !seen.insert(c.as_str())) {
            return Err(CliError::input(format!(
                "--criteria: {} is named twice",
                c.as_str()
            )));
        }
        if let Some(t) = st.thresholds.iter().find(|t| !t.is_finite()) {
            return Err(CliError::input(format!(
                "--thresholds: {t} is not a number"
            )));
        }
        check_eta(st.eta)?;
        check_eta(st.expert_eta)
            .map_err(|_| CliError::input("--expert-eta: not a finite number >= 0"))?;
        if !(st.spread.is_finite() && st.spread > 0.0) {
            return Err(CliError::input(format!(
                "--spread: {} is not a positive number",
                st.spread
            )));
        }
        if !(0.0..1.0).contains(&st.gamma) {
            return Err(CliError::input("--gamma: give a number in [0, 1)"));
        }
        Ok(st)
    }

    /// The demonstration sizes at which the error is measured.
    fn sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.initial];
        while sizes[sizes.len() - 1] + self.queries_per_iter <= self.max_pairs {
            sizes.push(sizes[sizes.len() - 1] + self.queries_per_iter);
        }
        sizes
    }

    fn default_out(&self) -> PathBuf {
        PathBuf::from(format!(
            "results/compare-{}-{}",
            self.reward.as_str(),
            self.prior.label()
        ))
    }

    fn mdp(&self) -> Result<GridMdp, CliError> {
        GridMdp::new(self.size, self.slip, self.gamma)
    }

    fn prior_storage(&self) -> Result<PriorStorage, CliError> {
        let s = self.states;
        PriorStorage::new(
            &self.prior,
            &vec![0.0; s],
            &vec![1.0; s],
            GraphSource::Grid {
                width: self.size,
                height: self.size,
            },
        )
    }
}

/// One criterion's run on one trial: the policy error and the EVD at each size, the solves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct CriterionRun {
    errors: Vec<f64>,
    evd: Vec<f64>,
    solves: u64,
}

/// One trial: a run per criterion, in the settings' order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct TrialRecord {
    trial: u64,
    runs: Vec<CriterionRun>,
}

/// A shard file.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct ShardFile {
    format: String,
    settings: Settings,
    shard: Shard,
    trials: Vec<TrialRecord>,
    wall_seconds: f64,
}

/// The trial's target reward and initial states.
fn target(st: &Settings, trial: u64) -> (Vec<f32>, Vec<u16>) {
    let s = st.states;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 0));
    let reward = match st.reward {
        TargetReward::Smooth => smooth_reward(st.size, st.size, &mut rng),
        TargetReward::General => uniform_reward(s, &mut rng),
        TargetReward::Goal => {
            let goal = random::below(&mut rng, s as u32) as usize;
            (0..s).map(|x| if x == goal { 1.0 } else { 0.0 }).collect()
        }
    };
    let states = random_queries(s, st.initial, &mut rng);
    (reward, states)
}

/// The simulated expert of a trial.
enum TrialExpert<'q> {
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
    Greedy(PolicyExpert<'q>),
}

impl Expert for TrialExpert<'_> {
    type Error = active_irl_core::Error;
    fn answer(&mut self, state: u16) -> Result<u8, Self::Error> {
        match self {
            TrialExpert::Boltzmann(e) => e.answer(state),
            TrialExpert::Greedy(e) => e.answer(state),
        }
    }
}

/// One criterion on one trial.
fn criterion_run(
    st: &Settings,
    mdp: Mdp<'_>,
    prior: HostPrior<'_>,
    trial: u64,
    criterion: CriterionChoice,
) -> Result<CriterionRun, CliError> {
    let s = st.states;
    let what = format!("trial {trial}, {}", criterion.as_str());
    let (reward, states) = target(st, trial);
    let true_reward = Reward::state(&mdp, &reward).context(&what)?;
    let optimal = OptimalSolution::solve(&mdp, true_reward).context(&what)?;
    let mut metric = ValueDifference::new(&mdp, true_reward, &optimal).context(&what)?;
    let mut expert = match st.expert {
        ExpertChoice::Boltzmann => TrialExpert::Boltzmann(
            BoltzmannExpert::new_checked(
                &optimal.q,
                4,
                st.expert_eta,
                Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 2)),
            )
            .context(&what)?,
        ),
        ExpertChoice::Greedy => TrialExpert::Greedy(PolicyExpert::new(&optimal.policy)),
    };
    let mut demo = DemoStore::<DEMO_CAPACITY>::new();
    for &x in &states {
        let action = expert.answer(x).context(&what)?;
        let _ = demo.push(Pair { state: x, action });
    }
    let inference = Inference::Local {
        map: MapOptions::DEFAULT,
        local: LocalOptions {
            radius: radius_of(st.proposal, st.spread, s),
            proposal: st.proposal.core(),
            off_box: OffBox::Clamp,
        },
        samples: st.samples as u32,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 1));
    let start = jittered_start(&prior, s, &mut rng);
    let mut memory = LearnerMemory::new(s, 4, s, st.bins, s, st.queries_per_iter);
    if criterion.needs_losses() {
        memory = memory.keep_losses(st.samples);
    }
    let mut scratch = CriterionScratch::new(criterion, st.samples);
    let strategy = scratch.strategy(criterion, st.alpha)?;
    let buffers = memory.buffers(&start, demo.as_mut_view()).context(&what)?;
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), st.eta)
            .context(&what)?;
    let mut learner =
        ActiveLearner::new_checked(problem, prior, strategy, inference, buffers).context(&what)?;
    let (mut errors, mut evd) = (Vec::new(), Vec::new());
    let mut policy = vec![0u8; s];
    let mut score = |policy: &[u8]| -> Result<(), CliError> {
        errors.push(optimal.policy_error(policy).context(&what)? as f64);
        evd.push(metric.evd(&mdp, true_reward, policy).context(&what)?);
        Ok(())
    };
    while learner.demonstration().len() + st.queries_per_iter <= st.max_pairs {
        learner
            .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                policy.copy_from_slice(it.learned_policy);
            })
            .map_err(|e| match e {
                StepError::Learner(e) | StepError::Expert(e) => e,
            })
            .context(&what)?;
        score(&policy)?;
    }
    // The policy at the final size.
    let last = learner.estimate(&mut rng).context(&what)?;
    score(learner.learned_policy())?;
    Ok(CriterionRun {
        errors,
        evd,
        solves: learner.total_solves() + last.cost.solves as u64,
    })
}

/// Runs the trials of `trials` (every criterion on each), in parallel.
fn run_trials(st: &Settings, trials: &[u64]) -> Result<Vec<TrialRecord>, CliError> {
    let grid = st.mdp()?;
    let mdp = grid.mdp()?;
    let storage = st.prior_storage()?;
    let prior = storage.prior()?;
    prior.check_params(st.states).context("--prior")?;
    let jobs: Vec<(u64, usize)> = trials
        .iter()
        .flat_map(|&t| (0..st.criteria.len()).map(move |c| (t, c)))
        .collect();
    let bar = progress(jobs.len() as u64, "compare trials");
    let runs: Vec<Result<CriterionRun, CliError>> = jobs
        .par_iter()
        .map(|&(t, c)| {
            let r = criterion_run(st, mdp, prior, t, st.criteria[c]);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut records: Vec<TrialRecord> = trials
        .iter()
        .map(|&trial| TrialRecord {
            trial,
            runs: Vec::new(),
        })
        .collect();
    for ((t, _), run) in jobs.iter().zip(runs) {
        let run = run?;
        if let Some(r) = records.iter_mut().find(|r| r.trial == *t) {
            r.runs.push(run);
        }
    }
    Ok(records)
}

/// Runs `experiment compare`.
pub fn run(args: &CompareArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let out = args.out.clone().unwrap_or_else(|| st.default_out());
    let trials: Vec<u64> = (0..st.trials as u64)
        .filter(|t| {
            args.shard
                .is_none_or(|sh| *t as usize % sh.count == sh.index)
        })
        .collect();
    // Checks the world and the prior before any trial runs.
    st.mdp()?;
    st.prior_storage()?;
    create_out(&out)?;
    let records = run_trials(&st, &trials)?;
    let wall = seconds(start);
    match args.shard {
        Some(shard) => {
            let name = format!("shard-{}-of-{}.json", shard.index, shard.count);
            let file = ShardFile {
                format: SHARD_FORMAT.into(),
                settings: st,
                shard,
                trials: records,
                wall_seconds: wall,
            };
            let text = serde_json::to_string(&file)
                .map_err(|e| CliError::failure(format!("{name}: {e}")))?;
            let path = write_file(&out, &name, &format!("{text}\n"))?;
            Ok(format!(
                "compare shard {}/{}: {} of {} trials, {wall:.2} s; wrote {}\n",
                shard.index,
                shard.count,
                trials.len(),
                file.settings.trials,
                path.display()
            ))
        }
        None => {
            let mut text = finish(&st, &records, &out)?;
            text.push_str(&format!("wall time {wall:.2} s\n"));
            Ok(text)
        }
    }
}

/// Runs `experiment merge`.
pub fn merge(args: &MergeArgs) -> Result<String, CliError> {
    let mut settings: Option<Settings> = None;
    let mut count: Option<usize> = None;
    let mut seen_shards = BTreeSet::new();
    let mut records = Vec::new();
    let mut wall = 0.0;
    for path in &args.shards {
        let name = path.display().to_string();
        let bytes =
            crate::io::open_input(&name, path).and_then(|f| crate::io::read_limited(&name, f))?;
        let file: ShardFile = serde_json::from_slice(&bytes)
            .map_err(|e| CliError::input(format!("{name}: not a compare shard: {e}")))?;
        if file.format != SHARD_FORMAT {
            return Err(CliError::input(format!(
                "{name}: format: {:?}, expected {SHARD_FORMAT:?}",
                file.format
            )));
        }
        match &settings {
            None => settings = Some(file.settings.clone()),
            Some(s) if *s != file.settings => {
                return Err(CliError::input(format!(
                    "{name}: settings: differ from those of {}",
                    args.shards[0].display()
                )));
            }
            Some(_) => {}
        }
        match count {
            None => count = Some(file.shard.count),
            Some(n) if n != file.shard.count => {
                return Err(CliError::input(format!(
                    "{name}: shard: one of {}, but {} is one of {n}",
                    file.shard.count,
                    args.shards[0].display()
                )));
            }
            Some(_) => {}
        }
        if !seen_shards.insert(file.shard.index) {
            return Err(CliError::input(format!(
                "{name}: shard {}/{} is given twice",
                file.shard.index, file.shard.count
            )));
        }
        let st = settings.as_ref().unwrap_or(&file.settings);
        let sizes = st.sizes().len();
        for r in &file.trials {
            let ok = r.trial as usize % file.shard.count == file.shard.index
                && r.runs.len() == st.criteria.len()
                && r.runs
                    .iter()
                    .all(|c| c.errors.len() == sizes && c.evd.len() == sizes);
            if !ok {
                return Err(CliError::input(format!(
                    "{name}: trials: trial {} does not belong to this shard or has the wrong shape",
                    r.trial
                )));
            }
        }
        wall += file.wall_seconds;
        records.extend(file.trials);
    }
    let (Some(st), Some(n)) = (settings, count) else {
        return Err(CliError::input("experiment merge: give the shard files"));
    };
    if let Some(missing) = (0..n).find(|k| !seen_shards.contains(k)) {
        return Err(CliError::input(format!(
            "experiment merge: shard {missing}/{n} is missing"
        )));
    }
    records.sort_by_key(|r| r.trial);
    let expected: Vec<u64> = (0..st.trials as u64).collect();
    let got: Vec<u64> = records.iter().map(|r| r.trial).collect();
    if got != expected {
        return Err(CliError::input(format!(
            "experiment merge: the shards hold trials {got:?}, expected 0 to {}",
            st.trials - 1
        )));
    }
    let out = match &args.out {
        Some(o) => o.clone(),
        None => args.shards[0]
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
    };
    create_out(&out)?;
    let mut text = finish(&st, &records, &out)?;
    text.push_str(&format!(
        "merged {n} shards ({wall:.2} s of shard wall time in all)\n"
    ));
    Ok(text)
}

/// The statistics of one criterion at every size.
struct Curve {
    mean: Vec<f64>,
    stderr: Vec<f64>,
    mean_evd: Vec<f64>,
}

/// `errors[trial][size]` of criterion `c`.
fn matrix(records: &[TrialRecord], c: usize, evd: bool) -> Vec<&[f64]> {
    records
        .iter()
        .map(|r| {
            if evd {
                r.runs[c].evd.as_slice()
            } else {
                r.runs[c].errors.as_slice()
            }
        })
        .collect()
}

fn curve(records: &[TrialRecord], c: usize, sizes: usize) -> Curve {
    let (errors, evd) = (matrix(records, c, false), matrix(records, c, true));
    let mut out = Curve {
        mean: Vec::new(),
        stderr: Vec::new(),
        mean_evd: Vec::new(),
    };
    for i in 0..sizes {
        let e: Vec<f64> = errors.iter().map(|row| row[i]).collect();
        let v: Vec<f64> = evd.iter().map(|row| row[i]).collect();
        let (m, se) = mean_and_stderr(&e);
        out.mean.push(m);
        out.stderr.push(se);
        out.mean_evd.push(mean_and_stderr(&v).0);
    }
    out
}

/// The first size whose mean error is at most `threshold`.
fn pairs_to_reach(mean: &[f64], sizes: &[usize], threshold: f64) -> Option<usize> {
    mean.iter().position(|&m| m <= threshold).map(|i| sizes[i])
}

/// The mean error curve over the trials `pick` (indices into `rows`, repeats allowed).
fn resampled_mean(rows: &[&[f64]], pick: &[usize], sizes: usize) -> Vec<f64> {
    let mut mean = vec![0.0; sizes];
    for &t in pick {
        for (m, &e) in mean.iter_mut().zip(rows[t]) {
            *m += e;
        }
    }
    let n = pick.len().max(1) as f64;
    mean.iter_mut().for_each(|m| *m /= n);
    mean
}

/// `pairs_c / pairs_random`: `+inf` when only random reaches the threshold, 0 when only `c`
/// does, NaN when neither does.
fn ratio(c: Option<usize>, r: Option<usize>) -> f64 {
    match (c, r) {
        (Some(c), Some(r)) => c as f64 / r as f64,
        (None, Some(_)) => f64::INFINITY,
        (Some(_), None) => 0.0,
        (None, None) => f64::NAN,
    }
}

/// The `q`-quantile of sorted values (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = (q * (sorted.len() - 1) as f64).round() as usize;
    sorted[at.min(sorted.len() - 1)]
}

/// A finite number as JSON, `null` otherwise.
fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// One criterion against random at one threshold.
struct Contrast {
    ratio: f64,
    interval: (f64, f64),
    defined: usize,
}

/// The paired bootstrap of the ratio of pairs to `threshold`, criterion `c` against random
/// `r`: the trials are resampled with replacement, the same resample for both.
fn contrasts(
    st: &Settings,
    records: &[TrialRecord],
    sizes: &[usize],
    curves: &[Curve],
    random: usize,
) -> Vec<Vec<Contrast>> {
    let n = records.len();
    let rows: Vec<Vec<&[f64]>> = (0..st.criteria.len())
        .map(|c| matrix(records, c, false))
        .collect();
    // ratios[c][k]: the resamples' ratios at threshold k.
    let mut ratios =
        vec![vec![Vec::with_capacity(st.bootstrap); st.thresholds.len()]; st.criteria.len()];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, u64::MAX, 3));
    let mut pick = vec![0usize; n];
    for _ in 0..st.bootstrap {
        for p in pick.iter_mut() {
            *p = random::below(&mut rng, n as u32) as usize;
        }
        let means: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| resampled_mean(r, &pick, sizes.len()))
            .collect();
        for (k, &th) in st.thresholds.iter().enumerate() {
            let r = pairs_to_reach(&means[random], sizes, th);
            for (c, m) in means.iter().enumerate() {
                let x = ratio(pairs_to_reach(m, sizes, th), r);
                if !x.is_nan() {
                    ratios[c][k].push(x);
                }
            }
        }
    }
    ratios
        .into_iter()
        .enumerate()
        .map(|(c, per)| {
            per.into_iter()
                .enumerate()
                .map(|(k, mut xs)| {
                    xs.sort_by(f64::total_cmp);
                    let th = st.thresholds[k];
                    Contrast {
                        ratio: ratio(
                            pairs_to_reach(&curves[c].mean, sizes, th),
                            pairs_to_reach(&curves[random].mean, sizes, th),
                        ),
                        interval: (quantile(&xs, 0.025), quantile(&xs, 0.975)),
                        defined: xs.len(),
                    }
                })
                .collect()
        })
        .collect()
}

/// Writes the outputs of a run (or a merge) and returns the printed table.
fn finish(st: &Settings, records: &[TrialRecord], out: &Path) -> Result<String, CliError> {
    let sizes = st.sizes();
    let names: Vec<&str> = st.criteria.iter().map(|c| c.as_str()).collect();
    let curves: Vec<Curve> = (0..names.len())
        .map(|c| curve(records, c, sizes.len()))
        .collect();
    let mut csv = String::from("criterion,demo_size,mean_error,std_error,mean_evd,trials\n");
    for (c, name) in names.iter().enumerate() {
        for (i, size) in sizes.iter().enumerate() {
            csv.push_str(&format!(
                "{name},{size},{:.6},{:.6},{:.6},{}\n",
                curves[c].mean[i],
                curves[c].stderr[i],
                curves[c].mean_evd[i],
                records.len()
            ));
        }
    }
    let mut per_trial = String::from("criterion,trial,demo_size,error,evd\n");
    for (c, name) in names.iter().enumerate() {
        for r in records {
            let run = &r.runs[c];
            for (i, size) in sizes.iter().enumerate() {
                per_trial.push_str(&format!(
                    "{name},{},{size},{},{}\n",
                    r.trial, run.errors[i], run.evd[i]
                ));
            }
        }
    }
    write_file(out, "curve.csv", &csv)?;
    write_file(out, "trials.csv", &per_trial)?;
    let figure = "compare.svg";
    draw(&out.join(figure), st, &sizes, &names, &curves).map_err(|e| plot_error(figure, e))?;
    let random = st
        .criteria
        .iter()
        .position(|&c| c == CriterionChoice::Random);
    let contrast = random.map(|r| contrasts(st, records, &sizes, &curves, r));
    let last = sizes.len() - 1;
    let mut per_criterion = Map::new();
    let mut solves_total = 0u64;
    for (c, name) in names.iter().enumerate() {
        let solves: u64 = records.iter().map(|r| r.runs[c].solves).sum();
        solves_total += solves;
        let mut reach = Map::new();
        let mut against = Map::new();
        for (k, &th) in st.thresholds.iter().enumerate() {
            let key = format!("{th}");
            reach.insert(
                key.clone(),
                json!(pairs_to_reach(&curves[c].mean, &sizes, th)),
            );
            if let Some(con) = &contrast {
                let x = &con[c][k];
                against.insert(
                    key,
                    json!({
                        "ratio": num(x.ratio),
                        "interval_95": [num(x.interval.0), num(x.interval.1)],
                        "resamples_defined": x.defined,
                    }),
                );
            }
        }
        let above = random.and_then(|r| {
            (0..sizes.len())
                .rev()
                .find(|&i| curves[c].mean[i] > curves[r].mean[i])
                .map(|i| sizes[i])
        });
        per_criterion.insert(
            name.to_string(),
            json!({
                "pairs_to_reach": reach,
                "pairs_ratio_to_random": if contrast.is_some() { Value::Object(against) } else { Value::Null },
                "last_size_mean_error_above_random": above,
                "final_error": curves[c].mean[last],
                "final_evd": curves[c].mean_evd[last],
                "mdp_solves": solves,
            }),
        );
    }
    let files = ["curve.csv", "trials.csv", figure, "summary.json"];
    let summary = json!({
        "experiment": "compare",
        "settings": st,
        "seeds": {
            "run": st.seed,
            "rule": "trial t: target and initial states trial_seed(run, t, 0), learner trial_seed(run, t, 1), expert trial_seed(run, t, 2); the same for every criterion; bootstrap trial_seed(run, 2^64 - 1, 3)",
        },
        "pairs_to_reach": "the smallest demonstration size whose mean policy error over the trials is at most the threshold (null: not within max_pairs)",
        "pairs_ratio_to_random": "pairs of the criterion over pairs of random; interval_95: 2.5% and 97.5% quantiles over paired-bootstrap resamples of the trials (null: unbounded, a resample where the criterion never reaches); resamples where neither reaches are left out",
        "criteria": per_criterion,
        "mdp_solves": solves_total,
        "files": files,
    });
    write_summary(out, &summary)?;
    Ok(table(
        st,
        &sizes,
        &names,
        &curves,
        contrast.as_deref(),
        out,
        &files,
    ))
}

/// The printed table.
fn table(
    st: &Settings,
    sizes: &[usize],
    names: &[&str],
    curves: &[Curve],
    contrast: Option<&[Vec<Contrast>]>,
    out: &Path,
    files: &[&str],
) -> String {
    let mut text = format!(
        "compare: {0}x{0} grid-world, {1} targets, {2} prior, {3} spread {4}, N = {5}, {6} queries per iteration, {7} trials\n",
        st.size,
        st.reward.as_str(),
        st.prior.label(),
        st.proposal.as_str(),
        st.spread,
        st.samples,
        st.queries_per_iter,
        st.trials
    );
    let show = |n: Option<usize>| n.map_or(format!(">{}", st.max_pairs), |n| n.to_string());
    let last = sizes.len() - 1;
    text.push_str(&format!("{:<17}", "pairs to error"));
    for th in &st.thresholds {
        text.push_str(&format!("{:>8}", format!("{th}")));
    }
    text.push_str(&format!(
        "{:>12}{:>12}\n",
        format!("err@{}", sizes[last]),
        format!("evd@{}", sizes[last])
    ));
    for (c, name) in names.iter().enumerate() {
        text.push_str(&format!("{name:<17}"));
        for &th in &st.thresholds {
            text.push_str(&format!(
                "{:>8}",
                show(pairs_to_reach(&curves[c].mean, sizes, th))
            ));
        }
        text.push_str(&format!(
            "{:>12.4}{:>12.4}\n",
            curves[c].mean[last], curves[c].mean_evd[last]
        ));
    }
    if let Some(con) = contrast {
        text.push_str("pairs over random's [paired-bootstrap 95% interval]\n");
        for (c, name) in names.iter().enumerate() {
            let cells: Vec<String> = st
                .thresholds
                .iter()
                .enumerate()
                .map(|(k, th)| {
                    let x = &con[c][k];
                    let f = |v: f64| {
                        if v.is_finite() {
                            format!("{v:.2}")
                        } else {
                            "inf".into()
                        }
                    };
                    format!(
                        "{th}: {} [{}, {}]",
                        f(x.ratio),
                        f(x.interval.0),
                        f(x.interval.1)
                    )
                })
                .collect();
            text.push_str(&format!("{name:<17}{}\n", cells.join("  ")));
        }
    }
    text.push_str(&format!("wrote {}\n", files_in(out, files)));
    text
}

/// One curve per criterion: the mean policy error (left) and the mean EVD (right).
fn draw(
    path: &Path,
    st: &Settings,
    sizes: &[usize],
    names: &[&str],
    curves: &[Curve],
) -> Result<(), Box<dyn std::error::Error>> {
    write_svg(path, (1200, 480), |root| {
        root.fill(&WHITE)?;
        let (left, right) = root.split_horizontally(600);
        let colors = [
            RGBColor(31, 119, 180),
            RGBColor(214, 39, 40),
            RGBColor(44, 160, 44),
            RGBColor(148, 103, 189),
            RGBColor(0, 0, 0),
            RGBColor(255, 127, 14),
        ];
        let (lo, hi) = (sizes[0] as f64, sizes[sizes.len() - 1] as f64);
        for (panel, evd) in [(&left, false), (&right, true)] {
            let value = |c: &Curve, i: usize| if evd { c.mean_evd[i] } else { c.mean[i] };
            let top = curves
                .iter()
                .flat_map(|c| (0..sizes.len()).map(move |i| value(c, i)))
                .filter(|v| v.is_finite())
                .fold(0.05f64, f64::max)
                * 1.05;
            let title = format!(
                "{0}x{0}, {1} targets, {2} prior: {3}",
                st.size,
                st.reward.as_str(),
                st.prior.label(),
                if evd {
                    "expected value difference"
                } else {
                    "policy error"
                }
            );
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(lo - 2.0..hi + 2.0, 0.0f64..top)?;
            chart
                .configure_mesh()
                .x_desc("demonstration size")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_desc(if evd { "mean EVD" } else { "mean policy error" })
                .draw()?;
            for (c, name) in names.iter().enumerate() {
                let color = colors[c % colors.len()];
                let pts: Vec<(f64, f64)> = (0..sizes.len())
                    .map(|i| (sizes[i] as f64, value(&curves[c], i)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(format!("{name} ({} trials)", st.trials))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                    });
            }
            if !evd {
                for &th in &st.thresholds {
                    chart
                        .draw_series(LineSeries::new(vec![(lo, th), (hi, th)], BLACK.mix(0.25)))?;
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
        Ok(())
    })
}
