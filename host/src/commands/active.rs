//! The `active` command: the whole active-learning loop (Algorithm 1 or 2) against a
//! simulated expert (`--target`) or a person at the terminal (`--expert human`).
//!
//! Every answer is appended to `--out` (CSV `state,action`, flushed and synced) before the next
//! question, so an interrupted session loses nothing. `--resume` replays the answers in `--out`:
//! the loop runs again from the start with the same seed, and each query that the file already
//! answers takes that answer instead of asking, so the session continues exactly where it
//! stopped (a saved answer whose state differs from the replayed query is an error: the
//! settings changed).

use std::fs::{File, OpenOptions};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use active_irl_core::active::{ActiveLearner, BoltzmannExpert, DemoStore, Expert};
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{WalkOptions, WalkStep};
use active_irl_core::{BoxPrior, MapOptions, Pair, Problem, RewardModel, solve};
use clap::ValueEnum;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{Value, json};

use crate::criteria::{CriterionArgs, CriterionChoice, CriterionScratch, check_alpha};
use crate::errors::{CliError, Context};
use crate::io::{self, MdpFile};
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::model::{ModelChoice, ModelInputs};
use crate::priors::{PriorArgs, PriorSpec, PriorStorage};
use crate::rendering::{grid_picture, json_line};
use crate::sampling::{ProposalArgs, local_options};
use crate::setup::{check_eta, jittered_start, parse_bounds, positive, snap_to_grid, target_q};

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
    /// 1: PolicyWalk MCMC; 2: MAP by gradient ascent plus the local sampler.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub algorithm: u8,
    /// Iterations of the loop.
    #[arg(long, default_value_t = 5)]
    pub iterations: u32,
    /// Queries per iteration (distinct states).
    #[arg(long, default_value_t = 1)]
    pub queries_per_iter: usize,
    /// Seed of every random choice of the learner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulate the expert with this MDP file's reward (same states and actions).
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Ask a person instead.
    #[arg(long, value_enum)]
    pub expert: Option<ExpertKind>,
    /// The simulated expert draws from its Boltzmann policy with this `eta` (greedy when
    /// absent).
    #[arg(long, allow_hyphen_values = true)]
    pub expert_eta: Option<f32>,
    /// Where the answers go (CSV), appended one by one.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the session saved in `--out`.
    #[arg(long)]
    pub resume: bool,
    /// The learner's confidence in the expert.
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub eta: f32,
    /// The box prior: `LO,HI`, or one pair per parameter.
    #[arg(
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
    #[arg(long, allow_hyphen_values = true)]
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
    #[arg(long, allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    #[command(flatten)]
    pub proposal: ProposalArgs,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// Print one JSON object at the end instead of a line per iteration.
    #[arg(long)]
    pub json: bool,
}

/// What happened in one iteration, as printed and as JSON.
#[derive(Clone, Debug)]
pub struct IterationRecord {
    /// 1-based.
    pub iteration: u32,
    /// The queried states.
    pub queries: Vec<u16>,
    /// The answers.
    pub answers: Vec<u8>,
    /// The learner's policy error against the target after the answers' iteration, if known.
    pub policy_error: Option<f32>,
    /// MDP solves spent.
    pub solves: u32,
    /// The largest `Hbar`.
    pub max_entropy: f32,
    /// PolicyWalk's acceptance (0 for Algorithm 2).
    pub acceptance: f32,
}

/// The outcome of a loop.
#[derive(Clone, Debug)]
pub struct ActiveOutcome {
    /// Per iteration.
    pub iterations: Vec<IterationRecord>,
    /// The learner's final policy.
    pub policy: Vec<u8>,
    /// The final `theta`.
    pub theta: Vec<f32>,
    /// The final demonstration size.
    pub demo_size: usize,
    /// All MDP solves.
    pub solves: u64,
}

/// The answer source of the loop: saved answers first (replay), then the live expert;
/// every live answer is appended to the log before it is returned. Its errors are the
/// host's own, and reach the caller unchanged.
struct Recorder<'f, E> {
    saved: Vec<Pair>,
    used: usize,
    live: E,
    log: Option<File>,
    mdp: &'f MdpFile,
    answers: Vec<u8>,
}

/// A live expert that can fail with a full host error.
trait LiveExpert {
    fn ask(&mut self, state: u16, asked: usize) -> Result<u8, CliError>;
}

impl<E: LiveExpert> Expert for Recorder<'_, E> {
    type Error = CliError;
    fn answer(&mut self, state: u16) -> Result<u8, CliError> {
        let result = if let Some(pair) = self.saved.get(self.used) {
            self.used += 1;
            if pair.state == state {
                Ok(pair.action)
            } else {
                Err(CliError::input(format!(
                    "--resume: answer {} in the file is for state {}, but the replayed loop asks state {state} \
                     (were the settings or the seed changed?)",
                    self.used, pair.state
                )))
            }
        } else {
            self.live
                .ask(state, self.used + self.answers.len())
                .and_then(|action| {
                    self.append(Pair { state, action })?;
                    Ok(action)
                })
        };
        let action = result?;
        self.answers.push(action);
        Ok(action)
    }
}

impl<E> Recorder<'_, E> {
    fn append(&mut self, pair: Pair) -> Result<(), CliError> {
        if let Some(file) = self.log.as_mut() {
            let line = io::demo_csv_line(pair, self.mdp);
            file.write_all(line.as_bytes())
                .and_then(|_| file.flush())
                .and_then(|_| file.sync_data())
                .map_err(|e| {
                    CliError::failure(format!("writing an answer to the answer file: {e}"))
                })?;
        }
        Ok(())
    }
}

/// The simulated expert's policy or Boltzmann draws.
enum Simulated<'q> {
    Greedy(Vec<u8>),
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
}

impl LiveExpert for Simulated<'_> {
    fn ask(&mut self, state: u16, _asked: usize) -> Result<u8, CliError> {
        match self {
            Simulated::Greedy(policy) => Ok(policy[state as usize]),
            Simulated::Boltzmann(expert) => expert.answer(state).context("expert"),
        }
    }
}

/// A person at the terminal: the question on stderr, the answer from stdin.
struct Human<'f, R> {
    mdp: &'f MdpFile,
    input: R,
}

impl<R: BufRead> LiveExpert for Human<'_, R> {
    fn ask(&mut self, state: u16, asked: usize) -> Result<u8, CliError> {
        let mut err = std::io::stderr().lock();
        let x = state as usize;
        let _ = writeln!(
            err,
            "\nquestion {}: what would you do in state {} ({})?",
            asked + 1,
            x,
            self.mdp.state_name(x)
        );
        if let Some(grid) = self.mdp.grid {
            for y in (0..grid.height).rev() {
                let row: String = (0..grid.width)
                    .map(|cx| if cx + y * grid.width == x { " @" } else { " ." })
                    .collect();
                let _ = writeln!(err, "{row}");
            }
        }
        let names: Vec<String> = (0..self.mdp.num_actions())
            .map(|a| format!("{a}={}", self.mdp.action_name(a)))
            .collect();
        loop {
            let _ = write!(err, "actions {}: ", names.join(" "));
            let _ = err.flush();
            let mut line = String::new();
            let read = self
                .input
                .read_line(&mut line)
                .map_err(|e| CliError::failure(format!("reading the answer: {e}")))?;
            if read == 0 {
                return Err(CliError::failure(
                    "no answer (end of input); the answers so far are saved: run again with --resume",
                ));
            }
            match self.mdp.action_index(line.trim()) {
                Some(a) => return Ok(a),
                None => {
                    let _ = writeln!(
                        err,
                        "{:?} is not one of the actions; try again",
                        line.trim()
                    );
                }
            }
        }
    }
}

/// Opens the answer file: replays it with `--resume`, refuses to overwrite answers without.
fn open_log(path: &Path, resume: bool, mdp: &MdpFile) -> Result<(Vec<Pair>, File), CliError> {
    let name = path.display().to_string();
    let existing = std::fs::read(path)
        .ok()
        .filter(|b| !b.iter().all(u8::is_ascii_whitespace));
    let saved = match &existing {
        Some(bytes) => io::parse_demo(&name, bytes, mdp)?,
        None => Vec::new(),
    };
    if !saved.is_empty() && !resume {
        return Err(CliError::input(format!(
            "{name}: already holds answers; pass --resume to continue them"
        )));
    }
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| CliError::failure(format!("{name}: cannot open: {e}")))?;
    if existing.is_none() {
        file.write_all(io::DEMO_CSV_HEADER.as_bytes())
            .and_then(|_| file.sync_data())
            .map_err(|e| CliError::failure(format!("{name}: cannot write: {e}")))?;
    }
    Ok((saved, file))
}

/// The loop's settings after validation.
pub struct LoopSettings {
    /// The posterior step.
    pub inference: Inference,
    /// The query criterion.
    pub strategy: StrategyChoice,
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
    /// Iterations.
    pub iterations: u32,
    /// Queries per iteration.
    pub queries: usize,
    /// The seed.
    pub seed: u64,
}

fn build_settings(
    args: &Args,
    num_params: usize,
    num_states: usize,
) -> Result<LoopSettings, CliError> {
    check_eta(args.eta)?;
    let (lo, hi) = parse_bounds(&args.bounds, num_params)?;
    if args.queries_per_iter == 0 || args.queries_per_iter > num_states {
        return Err(CliError::input(format!(
            "--queries-per-iter: give 1 to {num_states}"
        )));
    }
    if args.samples == 0 {
        return Err(CliError::input("--samples: give at least 1"));
    }
    if args.bins == 0 || args.bins > 1 << 16 {
        return Err(CliError::input("--bins: give 1 to 65536"));
    }
    let inference = if args.algorithm == 1 {
        let delta = positive("--delta", args.delta.unwrap_or((hi[0] - lo[0]) / 20.0))?;
        Inference::PolicyWalk {
            walk: WalkOptions {
                step: WalkStep::Uniform(delta),
                burn_in: args.burn_in,
                thinning: args.thinning.max(1),
            },
            samples: args.samples,
        }
    } else {
        Inference::Local {
            map: MapOptions::DEFAULT,
            local: local_options(args.proposal.proposal, args.radius, &lo, &hi)?,
            samples: args.samples,
        }
    };
    let strategy = args.strategy;
    if let Some(e) = args.expert_eta {
        check_eta(e).map_err(|_| {
            CliError::input(format!("--expert-eta: {e} is not a finite number >= 0"))
        })?;
    }
    Ok(LoopSettings {
        inference,
        strategy,
        alpha: check_alpha(args.criterion.alpha)?,
        prior: {
            let prior = args.prior.spec()?;
            prior.check_dims(num_params, num_states)?;
            prior
        },
        bins: args.bins,
        eta: args.eta,
        lo,
        hi,
        iterations: args.iterations,
        queries: args.queries_per_iter,
        seed: args.seed,
    })
}

/// The start of the loop's `theta`: a seeded jitter around the box centre (Algorithm 2), or
/// the box centre snapped to PolicyWalk's grid (Algorithm 1).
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

/// Runs the loop with any reward model, as ask and tell: each iteration asks the learner
/// for its queries, gets each answer from `expert` (the saved answers, then the live
/// expert) and tells it.
pub fn run_loop<M: RewardModel, E: Expert<Error = CliError>>(
    file: &MdpFile,
    model: M,
    settings: &LoopSettings,
    demo: &mut DemoStore<DEMO_CAPACITY>,
    expert: &mut E,
    target_q: Option<&[f32]>,
    mut on_iteration: impl FnMut(&IterationRecord),
) -> Result<ActiveOutcome, CliError> {
    let mdp = file.mdp().context("mdp")?;
    let (s, a, p) = (mdp.num_states(), mdp.num_actions(), model.num_params());
    let storage = PriorStorage::for_file(&settings.prior, &settings.lo, &settings.hi, file, &mdp)?;
    let prior = storage.prior()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(settings.seed);
    let start = loop_start(settings, &mut rng)?;
    let reward_len = model.reward_len();
    let samples = settings.inference.samples() as usize;
    let mut memory = LearnerMemory::new(s, a, p, settings.bins, reward_len, settings.queries);
    if settings.strategy.needs_losses() {
        memory = memory.keep_losses(samples);
    }
    let mut scratch = CriterionScratch::new(settings.strategy, samples);
    let strategy = scratch.strategy(settings.strategy, settings.alpha)?;
    let buffers = memory
        .buffers(&start, demo.as_mut_view())
        .context("buffers")?;
    let problem = Problem::new_checked(mdp, model, settings.eta).context("learner")?;
    let mut learner =
        ActiveLearner::new_checked(problem, prior, strategy, settings.inference, buffers)
            .context("learner")?;
    let mut records = Vec::new();
    for _ in 0..settings.iterations {
        let before = learner.demonstration().len();
        let queries = learner.ask(&mut rng).context("active loop")?.to_vec();
        for state in queries {
            let action = expert.answer(state)?;
            learner.tell(state, action).context("active loop")?;
        }
        if let Some(it) = learner.last_iteration() {
            let record = IterationRecord {
                iteration: it.iteration,
                queries: it.queries.to_vec(),
                answers: it.demonstration[before..]
                    .iter()
                    .map(|p| p.action)
                    .collect(),
                policy_error: target_q
                    .and_then(|q| solve::policy_error(q, a, it.learned_policy).ok()),
                solves: it.solves,
                max_entropy: it.entropy.iter().copied().fold(0.0, f32::max),
                acceptance: it.acceptance,
            };
            on_iteration(&record);
            records.push(record);
        }
    }
    Ok(ActiveOutcome {
        iterations: records,
        policy: learner.learned_policy().to_vec(),
        theta: learner.theta().to_vec(),
        demo_size: learner.demonstration().len(),
        solves: learner.total_solves(),
    })
}

/// Builds the reward model (once) and runs the loop with it.
fn run_with_model<E: Expert<Error = CliError>>(
    file: &MdpFile,
    args: &Args,
    demo: &mut DemoStore<DEMO_CAPACITY>,
    expert: &mut E,
    target_q: Option<&[f32]>,
    on_iteration: impl FnMut(&IterationRecord),
) -> Result<ActiveOutcome, CliError> {
    let inputs = ModelInputs::new(file, args.model)?;
    let model = inputs.model()?;
    let settings = build_settings(args, model.num_params(), file.num_states)?;
    run_loop(file, model, &settings, demo, expert, target_q, on_iteration)
}

/// Runs `active` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let initial = match &args.demo {
        Some(path) => io::read_demo(path, &file)?,
        None => Vec::new(),
    };
    let mut demo = DemoStore::<DEMO_CAPACITY>::new();
    let needed = initial.len() + args.iterations as usize * args.queries_per_iter;
    if needed > DEMO_CAPACITY {
        return Err(CliError::input(format!(
            "--iterations x --queries-per-iter: {needed} pairs with the initial demonstration, more than {DEMO_CAPACITY}"
        )));
    }
    for pair in &initial {
        let _ = demo.push(*pair);
    }
    let target = match &args.target {
        Some(path) => {
            let t = io::read_mdp(path)?;
            Some(target_q(&file, &t, &path.display().to_string())?)
        }
        None => None,
    };
    // Every flag is checked before the answer file is touched.
    build_settings(args, args.model.num_params(&file)?, file.num_states)?;
    let (saved, log) = open_log(&args.out, args.resume, &file)?;
    let mut lines = String::new();
    let json = args.json;
    let names = |qs: &[u16]| {
        qs.iter()
            .map(|&x| file.state_name(x as usize))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let progress = indicatif::ProgressBar::new(args.iterations as u64);
    if args.expert.is_some() || json {
        progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let print = |r: &IterationRecord| {
        progress.inc(1);
        if json {
            return;
        }
        let error = r
            .policy_error
            .map(|e| format!(", policy error {e:.3}"))
            .unwrap_or_default();
        let line = format!(
            "iteration {}: queried {} ({} solves{error})\n",
            r.iteration,
            names(&r.queries),
            r.solves
        );
        progress.suspend(|| print!("{line}"));
    };
    let outcome = match (&target, args.expert) {
        (Some(q), _) => {
            let a = file.num_actions();
            let simulated = match args.expert_eta {
                Some(eta) => {
                    let rng = Xoshiro256PlusPlus::seed_from_u64(args.seed ^ 0x9e37_79b9_7f4a_7c15);
                    Simulated::Boltzmann(
                        BoltzmannExpert::new_checked(q, a, eta, rng).context("--expert-eta")?,
                    )
                }
                None => {
                    let mut policy = vec![0; file.num_states];
                    solve::greedy_policy(q, a, &mut policy).context("target")?;
                    Simulated::Greedy(policy)
                }
            };
            let mut recorder = recorder(saved, simulated, log, &file);
            run_with_model(&file, args, &mut demo, &mut recorder, Some(q), print)?
        }
        (None, _) => {
            let stdin = std::io::stdin();
            let human = Human {
                mdp: &file,
                input: stdin.lock(),
            };
            let mut recorder = recorder(saved, human, log, &file);
            run_with_model(&file, args, &mut demo, &mut recorder, None, print)?
        }
    };
    progress.finish_and_clear();
    if json {
        return Ok(json_line(&outcome_json(&outcome)));
    }
    lines.push_str(&format!(
        "{} iterations, {} pairs in the demonstration, {} MDP solves\n",
        outcome.iterations.len(),
        outcome.demo_size,
        outcome.solves
    ));
    if let Some(e) = outcome.iterations.last().and_then(|r| r.policy_error) {
        lines.push_str(&format!("final policy error {e:.4}\n"));
    }
    if let Some(grid) = file.grid {
        lines.push_str(&grid_picture(&file, grid, &outcome.policy, &[]));
    }
    Ok(lines)
}

fn recorder<'f, E>(saved: Vec<Pair>, live: E, log: File, mdp: &'f MdpFile) -> Recorder<'f, E> {
    Recorder {
        saved,
        used: 0,
        live,
        log: Some(log),
        mdp,
        answers: Vec::new(),
    }
}

/// The JSON of an outcome.
pub fn outcome_json(outcome: &ActiveOutcome) -> Value {
    let iterations: Vec<Value> = outcome
        .iterations
        .iter()
        .map(|r| {
            json!({
                "iteration": r.iteration,
                "queries": r.queries,
                "answers": r.answers,
                "policy_error": r.policy_error,
                "solves": r.solves,
                "max_entropy": r.max_entropy,
                "acceptance": r.acceptance,
            })
        })
        .collect();
    json!({
        "iterations": iterations,
        "policy": outcome.policy,
        "theta": outcome.theta,
        "demo_size": outcome.demo_size,
        "solves": outcome.solves,
        "policy_error": outcome.iterations.last().and_then(|r| r.policy_error),
    })
}
